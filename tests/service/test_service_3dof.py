"""3-DoF presets through the real app: distribution, stiffness, workspace,
trajectories and stops for planar4 and camera4; physics checked on the answers (W t = −w in the
robot's rows, bounds), planar inputs off the plane answered 422 naming the field."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

PLANAR_POSE = [0.2, -0.1, 0.0, 0.0, 0.0, 0.03]
CAMERA_POSE = [10.0, -5.0, 18.0, 0.0, 0.0, 0.0]


def _W(client: TestClient, robot: str, pose: list[float]) -> np.ndarray:
    r = client.post(f"/api/v1/robots/{robot}/wrench-matrix", json={"pose": pose})
    assert r.status_code == 200, r.text
    return np.array(r.json()["matrix"])


@pytest.mark.parametrize(
    ("robot", "pose", "ext"),
    [
        ("planar4", PLANAR_POSE, [4.0, -2.0, -30.0, 0.2, 0.1, 0.05]),
        ("camera4", CAMERA_POSE, [20.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ],
)
@pytest.mark.parametrize(
    "method", ["qp_min_norm", "closed_form_improved", "lp_feasibility", "qp_stiffness"]
)
def test_distribute(
    client: TestClient, robot: str, pose: list[float], ext: list[float], method: str
) -> None:
    body = {"pose": pose, "method": method, "external_wrench": ext}
    r = client.post(f"/api/v1/robots/{robot}/distribute", json=body)
    assert r.status_code == 200, r.text
    d = r.json()
    assert d["status"] == "feasible", d["message"]
    t, w = np.array(d["tensions"]), np.array(d["wrench"])
    W = _W(client, robot, pose)
    assert W.shape == (3, 4)
    assert w.shape == (3,)
    assert np.abs(W @ t + w).max() <= 1e-6 * (1 + np.abs(t).max())
    if robot == "planar4":  # fx, fy, mz of the external wrench; fz, mx, my are the table's
        np.testing.assert_allclose(w, [4.0, -2.0, 0.05], atol=1e-12)


def test_planar_requests_off_the_plane_are_422(client: TestClient) -> None:
    off = [0.2, -0.1, 0.0, 0.05, 0.0, 0.0]
    r = client.post(
        "/api/v1/robots/planar4/distribute", json={"pose": off, "method": "qp_min_norm"}
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "pose"
    lim = {"max_velocity": 0.5, "max_acceleration": 1.0, "max_jerk": 10.0}
    r = client.post(
        "/api/v1/robots/planar4/trajectories/point-to-point",
        json={
            "current": {"pose": [0, 0, 0, 0, 0, 0]},
            "target": [0.3, 0.1, 0.2, 0, 0, 0],
            "limits": lim,
        },
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "target"


def test_planar_trajectory_workspace_and_stop(client: TestClient) -> None:
    lim = {"max_velocity": 0.5, "max_acceleration": 1.0, "max_jerk": 10.0}
    r = client.post(
        "/api/v1/robots/planar4/trajectories/point-to-point",
        json={
            "current": {"pose": [0, 0, 0, 0, 0, 0]},
            "target": [0.3, 0.1, 0, 0, 0, 0.04],
            "limits": lim,
            "sampling": {"period": 0.01, "model": "I"},
        },
    )
    assert r.status_code == 200, r.text
    j = r.json()
    assert j["feasibility"] == "feasible"
    r = client.post(
        "/api/v1/robots/planar4/workspace",
        json={
            "region": {"kind": "slice", "axis": "z", "shape": [6, 5]},
            "orientations": [[0, 0, 0], [0, 0, 0.05]],
        },
    )
    assert r.status_code == 200, r.text
    assert 0.0 < r.json()["feasible_fraction"] < 1.0
    r = client.post(
        "/api/v1/robots/planar4/emergency-stop",
        json={"state": {"pose": [0, 0, 0, 0, 0, 0], "twist": [0.3, 0, 0, 0, 0, 0.1]}, "model": "I"},
    )
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "feasible"
    r = client.post(
        "/api/v1/robots/planar4/stiffness", json={"pose": PLANAR_POSE, "tensions": [40, 50, 60, 45]}
    )
    assert r.status_code == 200, r.text


def test_planar_stream(client: TestClient, auth: dict) -> None:
    """planar4 over the control stream: feasible tensions that match REST; an off-plane pose
    is an error reply naming the field, and the stream goes on."""
    import json

    url = "/api/v1/robots/planar4/stream?method=closed_form_improved"
    rest = client.post(
        "/api/v1/robots/planar4/distribute",
        json={"pose": PLANAR_POSE, "method": "closed_form_improved"},
    ).json()
    with client.websocket_connect(url, headers=auth) as ws:
        ws.send_text(json.dumps({"seq": 1, "pose": PLANAR_POSE}))
        reply = json.loads(ws.receive_text())
        assert reply["seq"] == 1
        assert reply["status"] == "feasible"
        np.testing.assert_allclose(reply["tensions"], rest["tensions"], atol=1e-6)
        ws.send_text(json.dumps({"seq": 2, "pose": [0.2, -0.1, 0.3, 0, 0, 0]}))
        bad = json.loads(ws.receive_text())
        assert bad["seq"] == 2
        assert bad["error"]["field"] == "pose"
        assert "off the plane" in bad["error"]["message"]
        assert bad["action"] == "emergency_stop"
        ws.send_text(json.dumps({"seq": 3, "pose": PLANAR_POSE}))
        assert json.loads(ws.receive_text())["status"] == "feasible"
