"""``/docs`` (Swagger UI) and ``/redoc`` offline, in a real headless Chromium.

Every request the page makes to a host other than the loopback server is aborted and recorded:
the pages must render from the assets the server ships (no CDN, no web fonts), and Swagger UI's
*Try it out* must send the token entered with *Authorize*. Screenshots go to
``CDPR_SCREENSHOT_DIR`` (default ``out/``). Skipped, with the reason, without Chromium or
Playwright (as tests/console/test_console_browser.py).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

from cdpr_devtools import LiveServer

# browser tests: the long tier (scripts/test.sh)
pytestmark = pytest.mark.slow

TOKEN = "docs-test-token"
ROOT = Path(__file__).resolve().parents[2]
SHOTS = Path(os.environ.get("CDPR_SCREENSHOT_DIR", str(ROOT / "out")))
WAIT_MS = 60_000
LOOPBACK = {"127.0.0.1", "localhost", "[::1]", "::1"}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    db = tmp_path_factory.mktemp("docs") / "docs.sqlite3"
    with LiveServer(db, token=TOKEN) as srv:
        yield srv


class OfflinePage:
    """A page whose requests to any non-loopback host are aborted (and listed in ``blocked``)."""

    def __init__(self, context: Any) -> None:
        self.blocked: list[str] = []
        self.errors: list[str] = []
        context.route("**/*", self._route)
        self.page = context.new_page()
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def _route(self, route: Any) -> None:
        url = route.request.url
        parts = urlsplit(url)
        if parts.scheme in ("data", "blob") or parts.hostname in LOOPBACK:
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()

    def shot(self, name: str) -> Path:
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / f"docs_{name}.png"
        self.page.screenshot(path=str(path), full_page=False)
        return path


@pytest.fixture
def offline(browser: Any) -> Iterator[OfflinePage]:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    try:
        yield OfflinePage(context)
    finally:
        context.close()


def test_swagger_ui_renders_offline_and_try_it_out_sends_the_token(
    server: LiveServer, offline: OfflinePage
) -> None:
    """The operation list renders with every outside request blocked; *Authorize* + *Try it
    out* + *Execute* on ``GET /api/v1/robots`` sends ``Authorization: Bearer <token>``."""
    page = offline.page
    page.goto(server.url + "/docs")
    page.wait_for_selector(".opblock", timeout=WAIT_MS)
    assert page.locator(".opblock").count() > 20
    assert page.locator(".info .title").inner_text().startswith("CDPR service")
    page.click("button.authorize")
    page.fill(".modal-ux input[type=text], .modal-ux input[type=password]", TOKEN)
    page.click(".modal-ux .auth-btn-wrapper button.authorize")
    page.click(".modal-ux button.btn-done")
    offline.shot("swagger")
    summary = page.locator(".opblock-get .opblock-summary-path[data-path='/api/v1/robots']")
    summary.first.click()
    block = page.locator(".opblock.is-open")
    block.locator("button.try-out__btn").click()
    with page.expect_request(
        lambda r: r.url.endswith("/api/v1/robots") and r.method == "GET", timeout=WAIT_MS
    ) as req:
        block.locator("button.execute").click()
    assert req.value.headers.get("authorization") == f"Bearer {TOKEN}"
    page.wait_for_selector(
        ".opblock.is-open .live-responses-table tbody .response-col_status", timeout=WAIT_MS
    )
    status = block.locator(".live-responses-table tbody .response-col_status").first.inner_text()
    assert status.strip().startswith("200")
    offline.shot("swagger_try_it_out")
    assert offline.blocked == []
    assert offline.errors == []


def test_redoc_renders_offline(server: LiveServer, offline: OfflinePage) -> None:
    """ReDoc renders the operations from the shipped bundle, no web fonts, nothing outside."""
    page = offline.page
    page.goto(server.url + "/redoc")
    page.wait_for_selector("[data-section-id^='operation/']", state="attached", timeout=WAIT_MS)
    assert page.locator("[data-section-id^='operation/']").count() > 20
    offline.shot("redoc")
    assert offline.blocked == []
    assert offline.errors == []
