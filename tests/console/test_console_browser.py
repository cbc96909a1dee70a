"""The operator console (/ui) in a real headless Chromium against a real uvicorn with a token.

Chromium comes from the system packages (``/usr/bin/chromium``, or ``CDPR_CHROMIUM``), driven
by Playwright for Python; Playwright's own browser download is not used. Without the browser
(or Playwright) the browser tests are skipped with the reason shown in the summary (``-ra``).

Each test opens a fresh page, enters the token in the password field, checks one view and saves
a screenshot ``out/console_<view>.png``; no test may leave a console error or an uncaught page
error behind. Waits are hang detectors (generous), never durations under test.
"""

from __future__ import annotations

import fnmatch
import tomllib
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cdpr_devtools import LiveServer

TOKEN = "console-test-token"
ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out"
WAIT_MS = 60_000
JOB_WAIT_MS = 180_000  # a job waits for the (loaded) worker pool: a hang detector only


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    db = tmp_path_factory.mktemp("console") / "console.sqlite3"
    with LiveServer(db, token=TOKEN) as srv:
        yield srv


class Page:
    """A console page with the errors it logged (console 'error' messages and page errors)."""

    def __init__(self, page: Any, base: str) -> None:
        self.page = page
        self.base = base
        self.errors: list[str] = []
        self.sockets: list[str] = []
        page.on(
            "console",
            lambda m: self.errors.append(f"console: {m.text}") if m.type == "error" else None,
        )
        page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        page.on("websocket", lambda ws: self.sockets.append(ws.url))

    def open(self, tab: str, enter: bool = False) -> None:
        self.page.goto(f"{self.base}/ui/#{tab}")
        self.page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        self.page.fill("#token-input", TOKEN)
        if enter:
            self.page.press("#token-input", "Enter")
        else:
            self.page.click("#token-use")
        self.page.wait_for_selector("#token-state:has-text('token set')", timeout=WAIT_MS)

    def shot(self, name: str) -> Path:
        OUT.mkdir(exist_ok=True)
        path = OUT / f"console_{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def assert_clean(self) -> None:
        assert self.errors == []
        assert TOKEN not in self.page.url


@pytest.fixture
def console(browser: Any, server: LiveServer) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    try:
        yield Page(page, server.url)
    finally:
        context.close()


def _get(url: str) -> tuple[int, dict[str, str], bytes]:
    req = urllib.request.Request(url)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def _wait(page: Any, predicate: str, arg: Any = None) -> None:
    """Wait until the JavaScript function ``predicate(arg)`` is truthy. A function, not an
    expression: the page's CSP forbids eval, which Playwright uses to poll expressions."""
    page.wait_for_function(predicate, arg=arg, timeout=WAIT_MS)


def test_console_is_served_with_a_strict_policy(server: LiveServer) -> None:
    """/ui serves the page and its modules from the package, same-origin only (CSP), no token
    needed for the files themselves; unknown or path-like names are 404."""
    status, headers, body = _get(server.url + "/ui/")
    assert status == 200
    assert b"CDPR console" in body
    csp = headers["content-security-policy"]
    assert "default-src 'self'" in csp
    assert "frame-ancestors 'none'" in csp
    assert b"http://" not in body
    assert b"https://" not in body
    for name in (
        "console.js",
        "api.js",
        "frame3d.js",
        "tension.js",
        "workspace.js",
        "estop.js",
        "live.js",
        "state.js",
        "svg.js",
        "sag.js",
        "console.css",
    ):
        status, headers, body = _get(f"{server.url}/ui/{name}")
        assert status == 200, name
        body = body.replace(b"http://www.w3.org/2000/svg", b"")  # a name, not a fetch
        assert b"https://" not in body, name
        assert b"http://" not in body, name
    status, _, _ = _get(server.url + "/ui")  # redirected to /ui/
    assert status == 200
    for bad in ("nope.js", "..%2Fapp.py", "%2E%2E%2Fsettings.py", "app.py"):
        assert _get(f"{server.url}/ui/{bad}")[0] == 404, bad


