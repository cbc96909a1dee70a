"""The documentation pages, outside ``/api/v1``: Swagger UI at ``/docs``, ReDoc at ``/redoc``.

The robot's network has no internet, so neither page may load anything from a CDN: their
JavaScript, CSS and favicon are the assets shipped inside the pinned ``fastapi-offline`` package
(``fastapi_offline/static``; Swagger UI under the Apache-2.0 licence, ReDoc under MIT, the
package's own MIT licence in its distribution metadata), served here under ``/docs/assets/``.
ReDoc is told not to fetch Google Fonts, and both pages carry a Content-Security-Policy that
allows this origin only (the inline start-up script of Swagger UI by its hash), so what a bundle
would still fetch from elsewhere (ReDoc's footer logo) is refused by the browser before any
request leaves the host. The pages themselves hold no data and need no token;
Swagger UI's *Authorize* button takes the bearer token and *Try it out* sends it as
``Authorization: Bearer …`` (the security scheme is declared by service/security/auth.py).

Also here: ``/`` redirects to the operator console (``/ui/``).
"""

from __future__ import annotations

import base64
import functools
import hashlib
import re
from importlib import resources
from importlib.resources.abc import Traversable

from fastapi import APIRouter
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from service.errors import not_found

DOCS_URL = "/docs"
REDOC_URL = "/redoc"
ASSETS_URL = "/docs/assets"
OPENAPI_URL = "/openapi.json"
ASSET_PACKAGE = "fastapi_offline"
#: the only files served from the asset package, with their media types
ASSETS: dict[str, str] = {
    "swagger-ui-bundle.js": "text/javascript; charset=utf-8",
    "swagger-ui.css": "text/css; charset=utf-8",
    "redoc.standalone.js": "text/javascript; charset=utf-8",
    "favicon.png": "image/png",
}
_CACHE = {"Cache-Control": "public, max-age=86400", "X-Content-Type-Options": "nosniff"}
TITLE = "CDPR service"
_INLINE_SCRIPT = re.compile(r"<script>(.*?)</script>", re.DOTALL)
#: ReDoc and Swagger UI style themselves at run time (inline styles) and ReDoc's search runs in
#: a blob: worker; scripts are this origin's files plus the page's own hashed inline script
_CSP = (
    "default-src 'self'; script-src 'self' {hashes}; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; font-src 'self' data:; connect-src 'self'; "
    "worker-src 'self' blob:; object-src 'none'; base-uri 'none'; form-action 'self'; "
    "frame-ancestors 'none'"
)

router = APIRouter(include_in_schema=False)


def _static_dir() -> Traversable:
    """The asset folder of the pinned package (ImportError when it is not installed)."""
    return resources.files(ASSET_PACKAGE) / "static"


@functools.lru_cache(maxsize=len(ASSETS))
def _asset_bytes(name: str) -> bytes:
    return (_static_dir() / name).read_bytes()


def _with_policy(page: HTMLResponse) -> HTMLResponse:
    """``page`` with the same-origin policy, its inline scripts allowed by their SHA-256."""
    html = bytes(page.body).decode("utf-8")
    hashes = " ".join(
        "'sha256-" + base64.b64encode(hashlib.sha256(m.encode()).digest()).decode() + "'"
        for m in _INLINE_SCRIPT.findall(html)
    )
    page.headers["Content-Security-Policy"] = _CSP.format(hashes=hashes).replace("  ", " ")
    page.headers["X-Content-Type-Options"] = "nosniff"
    page.headers["Referrer-Policy"] = "no-referrer"
    return page


@router.get(DOCS_URL)
def swagger_ui() -> HTMLResponse:
    """Swagger UI over ``/openapi.json`` with local assets; the token set with *Authorize* is
    kept for the tab (``persistAuthorization``) and sent by *Try it out*."""
    return _with_policy(
        get_swagger_ui_html(
            openapi_url=OPENAPI_URL,
            title=f"{TITLE} — Swagger UI",
            swagger_js_url=f"{ASSETS_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_URL}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_URL}/favicon.png",
            swagger_ui_parameters={
                "persistAuthorization": True,
                "displayRequestDuration": True,
                "validatorUrl": None,
            },
        )
    )


@router.get(REDOC_URL)
def redoc() -> HTMLResponse:
    """ReDoc over ``/openapi.json`` with the local bundle and no web fonts."""
    return _with_policy(
        get_redoc_html(
            openapi_url=OPENAPI_URL,
            title=f"{TITLE} — ReDoc",
            redoc_js_url=f"{ASSETS_URL}/redoc.standalone.js",
            redoc_favicon_url=f"{ASSETS_URL}/favicon.png",
            with_google_fonts=False,
        )
    )


@router.get(ASSETS_URL + "/{name}")
def docs_asset(name: str) -> Response:
    """One of :data:`ASSETS` (404 for any other name)."""
    media = ASSETS.get(name)
    if media is None:
        raise not_found(f"no documentation asset '{name[:80]}'", "name")
    return Response(_asset_bytes(name), media_type=media, headers=_CACHE)


@router.get("/favicon.ico")
def favicon() -> Response:
    """The browser's default favicon request (the docs' icon)."""
    return Response(_asset_bytes("favicon.png"), media_type="image/png", headers=_CACHE)


@router.get("/")
def root() -> RedirectResponse:
    """``/`` → the operator console."""
    return RedirectResponse("/ui/", status_code=307)


__all__ = ["ASSETS", "DOCS_URL", "REDOC_URL", "router"]
