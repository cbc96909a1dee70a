"""The console shows and follows the active model, draws tensions outside the band, and its
Live tab works on the default loopback server (no token, no CDPR_STREAM_ORIGINS).

Real uvicorn servers and the system Chromium driven by Playwright, as
tests/console/test_console_browser.py; skipped with the reason without them. Screenshots go to
``CDPR_SCREENSHOT_DIR`` (default ``out/``). Waits are hang detectors, never durations under
test.
"""

from __future__ import annotations

import json
import os
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cdpr_devtools import LiveServer

# browser tests: the long tier (scripts/test.sh)
pytestmark = pytest.mark.slow

TOKEN = "console-model-token"
ROOT = Path(__file__).resolve().parents[2]
SHOTS = Path(os.environ.get("CDPR_SCREENSHOT_DIR", str(ROOT / "out")))
WAIT_MS = 60_000


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    pg = context.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors
    try:
        yield pg
    finally:
        context.close()


def _wait(page: Any, predicate: str, arg: Any = None) -> None:
    page.wait_for_function(predicate, arg=arg, timeout=WAIT_MS)


def _open(page: Any, base: str, tab: str, token: str | None) -> None:
    page.goto(f"{base}/ui/#{tab}")
    page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
    if token:
        page.fill("#token-input", token)
        page.click("#token-use")
        page.wait_for_selector("#token-state:has-text('token set')", timeout=WAIT_MS)
    page.wait_for_selector("#active-model:has-text('kg')", timeout=WAIT_MS)


def _put_payload(base: str, robot: str, mass: float) -> dict[str, Any]:
    req = urllib.request.Request(
        f"{base}/api/v1/robots/{robot}/payload",
        method="PUT",
        data=json.dumps({"mass": mass, "com": [0, 0, 0], "reason": "plates"}).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=30) as r:
        return json.loads(r.read())  # type: ignore[no-any-return]


def _shot(page: Any, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"console_{name}.png"), full_page=True)


def test_console_follows_a_payload_set_elsewhere(browser: Any, page: Any, tmp_path: Path) -> None:
    """ROMP opens with its own model II and 366 kg; a payload of 122 kg set by another client
    while the Live stream runs reaches the console (the stream's model_changed reply): the
    header and the robot table show payload v1 and 488 kg, and the tensions recompute."""
    with LiveServer(tmp_path / "m.sqlite3", token=TOKEN) as srv:
        _open(page, srv.url, "live", TOKEN)
        header = page.locator("#active-model")
        assert "romp v1" in header.inner_text()
        assert "no payload" in header.inner_text()
        assert "366 kg" in header.inner_text()
        assert "model II" in header.inner_text()
        assert page.locator("#model-select").input_value() == "II"
        page.click("#live-start")
        _wait(page, "() => Number(document.querySelector('#live-table').dataset.replies) >= 10")
        _put_payload(srv.url, "romp", 122.0)
        page.wait_for_selector("#active-model:has-text('488 kg')", timeout=WAIT_MS)
        assert "payload v1" in header.inner_text()
        assert "changed" in (header.get_attribute("class") or "")
        page.click("#live-stop")
        page.click("#tab-robot")
        table = page.locator("#robot-table").inner_text()
        assert "romp@1+p1" in table
        assert "122 kg" in table
        assert "II (swivel pulleys): the robot's own" in table
        page.click("#tab-tension")
        page.wait_for_selector("#bars-svg rect.bar", timeout=WAIT_MS)
        _shot(page, "after_payload_change")
        assert page.errors == []


def test_bars_draw_values_outside_the_band(browser: Any, page: Any, tmp_path: Path) -> None:
    """An impossible wrench: the bars turn red (emergency stop), tensions off the axis are
    drawn to its edge with a marker; back to a holdable state they are blue again."""
    with LiveServer(tmp_path / "b.sqlite3", token=TOKEN) as srv:
        _open(page, srv.url, "tension", TOKEN)
        page.wait_for_selector("#bars-svg rect.bar", timeout=WAIT_MS)
        assert page.locator("#bars-svg").get_attribute("data-state") == "ok"
        page.select_option("#method-select", "barycenter")
        page.fill("#wrench-2", "-20000")
        _wait(page, "() => document.querySelector('#bars-svg').dataset.state === 'bad'")
        assert "emergency stop" in (page.locator("#bars-state").text_content() or "")
        # every tension off the axis is drawn to its edge with a marker (when the answer
        # carries tensions at all: none is applicable in an emergency stop)
        bars = page.locator("#bars-svg rect.bar")
        values = [
            float(bars.nth(i).get_attribute("data-tension") or "nan") for i in range(bars.count())
        ]
        off = [v for v in values if v > 1.25 * 2667.0 or v < 0.0]
        assert page.locator("#bars-svg path.clip-marker").count() == len(off)
        assert page.locator("#bars-svg rect.bar.clipped").count() == len(off)
        if values:
            assert off  # -20 kN along z: some cable is far over its limit or negative
        _shot(page, "bars_infeasible")
        page.fill("#wrench-2", "0")
        _wait(page, "() => document.querySelector('#bars-svg').dataset.state === 'ok'")
        assert page.errors == []


def test_live_tab_on_the_default_loopback_server(browser: Any, page: Any, tmp_path: Path) -> None:
    """No token, nothing configured: the console served by this server streams (its origin
    is the server's own loopback origin), both as 127.0.0.1 and as localhost."""
    with LiveServer(tmp_path / "l.sqlite3") as srv:
        for host in ("127.0.0.1", "localhost"):
            base = f"http://{host}:{srv.port}"
            _open(page, base, "live", None)
            page.click("#live-start")
            page.wait_for_selector("#live-state:has-text('open')", timeout=WAIT_MS)
            _wait(page, "() => Number(document.querySelector('#live-table').dataset.replies) >= 10")
            page.click("#live-stop")
            page.wait_for_selector("#live-state:has-text('closed')", timeout=WAIT_MS)
        assert page.errors == []
