"""The console for every robot kind: each tab shows what the robot's capability table serves.

A real uvicorn with a token and the system Chromium driven by Playwright (as
tests/console/test_console_browser.py; skipped with the reason without them). The robots: the
four presets (ROMP and ROWC, spatial r = 2; camera4, a point mass; planar4, planar; both
r = 1), spatial r = 0 and r = 3 robots (ROWC's cables cut to 6, repeated and perturbed to 9)
and camera4 with catenary cables. For each, every tab is opened: no console error, no page
error and no failed request. The polygon is drawn at r = 2 only, the methods offered are the
table's, a refused surface shows the table's reason. Sagging cables are drawn as catenaries
whose mid-span sag, computed in the page from the answer's anchor tensions and chord–tangent
angles, matches the answer's own sag figure; the page's catenary matches the closed form of a
level span.
Screenshots go to ``CDPR_SCREENSHOT_DIR`` (default ``out/``). Waits are hang detectors, never
durations under test.
"""

from __future__ import annotations

import copy
import json
import math
import os
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cdpr_devtools import LiveServer
from tests.robots_testlib import sagging_definition

# browser tests: the long tier (scripts/test.sh)
pytestmark = pytest.mark.slow

TOKEN = "console-kinds-token"
ROOT = Path(__file__).resolve().parents[2]
SHOTS = Path(os.environ.get("CDPR_SCREENSHOT_DIR", str(ROOT / "out")))
WAIT_MS = 60_000
TABS = ("robot", "tension", "workspace", "estop", "live")


def _request(base: str, path: str, body: Any = None) -> Any:
    req = urllib.request.Request(
        f"{base}/api/v1{path}",
        method="GET" if body is None else "POST",
        data=None if body is None else json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def _cables(rowc: dict[str, Any], m: int) -> dict[str, Any]:
    """ROWC with m cables (redundancy m − 6): its cables repeated (or cut) and perturbed."""
    rng = np.random.default_rng(0)
    d = copy.deepcopy(rowc)
    d["name"] = f"rowc{m}"
    cables = [copy.deepcopy(rowc["cables"][i % len(rowc["cables"])]) for i in range(m)]
    for c in cables:
        c["exit_point"] = (np.asarray(c["exit_point"]) + rng.normal(0.0, 0.2, 3)).tolist()
        c["anchor_point"] = (np.asarray(c["anchor_point"]) + rng.normal(0.0, 0.03, 3)).tolist()
    d["cables"] = cables
    d["crossing_cables"] = []
    return d


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    db = tmp_path_factory.mktemp("kinds") / "kinds.sqlite3"
    with LiveServer(db, token=TOKEN) as srv:
        rowc = _request(srv.url, "/robots/rowc")["definition"]
        for m in (6, 9):  # redundancy 0 (no feasible set) and 3 (a polytope)
            _request(srv.url, "/robots", {"definition": _cables(rowc, m), "id": f"rowc{m}"})
        sag = sagging_definition("camera4")
        sag["name"] = "camera4-sag"
        _request(srv.url, "/robots", {"definition": sag, "id": "camera4-sag"})
        yield srv


class Watched:
    """A page with what went wrong on it: console errors, page errors, failed requests."""

    def __init__(self, page: Any) -> None:
        self.page = page
        self.problems: list[str] = []
        page.on(
            "console",
            lambda m: self.problems.append(f"console: {m.text}") if m.type == "error" else None,
        )
        page.on("pageerror", lambda e: self.problems.append(f"pageerror: {e}"))
        page.on("requestfailed", lambda r: self.problems.append(f"failed: {r.url}"))
        page.on(
            "response",
            lambda r: self.problems.append(f"{r.status}: {r.url}") if r.status >= 400 else None,
        )

    def open(self, base: str, tab: str = "robot") -> None:
        page = self.page
        page.goto(f"{base}/ui/#{tab}")
        page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        page.fill("#token-input", TOKEN)
        page.click("#token-use")
        page.wait_for_selector("#token-state:has-text('token set')", timeout=WAIT_MS)

    def select(self, robot: str) -> None:
        page = self.page
        page.select_option("#robot-select", robot)
        page.wait_for_function(
            "(id) => document.querySelector('#active-model').textContent.startsWith(id + ' v')",
            arg=robot,
            timeout=WAIT_MS,
        )
        _bars(page, robot)


@pytest.fixture
def watched(browser: Any) -> Iterator[Watched]:
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        yield Watched(context.new_page())
    finally:
        context.close()


def _bars(page: Any, robot: str) -> None:
    """Wait until the tension bars of ``robot`` are drawn (one bar per cable)."""
    page.wait_for_selector(f"#bars-svg[data-robot='{robot}']", state="attached", timeout=WAIT_MS)
    n = int(page.locator("body").get_attribute("data-cables") or "0")
    assert page.locator("#bars-svg rect.bar").count() == n


def _shot(page: Any, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"console_{name}.png"), full_page=True)


