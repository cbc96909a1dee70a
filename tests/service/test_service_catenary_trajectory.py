"""Trajectory routes for a robot with catenary cables: the samples' tensions are the sagging
statics' (the domain's sample), bounded (413 naming sampling.period with the reason), the
options that compute with straight cables are 422 naming them, stop plans are refused, and
the capability summary says what is refused."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers import trajectory as tr
from solvers.trajectory.sampling import MAX_SAG_SYNC_SAMPLES

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
HOME = [0.0, 0.0, 20.0, 0.0, 0.0, 0.0]
TARGET = [5.0, 3.0, 22.0, 0.0, 0.0, 0.0]
LIMITS = {"max_velocity": 2.0, "max_acceleration": 1.0, "max_jerk": 5.0}


@pytest.fixture(scope="module")
def camera(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("camera4") | {"name": "camera4-sag-trajectory"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()


def _body(period: float, **sampling: Any) -> dict[str, Any]:
    return {
        "current": {"pose": HOME},
        "target": TARGET,
        "limits": LIMITS,
        "sampling": {"period": period, "model": "I", **sampling},
    }


def test_point_to_point_samples_with_sag(client: TestClient, camera: dict[str, Any]) -> None:
    r = client.post(f"/api/v1/robots/{camera['id']}/trajectories/point-to-point", json=_body(0.5))
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["feasibility"] == "feasible"
    robot = robot_from_dict(sagging_definition("camera4"))
    traj = tr.plan_point_to_point(
        robot,
        tr.MotionState(pose=np.array(HOME), twist=np.zeros(6), acceleration=np.zeros(6)),
        np.array(TARGET),
        tr.Limits.of(2.0, 1.0, 5.0),
    )
    s = tr.sample(robot, traj, 0.5, "I")
    np.testing.assert_allclose(body["samples"]["tensions"], s.tensions, rtol=0, atol=1e-9)
    straight = client.post(
        "/api/v1/robots/camera4/trajectories/point-to-point", json=_body(0.5)
    ).json()
    assert np.all(np.array(body["samples"]["tensions"]) > straight["samples"]["tensions"])


def test_bounds_and_refusals(client: TestClient, camera: dict[str, Any]) -> None:
    base = f"/api/v1/robots/{camera['id']}"
    period = 4.5 / (MAX_SAG_SYNC_SAMPLES + 10)  # the move lasts ~4.7 s
    r = client.post(f"{base}/trajectories/point-to-point", json=_body(period))
    assert r.status_code == 413
    assert r.json()["error"]["field"] == "sampling.period"
    assert "catenary" in r.json()["error"]["message"]
    r = client.post(f"{base}/trajectories/point-to-point", json=_body(0.5, interference=True))
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "sampling.interference"
    r = client.post(
        f"{base}/trajectories/path",
        json={
            "waypoints": [HOME[:3], TARGET[:3]],
            "limits": LIMITS,
            "timing": "time_optimal",
            "sampling": {"period": 0.5, "model": "I"},
        },
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "timing"
    r = client.post(
        f"{base}/emergency-stop",
        json={"state": {"pose": HOME, "twist": [0.5, 0, 0, 0, 0, 0]}, "strategy": "time_optimal"},
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "robot_id"
    summary = client.get(f"/api/v1/robots/{camera['id']}").json()
    caps = {c["capability"]: c for c in summary["capabilities"]}
    assert caps["trajectory"]["served"]
    assert "emergency-stop" in caps["trajectory"]["reason"]
