"""POST /robots/{id}/clearance through the real app: pairs, verdicts, obstacles from a stored
definition (a new version), detail 'worst', and 422/413 naming the field."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
API = "/api/v1/robots"


def test_rowc_home_pairs_and_crossing(client: TestClient) -> None:
    r = client.post(f"{API}/rowc/clearance", json={})
    assert r.status_code == 200
    j = r.json()
    assert j["model"] == "I"
    pairs = j["pairs"]
    assert len(pairs) == 28 + 8  # cable pairs, each cable against the platform
    crossing = [k for k, p in enumerate(pairs) if p["crossing"]]
    assert [pairs[k]["cables"] for k in crossing] == [[0, 3], [1, 2], [4, 7], [5, 6]]
    pose = j["poses"][0]
    # the lower pairs' centre lines meet at home: clearance −(d_i + d_j)/2
    np.testing.assert_allclose(
        [pose["clearances"][k] for k in crossing], -2 * np.sqrt(8.1e-7 / np.pi), atol=1e-12
    )
    assert pose["status"] == "interference"
    assert j["interference"] is True
    assert j["worst_pose"] == 0


def test_obstacle_in_a_new_version_and_detail_worst(
    client: TestClient, rowc_definition: dict[str, Any]
) -> None:
    """A stored robot with a box on cable 0's way: version 2 after adding it; the clearance of
    that pair is −(cable radius) and detail 'worst' sends one value per pose."""
    d = copy.deepcopy(rowc_definition)
    d["name"] = "rowc-cell"
    d["crossing_cables"] = []
    assert client.post(API, json={"definition": d}, headers=AUTH).status_code == 201
    A = np.array(d["cables"][0]["exit_point"])
    B = np.array(ROWC_POSE[:3]) + np.array(d["cables"][0]["anchor_point"])
    d["obstacles"] = [
        {
            "name": "block",
            "shape": "box",
            "centre": ((A + B) / 2).tolist(),
            "half_extents": [0.05, 0.05, 0.05],
        }
    ]
    up = client.put(f"{API}/rowc-cell", json={"definition": d, "expected_version": 1}, headers=AUTH)
    assert up.status_code == 200, up.text
    assert up.json()["version"] == 2
    j = client.post(
        f"{API}/rowc-cell/clearance", json={"poses": [ROWC_POSE, ROWC_POSE], "margin": 0.001}
    ).json()
    labels = [p["label"] for p in j["pairs"]]
    k = labels.index("cables[0]–block")
    assert j["poses"][0]["clearances"][k] == pytest.approx(-np.sqrt(8.1e-7 / np.pi), abs=1e-12)
    assert j["pairs"][-1]["label"] == "platform–block"
    w = client.post(
        f"{API}/rowc-cell/clearance", json={"poses": [ROWC_POSE], "detail": "worst"}
    ).json()
    assert w["poses"][0]["clearances"] is None
    assert w["poses"][0]["worst"] == pytest.approx(min(j["poses"][0]["clearances"]))
    assert len(w["poses"][0]["worst_points"]) == 2


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"margin": 11.0}, "margin"),
        ({"poses": [[1.5, 0.35, 0.59, 0, 0]]}, "poses"),
        ({"detail": "some"}, "detail"),
        ({"colour": 1}, "colour"),
    ],
)
def test_bad_requests_name_the_field(client: TestClient, body: dict[str, Any], field: str) -> None:
    r = client.post(f"{API}/rowc/clearance", json=body)
    assert r.status_code == 422
    assert field in (r.json()["error"]["field"] or "")


def test_mesh_file_sent_as_data_is_a_422_naming_it(
    client: TestClient, rowc_definition: dict[str, Any]
) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "rowc-file"
    d["obstacles"] = [{"name": "m", "shape": "mesh", "file": "part.stl"}]
    r = client.post(API, json={"definition": d}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "obstacles[0].file"


def test_cli_inlines_a_mesh_file_and_reports_clearances(
    tmp_path: Any, capsys: pytest.CaptureFixture[str], rowc_definition: dict[str, Any]
) -> None:
    """``cdpr robots create`` reads an OBJ beside the definition (the server stores its hull's
    vertices); ``cdpr clearance`` lists the pairs with the mesh."""
    import json

    from service.cli import main

    (tmp_path / "crate.obj").write_text(
        "".join(f"v {x} {y} {z}\n" for x in (0, 0.2) for y in (0, 0.2) for z in (0, 0.2))
    )
    d = dict(
        copy.deepcopy(rowc_definition),
        name="rowc-crate",
        obstacles=[
            {
                "name": "crate",
                "shape": "mesh",
                "file": "crate.obj",
                "pose": [1.4, 0.25, 0.0, 0, 0, 0],
            }
        ],
    )
    f = tmp_path / "cell.json"
    f.write_text(json.dumps(d))
    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    assert main([*base, "robots", "create", str(f)]) == 0
    capsys.readouterr()
    assert main([*base, "robots", "show", "rowc-crate"]) == 0
    stored = json.loads(capsys.readouterr().out)["definition"]["obstacles"][0]
    assert stored["source"] == "crate.obj"
    assert len(stored["vertices"]) == 8
    assert main([*base, "clearance", "rowc-crate", "--detail", "worst"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pairs"][-1]["label"] == "platform–crate"
    assert "clearances" not in out["poses"][0]  # null fields are left out when printed


def test_emergency_stop_checks_interference(client: TestClient) -> None:
    """ROMP with a 3 mm ball where cable 0's midpoint is after 0.1 m of travel along x: a
    0.6 s window stop from 0.5 m/s passes it (status 'interference', the pair named), the
    time-optimal stop ends before it (clear, with its proven bound)."""
    from models.kinematics import cable_geometry
    from models.presets import preset

    robot = preset("romp")
    X = robot.home_pose + np.array([0.1, 0, 0, 0, 0, 0])
    g = cable_geometry(robot, X, "II")
    point = 0.5 * (g.exit_points[0] + X[:3] + g.anchors[0])
    d = copy.deepcopy(client.get(f"{API}/romp").json()["definition"])
    d["name"] = "romp-ball"
    d["obstacles"] = [
        {"name": "ball", "shape": "sphere", "centre": point.tolist(), "radius": 0.003}
    ]
    assert client.post(API, json={"definition": d}, headers=AUTH).status_code == 201
    state = {"pose": robot.home_pose.tolist(), "twist": [0.5, 0, 0, 0, 0, 0]}
    base = {"state": state, "max_jerk": 100.0, "max_acceleration": 5.0, "interference": True}
    win = client.post(
        f"{API}/romp-ball/emergency-stop", json={**base, "strategy": "window", "window": 0.6}
    )
    assert win.status_code == 200, win.text
    w = win.json()
    assert w["status"] == "interference"
    assert w["clearance"]["status"] == "interference"
    assert w["clearance"]["pair"] == "cables[0]–ball"
    fast = client.post(f"{API}/romp-ball/emergency-stop", json=base).json()
    assert fast["status"] == "feasible"
    assert fast["clearance"]["status"] == "clear"
    assert fast["clearance"]["lower_bound"] >= 0.0
    off = client.post(
        f"{API}/romp-ball/emergency-stop",
        json={**base, "interference": False, "strategy": "window", "window": 0.6},
    ).json()
    assert off["status"] == "feasible"
    assert off["clearance"] is None


def test_point_to_point_reports_the_clearance_along_the_motion(client: TestClient) -> None:
    """ROMP point-to-point with sampling.interference: the clearance block is there, clear at
    margin 0 with a proven non-negative bound; without it, null."""
    home = [0.0, -0.12, 1.5175, 0, 0, 0]
    body = {
        "current": {"pose": home},
        "target": [0.3, 0.08, 1.6175, 0, 0, 0.1],
        "limits": {"max_velocity": 0.5, "max_acceleration": 1.0, "max_jerk": 5.0},
        "sampling": {"include_samples": False, "interference": True},
    }
    r = client.post(f"{API}/romp/trajectories/point-to-point", json=body)
    assert r.status_code == 200, r.text
    cl = r.json()["clearance"]
    assert cl["status"] == "clear"
    assert 0.0 <= cl["lower_bound"] <= cl["min_clearance"]
    body["sampling"] = {"include_samples": False}
    assert (
        client.post(f"{API}/romp/trajectories/point-to-point", json=body).json()["clearance"]
        is None
    )