def _caps(detail: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {c["capability"]: c for c in detail["capabilities"]}


def test_every_robot_every_tab_without_an_error(watched: Watched, server: LiveServer) -> None:
    """Every registered robot, every tab: no error of any kind; each tab per the table."""
    robots = [r["id"] for r in _request(server.url, "/robots")["robots"]]
    assert {"romp", "rowc", "camera4", "planar4", "rowc6", "rowc9", "camera4-sag"} <= set(robots)
    watched.open(server.url)
    page = watched.page
    for rid in robots:
        detail = _request(server.url, f"/robots/{rid}")
        caps = _caps(detail)
        watched.select(rid)
        r, sags = detail["redundancy"], detail["cable_model"] == "catenary"
        # the methods offered: exactly the ones the table serves this robot
        offered = page.eval_on_selector_all("#method-select option", "os => os.map(o => o.value)")
        assert offered == caps["distribute"]["methods"], rid
        # pose sliders in the robot's own coordinates
        assert page.locator("#pose-controls .slider").count() == detail["dof"], rid
        for tab in TABS:
            page.click(f"#tab-{tab}")
            assert page.locator(f"#view-{tab}").is_visible(), (rid, tab)
            if tab == "robot":
                page.wait_for_selector("#frame-svg circle.exit-pt", timeout=WAIT_MS)
                assert page.locator("#frame-svg circle.exit-pt").count() == detail["cables"]
            if tab == "tension":
                _bars(page, rid)
                drawn = page.locator("#polygon-svg").is_visible()
                assert drawn == (r == 2 and not sags), rid
                if drawn:
                    page.wait_for_selector("#polygon-path", timeout=WAIT_MS)
                elif caps["polygon"]["served"] and not sags:
                    page.wait_for_selector(
                        "#polygon-table:has-text('redundancy / dimension')", timeout=WAIT_MS
                    )
                elif not caps["polygon"]["served"]:
                    text = page.locator("#polygon-refused").inner_text()
                    assert caps["polygon"]["reason"] in text, rid
            if tab == "workspace":
                served = caps["orientation_workspace"]["served"]
                assert page.locator("#ow-form").is_visible() == served, rid
                if served:
                    page.fill("#ow-n", "4")
                    page.click("#ow-submit")
                    page.wait_for_selector(
                        "#ow-svg[data-cells='16']", state="attached", timeout=WAIT_MS
                    )
                else:
                    text = page.locator("#ow-refused").inner_text()
                    assert caps["orientation_workspace"]["reason"] in text, rid
            if tab == "live":
                refused = page.locator("#live-refused")
                assert refused.is_visible() == sags, rid
                assert page.locator("#live-start").is_disabled() == sags, rid
        notice = page.locator("#notice")  # an error the page caught is shown there
        assert notice.is_hidden() or notice.inner_text().startswith("token kept"), rid
        assert watched.problems == [], rid


def test_frames_of_planar_point_mass_and_r3_robots(watched: Watched, server: LiveServer) -> None:
    """planar4 in its plane (x, y, θ controls, the plane named), camera4 as one point where its
    cables meet, the r = 3 robot with its nine cables; screenshots of each."""
    watched.open(server.url, "robot")
    page = watched.page
    watched.select("planar4")
    assert page.locator("#frame-svg").get_attribute("data-motion") == "planar"
    page.wait_for_selector("#plane-label", timeout=WAIT_MS)
    labels = page.eval_on_selector_all("#pose-controls label", "ls => ls.map(l => l.textContent)")
    assert labels == ["x", "y", "θ"]
    assert page.eval_on_selector_all(
        "#wrench-controls label", "ls => ls.map(l => l.textContent)"
    ) == ["fx", "fy", "mz"]
    assert page.locator("#frame-svg line.cable-line").count() == 4
    assert page.locator("#frame-svg line.platform-edge").count() >= 4
    _shot(page, "kind_planar4")
    watched.select("camera4")
    assert page.locator("#frame-svg circle.platform-pt").count() == 1
    assert page.locator("#frame-svg line.cable-line").count() == 4
    _shot(page, "kind_camera4")
    watched.select("rowc9")
    assert page.locator("#frame-svg line.cable-line").count() == 9
    _shot(page, "kind_rowc9")
    page.click("#tab-tension")
    page.wait_for_selector("#polygon-table:has-text('polytope')", timeout=WAIT_MS)
    _shot(page, "kind_rowc9_tension")
    watched.select("planar4")
    page.click("#tab-workspace")
    assert "plane's normal" in page.locator("#ow-refused").inner_text()
    assert page.eval_on_selector_all(
        "#ws-axis option:not([disabled])", "os => os.map(o => o.value)"
    ) == ["z"]
    assert watched.problems == []


def _sag_figures(page: Any) -> list[tuple[float, float]]:
    return [
        (
            float(p.get_attribute("data-sag") or "nan"),
            float(p.get_attribute("data-answer-sag") or "nan"),
        )
        for p in page.locator("#frame-svg path.cable-sag").all()
    ]


def test_catenary_cables_sag_as_the_answer_says(watched: Watched, server: LiveServer) -> None:
    """camera4 with aramid cables (0.072 kg/m over ~75 m): four curves; the page's mid-span
    sag (from the anchor tensions and chord–tangent angles) matches the answer's sag ratio ×
    chord within 1e-3 (the drawing leaves out the stretch, 1e-4), at home and at a corner pose
    where one cable hangs deep."""
    watched.open(server.url, "robot")
    page = watched.page
    watched.select("camera4-sag")
    page.wait_for_selector("#frame-svg path.cable-sag", timeout=WAIT_MS)
    figures = _sag_figures(page)
    assert len(figures) == 4
    for drawn, answer in figures:
        assert answer > 0.5  # metres of sag at home (docs: 1.76 m)
        assert drawn == pytest.approx(answer, rel=1e-3)
    _shot(page, "kind_camera4_sag")
    for k, v in ((0, -45.0), (1, -30.0), (2, 5.0)):
        page.fill(f"#pose-num-{k}", str(v))
    # the curves of the answer at that pose (the inputs coalesce into one request)
    page.wait_for_selector(
        "#frame-svg[data-sag-pose='-45,-30,5,0,0,0']", state="attached", timeout=WAIT_MS
    )
    page.wait_for_selector("#frame-svg path.cable-sag", timeout=WAIT_MS)
    figures = _sag_figures(page)
    assert max(a for _, a in figures) > 5.0  # the far cable hangs deep there
    for drawn, answer in figures:
        assert drawn == pytest.approx(answer, rel=1e-3)
    _shot(page, "kind_camera4_sag_corner")
    page.click("#tab-tension")
    page.wait_for_selector("#polygon-table:has-text('largest sag ratio')", timeout=WAIT_MS)
    assert "cable_model catenary" in page.locator("#polygon-refused").inner_text()
    assert watched.problems == []


def test_page_catenary_matches_the_level_span_closed_form(
    watched: Watched, server: LiveServer
) -> None:
    """sag.js on a level span x between equal heights: the mid-span sag is
    (H/w)(cosh(w x / 2H) − 1) with H = τ_B cos θ_B and tan θ_B = −sinh(w x / 2H) (the
    tangent at B below the level chord by the angle α); a weightless cable is the chord."""
    watched.open(server.url, "robot")
    page = watched.page
    span, w, H = 80.0, 0.7, 250.0
    theta = math.atan(math.sinh(w * span / (2 * H)))  # the chord–tangent angle α at B
    tau = H / math.cos(theta)
    out = page.evaluate(
        "async ([span, w, tau, theta]) => { const m = await import('/ui/sag.js'); "
        "const c = m.catenaryCurve([0, 0, 10], [span, 0, 10], tau, theta, w, 64); "
        "const s = m.catenaryCurve([0, 0, 10], [span, 0, 10], tau, theta, 0, 8); "
        "return [c.sag, c.closure, c.points[32], s.straight, s.sag]; }",
        [span, w, tau, theta],
    )
    sag, closure, mid, straight, straight_sag = out
    exact = (H / w) * (math.cosh(w * span / (2 * H)) - 1.0)
    assert sag == pytest.approx(exact, rel=1e-9)
    assert abs(closure) < 1e-9 * span
    assert mid == pytest.approx([span / 2, 0.0, 10.0 - exact], abs=1e-9)
    assert straight is True
    assert straight_sag == 0
    assert watched.problems == []


def test_the_methods_offered_are_the_ones_served(server: LiveServer) -> None:
    """GET /robots/{id}: the ``methods`` of the distribute row are exactly the methods
    /distribute answers at the home pose (200); every other method is refused (422 naming
    ``method``). camera4 with catenary cables: the SOTDA grid form is refused."""
    from solvers.tension.result import Method

    for rid in ("romp", "camera4", "planar4", "rowc6", "rowc9", "camera4-sag"):
        detail = _request(server.url, f"/robots/{rid}")
        served = _caps(detail)["distribute"]["methods"]
        assert _caps(detail)["stream"]["methods"] is not None
        assert _caps(detail)["polygon"]["methods"] is None
        for meth in Method:
            try:
                _request(
                    server.url,
                    f"/robots/{rid}/distribute",
                    {"pose": detail["home_pose"], "method": meth.value},
                )
                status, field = 200, None
            except urllib.error.HTTPError as exc:
                status, field = exc.code, json.loads(exc.read())["error"]["field"]
            if meth.value in served:
                assert status == 200, (rid, meth)
            else:
                assert (status, field) == (422, "method"), (rid, meth)
    assert "barycenter" not in _caps(_request(server.url, "/robots/rowc6"))["distribute"]["methods"]
    sag = _caps(_request(server.url, "/robots/camera4-sag"))["distribute"]["methods"]
    assert "barycenter" in sag
    # the stiffness-oriented choices use the catenaries' stiffness; the grid form is refused
    assert {"sotda_corners", "sotda_exact", "intermediate"} <= set(sag)
    assert "sotda_grid" not in sag