def test_console_files_ship_as_package_data() -> None:
    """Every file of service/console/ is matched by the package-data of ``service`` (an
    installed server has its console)."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = config["tool"]["setuptools"]["package-data"]["service"]
    files = sorted(
        p.relative_to(ROOT / "service").as_posix() for p in (ROOT / "service" / "console").iterdir()
    )
    assert "console/index.html" in files
    for f in files:
        assert any(fnmatch.fnmatch(f, pat) for pat in patterns), f


def test_robot_view_draws_the_frame_from_the_model(console: Page) -> None:
    console.open("robot")
    page = console.page
    page.wait_for_selector("#frame-svg line.cable-line", timeout=WAIT_MS)
    m = 8  # the first robot (romp) has 8 cables
    assert page.locator("#frame-svg circle.exit-pt").count() == m
    assert page.locator("#frame-svg circle.anchor-pt").count() == m
    assert page.locator("#frame-svg line.cable-line").count() == m
    assert page.locator("#frame-svg line.platform-edge").count() >= 4
    assert page.locator("#cable-table tr").count() == m + 1
    # cables are coloured by their tension once the distribution arrived
    _wait(
        page,
        "() => document.querySelector('#frame-svg line.cable-line')"
        ".getAttribute('stroke') !== '#90a4ae'",
    )
    console.shot("robot")
    # drag to rotate
    before = page.locator("#frame-svg circle.exit-pt").first.get_attribute("cx")
    box = page.locator("#frame-svg").bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + 300, box["y"] + 200)
    page.mouse.down()
    page.mouse.move(box["x"] + 380, box["y"] + 230, steps=4)
    page.mouse.up()
    assert page.locator("#frame-svg circle.exit-pt").first.get_attribute("cx") != before
    # the other preset
    page.select_option("#robot-select", "rowc")
    page.wait_for_selector("#robot-summary:has-text('fully_constrained')", timeout=WAIT_MS)
    _wait(page, "() => document.querySelectorAll('#frame-svg line.cable-line').length === 8")
    console.shot("robot_rowc")
    console.assert_clean()


def _polygon_d(page: Any) -> str:
    return str(page.locator("#polygon-path").get_attribute("d") or "")


def test_tension_view_redraws_the_polygon_for_a_new_pose(console: Page) -> None:
    console.open("tension")
    page = console.page
    page.wait_for_selector("#polygon-path", timeout=WAIT_MS)
    page.wait_for_selector("#pt-bm", timeout=WAIT_MS)
    for point in ("#pt-bm", "#pt-so", "#pt-is"):
        assert page.locator(point).count() == 1
    assert page.locator("#bars-svg rect.bar").count() == 8
    assert page.locator("#banner").is_hidden()
    first = _polygon_d(page)
    assert first.startswith("M")
    assert first.endswith("Z")
    # drag the x slider: the polygon follows the pose
    slider = page.locator("#pose-0")
    slider.focus()
    for _ in range(30):
        page.keyboard.press("ArrowRight")
    _wait(page, "(d) => document.querySelector('#polygon-path').getAttribute('d') !== d", first)
    moved = float(page.input_value("#pose-num-0"))
    assert moved > 0.1  # 30 steps of 5 mm from x = 0
    # ν moves the intermediate point
    cx = page.locator("#pt-is").get_attribute("cx")
    page.locator("#nu-input").fill("0.9")
    _wait(
        page,
        "(cx) => document.querySelector('#pt-is') && "
        "document.querySelector('#pt-is').getAttribute('cx') !== cx",
        cx,
    )
    # the applied distribution (ring) is the one chosen in the side panel
    page.select_option("#method-select", "intermediate")
    _wait(
        page,
        "() => { const a = document.querySelector('#pt-applied'); "
        "const i = document.querySelector('#pt-is'); return a && i && "
        "Math.abs(a.getAttribute('cx') - i.getAttribute('cx')) < 0.5 && "
        "Math.abs(a.getAttribute('cy') - i.getAttribute('cy')) < 0.5; }",
    )
    assert "(intermediate)" in page.locator("#tension-method").inner_text()
    console.shot("tension")
    # a wrench no cable set can balance: empty polygon, red banner asking for an emergency stop
    page.fill("#wrench-2", "-200000")
    page.wait_for_selector("#banner:has-text('emergency_stop')", timeout=WAIT_MS)
    page.wait_for_selector("#polygon-empty", timeout=WAIT_MS)
    assert _polygon_d(page) == ""
    assert page.locator("#bars-svg rect.bar.out").count() >= 1
    console.shot("tension_infeasible")
    page.fill("#wrench-2", "0")
    page.wait_for_selector("#banner", state="hidden", timeout=WAIT_MS)
    console.assert_clean()


def test_tension_view_lists_the_feasible_set_at_redundancy_one(console: Page) -> None:
    """camera4 (4 cables, 3 DoF): the feasible set is a segment, listed in the table (the
    λ-plane drawing needs redundancy 2)."""
    console.open("tension")
    page = console.page
    page.select_option("#robot-select", "camera4")
    page.wait_for_selector("#polygon-table:has-text('segment / feasible')", timeout=WAIT_MS)
    assert "1 / 1" in page.locator("#polygon-table").inner_text()  # redundancy / dimension
    assert page.locator("#polygon-path").count() == 0
    console.assert_clean()


def test_workspace_job_shows_progress_and_the_map(console: Page) -> None:
    console.open("workspace")
    page = console.page
    page.select_option("#robot-select", "rowc")
    page.wait_for_selector("#robot-summary:has-text('fully_constrained')", timeout=WAIT_MS)
    page.fill("#ws-n", "16")
    page.click("#ws-submit")
    page.wait_for_selector("#ws-state[data-state]", timeout=WAIT_MS)
    assert page.locator("#ws-state").inner_text().startswith("job ")
    page.wait_for_selector("#ws-state[data-state=succeeded]", timeout=JOB_WAIT_MS)
    page.wait_for_selector("#ws-svg[data-cells='256']", timeout=WAIT_MS)
    assert page.locator("#ws-svg rect.cell-on").count() > 0
    assert page.locator("#ws-svg rect.cell-off").count() > 0
    assert page.eval_on_selector("#ws-progress", "p => p.value") == 1
    page.wait_for_selector("#ws-img:not([hidden])", timeout=WAIT_MS)
    _wait(page, "() => document.querySelector('#ws-img').naturalWidth > 0")
    # a large job (1000 × 1000 poses, seconds even on a fast host, so it is still running when
    # the page cancels it): its progress while it runs, then cancelled from the page
    page.fill("#ws-n", "1000")
    page.click("#ws-submit")
    page.wait_for_selector("#ws-state[data-state=running]", timeout=JOB_WAIT_MS)
    assert "running" in page.locator("#ws-state").inner_text()
    console.shot("workspace_running")
    page.click("#ws-cancel")
    page.wait_for_selector("#ws-state[data-state=cancelled]", timeout=JOB_WAIT_MS)
    # the robot's recent jobs: the cancelled one and the finished one, whose map can be shown
    page.click("#ws-jobs-refresh")
    page.wait_for_selector("#ws-jobs tr[data-job] >> text=cancelled", timeout=WAIT_MS)
    page.locator("#ws-jobs tr[data-job]:has-text('succeeded') button").first.click()
    page.wait_for_selector("#ws-svg[data-cells='256']", timeout=WAIT_MS)
    assert "z = 0.59 m" in page.locator("#ws-caption").inner_text()
    console.shot("workspace")
    console.assert_clean()


def test_stop_planner_shows_distance_time_and_profiles(console: Page) -> None:
    console.open("estop", enter=True)  # Enter in the token field submits nothing anywhere
    page = console.page
    assert page.url == f"{console.base}/ui/#estop"
    assert page.locator("#token-input").input_value() == ""
    page.reload()  # the token stays for this tab (sessionStorage), not in the URL
    page.wait_for_selector("#token-state:has-text('token set')", timeout=WAIT_MS)
    page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
    page.click("#es-plan")
    page.wait_for_selector("#es-table[data-distance]", timeout=WAIT_MS)
    distance = float(page.locator("#es-table").get_attribute("data-distance") or "nan")
    assert 0.0 < distance < 1.0  # 0.4 m/s, 10 m/s³, 10 m/s²: some centimetres
    assert "mm" in page.locator("#es-table").inner_text()
    assert page.locator("#es-svg polyline.series").count() >= 3
    console.shot("estop")
    page.select_option("#es-strategy", "window")
    page.click("#es-plan")
    page.wait_for_selector("#es-table:has-text('window')", timeout=WAIT_MS)
    page.click("#token-forget")
    assert page.evaluate("() => window.sessionStorage.length") == 0
    assert page.locator("#token-state").inner_text() == "no token"
    console.assert_clean()


def test_live_view_streams_with_a_ticket_and_shows_metrics(console: Page) -> None:
    console.open("live")
    page = console.page
    page.wait_for_selector("#metrics-table[data-loaded=true]", timeout=WAIT_MS)
    page.click("#live-start")
    page.wait_for_selector("#live-state:has-text('open')", timeout=WAIT_MS)
    _wait(page, "() => Number(document.querySelector('#live-table').dataset.replies) >= 40")
    text = page.locator("#live-table").inner_text()
    assert "feasible / none" in text
    # the stream used a single-use ticket: the token is in no URL
    assert console.sockets
    assert all("ticket=cdprst_" in u for u in console.sockets)
    assert all(TOKEN not in u for u in console.sockets)
    _wait(page, "() => document.querySelector('#metrics-table').dataset.streams === '1'")
    console.shot("live")
    # a method chosen while streaming goes with each message; an impossible wrench is reported
    page.select_option("#method-select", "sotda_corners")
    page.fill("#wrench-2", "-200000")
    page.wait_for_selector("#banner:has-text('STREAM:')", timeout=WAIT_MS)
    assert "emergency_stop" in page.locator("#banner").inner_text()
    page.fill("#wrench-2", "0")
    page.wait_for_selector("#banner", state="hidden", timeout=WAIT_MS)
    assert "error replies / emergency stops\t0 /" in page.locator("#live-table").inner_text()
    page.click("#live-stop")
    page.wait_for_selector("#live-state:has-text('closed')", timeout=WAIT_MS)
    console.assert_clean()
