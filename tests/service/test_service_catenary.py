"""A robot with catenary cables on the service: its summary names the cable model, /distribute
answers with the sagging statics (named in the answer, figures in details.catenary, equal to
the domain's), a refused method is 422 naming the field, and the stream refuses it at open
with the reason."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers.tension.sag import distribute_sag

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def camera(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("camera4") | {"name": "camera4-sag"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()


def test_summary_names_the_cable_model(client: TestClient, camera: dict[str, Any]) -> None:
    assert camera["cable_model"] == "catenary"
    assert client.get("/api/v1/robots/romp").json()["cable_model"] == "straight"
    listed = {r["id"]: r["cable_model"] for r in client.get("/api/v1/robots").json()["robots"]}
    assert listed[camera["id"]] == "catenary"


def test_distribute_uses_the_catenaries(client: TestClient, camera: dict[str, Any]) -> None:
    """The answer is the domain's distribute_sag (tensions to 1e-9 N), cable_model catenary,
    with the fixed point's figures; the straight preset's answer says straight."""
    rid = camera["id"]
    r = client.post(f"/api/v1/robots/{rid}/distribute", json={"method": "qp_min_norm"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["cable_model"] == "catenary"
    assert body["status"] == "feasible"
    robot = robot_from_dict(sagging_definition("camera4"))
    s = distribute_sag(robot, robot.home_pose, method="qp_min_norm")
    np.testing.assert_allclose(body["tensions"], s.distribution.tensions, rtol=0, atol=1e-9)
    fig = body["details"]["catenary"]
    assert fig["converged"]
    assert fig["iterations"] == s.iterations
    np.testing.assert_allclose(fig["exit_tensions"], s.exit_tensions, rtol=1e-12)
    assert min(fig["sag_ratio"]) > 1e-2
    straight = client.post("/api/v1/robots/camera4/distribute", json={}).json()
    assert straight["cable_model"] == "straight"


def test_refused_method_is_422_naming_the_field(client: TestClient, camera: dict[str, Any]) -> None:
    rid = camera["id"]
    r = client.post(f"/api/v1/robots/{rid}/distribute", json={"method": "sotda_grid"})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "method"
    assert "grid" in r.json()["error"]["message"]
    r = client.post(
        f"/api/v1/robots/{rid}/distribute", json={"method": "smooth_slack", "penalty": 1e6}
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "penalty"


def test_definition_without_linear_mass_is_422(client: TestClient) -> None:
    d = sagging_definition("camera4") | {"name": "camera4-massless"}
    d["cable_material"]["linear_mass"] = 0.0
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "cable_material.linear_mass"


def test_stream_refuses_sagging_cables_at_open(
    client: TestClient, camera: dict[str, Any], auth: dict[str, str]
) -> None:
    """Closed with 1008 naming cable_model and the reason (the per-message cost)."""
    url = f"/api/v1/robots/{camera['id']}/stream"
    closed: WebSocketDisconnect | None = None
    with client.websocket_connect(url, headers=auth) as ws:
        try:
            ws.send_json({"seq": 1, "pose": [0.0, 0.0, 20.0, 0.0, 0.0, 0.0]})
            ws.receive_json()
        except WebSocketDisconnect as exc:
            closed = exc
    assert closed is not None
    assert closed.code == 1008
    assert "cable_model" in closed.reason
    assert "per message" in closed.reason


def test_cable_lengths_carry_the_unstrained_lengths(
    client: TestClient, camera: dict[str, Any]
) -> None:
    """/cable-lengths of a catenary robot: the domain's sag_lengths per pose (1e-9 m) with
    their statuses; a straight robot's answer has none."""
    from solvers.tension.sag import sag_lengths

    poses = [[x, 0.5 * x, 20.0, 0.0, 0.0, 0.0] for x in (-10.0, 0.0, 10.0)]
    r = client.post(f"/api/v1/robots/{camera['id']}/cable-lengths", json={"poses": poses})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["cable_model"] == "catenary"
    assert body["statuses"] == ["feasible"] * 3
    want = sag_lengths(robot_from_dict(sagging_definition("camera4")), np.array(poses))
    np.testing.assert_allclose(
        body["unstrained_lengths"], want.unstrained_lengths, rtol=0, atol=1e-9
    )
    plain = client.post("/api/v1/robots/camera4/cable-lengths", json={"poses": poses}).json()
    assert plain["cable_model"] == "straight"
    assert plain["unstrained_lengths"] is None


def test_forward_kinematics_with_catenaries(client: TestClient, camera: dict[str, Any]) -> None:
    """/forward-kinematics of a catenary robot takes the unstrained lengths of /cable-lengths
    and returns the pose to 1e-9 m, its anchor tensions and sag ratios; tensions are refused
    with the field named."""
    rid = camera["id"]
    robot = robot_from_dict(sagging_definition("camera4"))
    X = robot.home_pose
    r = client.post(f"/api/v1/robots/{rid}/cable-lengths", json={"poses": [X.tolist()]})
    assert r.status_code == 200, r.text
    lengths = r.json()["unstrained_lengths"][0]
    r = client.post(f"/api/v1/robots/{rid}/forward-kinematics", json={"lengths": lengths})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["cable_model"] == "catenary"
    assert body["status"] == "converged"
    assert np.abs(np.array(body["pose"]) - X).max() <= 1e-9
    assert len(body["anchor_tensions"]) == robot.m
    assert all(0.0 < s < 0.1 for s in body["sag_ratio"])
    r = client.post(
        f"/api/v1/robots/{rid}/forward-kinematics",
        json={"lengths": lengths, "tensions": [100.0] * robot.m},
    )
    assert r.status_code == 422
    assert "tensions" in r.text
    straight = client.post(
        "/api/v1/robots/romp/forward-kinematics", json={"lengths": [1.0] * 8}
    ).json()
    assert straight["cable_model"] == "straight"


def test_sag_check_route(client: TestClient, camera: dict[str, Any]) -> None:
    """/sag-check: camera4's home pose is not negligible (the domain's figures), bad input is
    422 naming the field, a straight robot is refused with the reason."""
    from solvers.workspace.sag import sag_negligible

    rid = camera["id"]
    robot = robot_from_dict(sagging_definition("camera4"))
    points = [robot.home_pose[:3].tolist(), [10.0, 5.0, 20.0]]
    r = client.post(f"/api/v1/robots/{rid}/sag-check", json={"points": points})
    assert r.status_code == 200, r.text
    body = r.json()
    v = sag_negligible(robot, points)
    assert body["negligible"] is False
    assert body["worst_tension_error"] == pytest.approx(v.worst_tension, rel=1e-9)
    assert body["worst_length_error"] == pytest.approx(v.worst_length, rel=1e-9)
    assert len(body["tension_errors"]) == 2
    for bad, field in (
        ({"points": [[1.0, 2.0]]}, "points"),
        ({"points": [[1.0, 2.0, 3.0], [1.0]]}, "points"),
        ({"points": points, "tension_tolerance": 0}, "tension_tolerance"),
    ):
        r = client.post(f"/api/v1/robots/{rid}/sag-check", json=bad)
        assert r.status_code == 422, r.text
        assert field in r.text
    r = client.post("/api/v1/robots/romp/sag-check", json={"points": [[0.0, 0.0, 1.0]]})
    assert r.status_code == 422
    assert "linear_mass" in r.text
