"""The console with a cell of obstacles, in a real headless Chromium against a real uvicorn:
the Robot frame draws every obstacle (box, cylinder, sphere, mesh hull), colours each cable by
its clearance at the shown pose as ``/clearance`` says (with its legend), and the Workspace tab
draws the clear and feasible ∧ clear layers of a job with the obstacles' outlines, and the
largest feasible-and-clear tilt. Screenshots ``out/console_clearance_*.png``."""

from __future__ import annotations

import copy
import json
import os
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cdpr_devtools import LiveServer

pytestmark = pytest.mark.slow  # long tier (scripts/test.sh): browser tests

TOKEN = "console-clearance-token"
ROOT = Path(__file__).resolve().parents[2]
SHOTS = Path(os.environ.get("CDPR_SCREENSHOT_DIR", str(ROOT / "out")))
WAIT_MS = 60_000
JOB_WAIT_MS = 180_000  # a hang detector only
ROBOT = "romp-cell"
COLOURS = {"#c62828", "#ef6c00", "#f9a825", "#2e7d32"}


def _request(base: str, path: str, body: Any = None) -> Any:
    req = urllib.request.Request(
        f"{base}/api/v1{path}",
        method="GET" if body is None else "POST",
        data=None if body is None else json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def _cell(romp: dict[str, Any]) -> dict[str, Any]:
    """ROMP with a pallet (box), a column (cylinder), a lamp (sphere) and a crate (mesh)."""
    d = copy.deepcopy(romp)
    d["name"] = ROBOT
    crate = [[x, y, z] for x in (0, 0.4) for y in (0, 0.3) for z in (0, 0.3)]
    d["obstacles"] = [
        {
            "name": "pallet",
            "shape": "box",
            "centre": [0.0, -1.2, 0.15],
            "half_extents": [0.6, 0.4, 0.15],
            "orientation": [0, 0, 0.2],
        },
        {
            "name": "column",
            "shape": "cylinder",
            "centre": [1.15, 0.0, 1.5],
            "axis": [0, 0, 1],
            "radius": 0.12,
            "length": 3.0,
        },
        {"name": "lamp", "shape": "sphere", "centre": [-1.0, 0.8, 2.4], "radius": 0.2},
        {"name": "crate", "shape": "mesh", "vertices": crate, "pose": [-1.4, -0.6, 0, 0, 0, 0.3]},
    ]
    return d


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    db = tmp_path_factory.mktemp("clearance") / "console.sqlite3"
    with LiveServer(db, token=TOKEN) as srv:
        romp = _request(srv.url, "/robots/romp")["definition"]
        _request(srv.url, "/robots", {"definition": _cell(romp), "id": ROBOT})
        yield srv


@pytest.fixture
def page(browser: Any, server: LiveServer) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    p = context.new_page()
    errors: list[str] = []
    p.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    p.on("pageerror", lambda e: errors.append(str(e)))
    setattr(p, "cdpr_errors", errors)  # noqa: B010 - read by the tests
    try:
        yield p
    finally:
        context.close()


def _open(page: Any, base: str, tab: str) -> None:
    page.goto(f"{base}/ui/#{tab}")
    page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
    page.fill("#token-input", TOKEN)
    page.click("#token-use")
    page.wait_for_selector("#token-state:has-text('token set')", timeout=WAIT_MS)
    page.select_option("#robot-select", ROBOT)
    page.wait_for_function(
        "(id) => document.querySelector('#active-model').textContent.startsWith(id + ' v')",
        arg=ROBOT,
        timeout=WAIT_MS,
    )


def _shot(page: Any, name: str) -> Path:
    SHOTS.mkdir(parents=True, exist_ok=True)
    path = SHOTS / f"console_clearance_{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path


def _per_cable(resp: dict[str, Any], m: int) -> list[float]:
    """Every cable's smallest clearance over the pairs it is in (the reference)."""
    out = [float("inf")] * m
    for pair, c in zip(resp["pairs"], resp["poses"][0]["clearances"]):
        for i in pair["cables"]:
            out[i] = min(out[i], c)
    return out


def test_frame_draws_obstacles_and_colours_cables_by_clearance(
    page: Any, server: LiveServer
) -> None:
    _open(page, server.url, "robot")
    page.wait_for_selector("#frame-svg path.obstacle", timeout=WAIT_MS)
    shapes = page.eval_on_selector_all(
        "#frame-svg path.obstacle", "ps => ps.map(p => p.dataset.obstacle + ':' + p.dataset.shape)"
    )
    assert sorted(shapes) == ["column:cylinder", "crate:mesh", "lamp:sphere", "pallet:box"]
    assert page.locator("#frame-svg line.obstacle-edge").count() == 12 + 2 * 32  # box, rims
    assert page.locator("#legend-obstacles").is_visible()
    assert page.locator("#legend-clearance").is_hidden()
    page.select_option("#cable-colour", "clearance")
    page.wait_for_function(
        "() => document.querySelectorAll('#frame-svg line.cable-line[data-clearance]').length"
        " === 8",
        timeout=WAIT_MS,
    )
    assert page.locator("#legend-clearance").is_visible()
    assert page.locator("#legend-tension").is_hidden()
    pose = [
        float(v) for v in (page.get_attribute("#frame-svg", "data-clearance-pose") or "").split(",")
    ]
    ref = _request(server.url, f"/robots/{ROBOT}/clearance", {"poses": [pose], "detail": "pairs"})
    shown = page.eval_on_selector_all(
        "#frame-svg line.cable-line",
        "ls => ls.map(l => [Number(l.dataset.cable), Number(l.dataset.clearance),"
        " l.getAttribute('stroke')])",
    )
    expect = _per_cable(ref, 8)
    for cable, value, stroke in shown:
        assert value == pytest.approx(expect[cable - 1], abs=1e-6)
        assert stroke in COLOURS
        # red exactly where the clearance is negative (margin 0)
        assert (stroke == "#c62828") == (expect[cable - 1] < 0)
    # the table lists each cable's clearance [mm] and its nearest solid
    rows = page.locator("#cable-table tr")
    assert rows.count() == 9
    first = rows.nth(1).inner_text()
    assert "cable " in first  # the nearest solid, cables numbered from 1 as in the table
    assert "cables[" not in first
    # move the pose toward the column: the colours follow (a new clearance answer)
    slider = page.locator("#pose-0")
    slider.focus()
    for _ in range(60):
        page.keyboard.press("ArrowRight")
    page.wait_for_function(
        "(p) => document.querySelector('#frame-svg').dataset.clearancePose !== p",
        arg=",".join(str(v) for v in pose),
        timeout=WAIT_MS,
    )
    _shot(page, "robot")
    assert page.cdpr_errors == []


def test_workspace_layers_and_obstacle_outlines(page: Any, server: LiveServer) -> None:
    _open(page, server.url, "workspace")
    page.fill("#ws-n", "20")
    page.check("#ws-interference")
    page.fill("#ws-margin", "0")
    page.click("#ws-submit")
    page.wait_for_selector("#ws-state[data-state=succeeded]", timeout=JOB_WAIT_MS)
    page.wait_for_selector("#ws-svg[data-cells='400']", timeout=WAIT_MS)
    job_id = page.locator("#ws-table tr td").first.inner_text().split(" ")[0]
    result = _request(server.url, f"/jobs/{job_id}/result")["result"]
    assert result["interference_margin"] == 0.0
    on = "() => document.querySelectorAll('#ws-svg rect.cell-on').length"
    assert page.evaluate(on) == sum(result["feasible"])
    for layer in ("clear", "feasible_and_clear"):
        page.select_option("#ws-layer", layer)
        page.wait_for_selector(f"#ws-svg[data-layer={layer}]", timeout=WAIT_MS)
        assert page.evaluate(on) == sum(result[layer]), layer
    assert 0 < sum(result["feasible_and_clear"]) < sum(result["feasible"])
    names = page.eval_on_selector_all(
        "#ws-svg path.obstacle", "ps => ps.map(p => p.dataset.obstacle)"
    )
    assert sorted(names) == ["column", "crate", "lamp", "pallet"]
    # the column spans the slice level, the lamp (z ≥ 2.2 m) does not
    assert "obstacle-off" not in (
        page.get_attribute("#ws-svg path[data-obstacle=column]", "class") or ""
    )
    assert "obstacle-off" in (page.get_attribute("#ws-svg path[data-obstacle=lamp]", "class") or "")
    assert "clear fraction" in page.locator("#ws-table").inner_text()
    page.wait_for_selector("#ws-img:not([hidden])", timeout=WAIT_MS)
    page.wait_for_function(
        "() => document.querySelector('#ws-img').naturalWidth > 1000", timeout=WAIT_MS
    )
    # the tilt map with the layer: the largest feasible and clear tilt
    page.fill("#ow-n", "8")
    page.fill("#ow-angle", "0.1")
    page.click("#ow-submit")
    page.wait_for_selector("#ow-svg[data-layer=max_clear_tilt][data-cells='64']", timeout=WAIT_MS)
    assert "clear at every orientation" in page.locator("#ow-state").inner_text()
    _shot(page, "workspace")
    assert page.cdpr_errors == []
