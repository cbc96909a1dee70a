"""The operator console: a static page (HTML, JavaScript modules, CSS, SVG) under ``/ui``.

The files live in ``service/console/`` and ship in the package (no build step, no CDN, no
external fonts: the robot's network has no internet). The page talks to the same origin only:
REST under ``/api/v1`` with the token the operator types (``Authorization: Bearer``, kept in the
tab's sessionStorage, never in a URL), and the control stream with a single-use stream ticket.

Every answer carries a Content-Security-Policy that allows this origin only (scripts, styles,
fetches, websockets) and forbids framing, so a page of the console cannot load anything from
elsewhere nor be embedded by another site. ``/ui`` is outside ``/api/v1``: it needs no token
(the page holds no data; the API it calls does the authorisation).
"""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import RedirectResponse, Response

from service.errors import not_found

CONSOLE_DIR = Path(__file__).resolve().parent.parent / "console"
UI_PREFIX = "/ui"
_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}\.(html|js|css|svg)$")
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; font-src 'self'; object-src 'none'; base-uri 'none'; "
    "form-action 'none'; frame-ancestors 'none'"
)
HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}

router = APIRouter(prefix=UI_PREFIX, tags=["console"], include_in_schema=False)


def _asset(name: str) -> Response:
    """The console file ``name`` (a plain file name of service/console/), or 404."""
    if not _NAME.fullmatch(name):
        raise not_found(f"no console file '{name[:80]}'", "name")
    path = CONSOLE_DIR / name
    if not path.is_file():
        raise not_found(f"no console file '{name}'", "name")
    return Response(path.read_bytes(), media_type=_TYPES[path.suffix], headers=HEADERS)


@router.get("", summary="The operator console (redirects to /ui/)")
def console_root() -> RedirectResponse:
    return RedirectResponse(UI_PREFIX + "/", status_code=307)


@router.get("/", summary="The operator console page")
def console_index() -> Response:
    return _asset("index.html")


@router.get("/{name}", summary="A file of the operator console")
def console_file(name: str) -> Response:
    return _asset(name)


__all__ = ["CONSOLE_DIR", "CSP", "UI_PREFIX", "router"]
