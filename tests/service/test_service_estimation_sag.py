"""Payload estimation of robots with catenary cables on the service: /estimation/payload and
the recursive sessions answer with the catenary model (equal to the domain's estimate), the
measured tensions are at the exit unless ``tension_at`` says anchor, bad input is 422 naming
the field."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers.estimation import estimate_payload
from solvers.estimation.payload.reduced import estimate_payload_reduced
from solvers.estimation.sag_sim import sag_payload_data

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
TILTS = np.radians([[0, 0, 0], [15, 0, 0], [0, 15, 0], [0, 0, 15], [10, 10, 10]])
ROMP_POSES = np.c_[np.tile([0.0, 0.0, 1.5], (5, 1)), TILTS]
CAMERA_POSES = np.array([[0, 0, 20, 0, 0, 0], [20, 10, 10, 0, 0, 0], [-20, 10, 30, 0, 0, 0]], float)


def _create(client: TestClient, name: str) -> str:
    d = sagging_definition(name) | {"name": f"{name}-sag-est"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    rid: str = r.json()["id"]
    return rid


@pytest.fixture(scope="module")
def romp(client: TestClient) -> dict[str, Any]:
    robot = robot_from_dict(sagging_definition("romp"))
    data = sag_payload_data(robot, ROMP_POSES, 615.0, (0.09, 0.01, -0.12))
    return {"id": _create(client, "romp"), "robot": robot, "data": data}


@pytest.fixture(scope="module")
def camera(client: TestClient) -> dict[str, Any]:
    robot = robot_from_dict(sagging_definition("camera4"))
    data = sag_payload_data(robot, CAMERA_POSES, robot.platform.mass)
    return {"id": _create(client, "camera4"), "robot": robot, "data": data}


def test_payload_of_a_sagging_romp(client: TestClient, romp: dict[str, Any]) -> None:
    """The answer is the domain's catenary estimate (exit tensions): 615 kg and the CoM."""
    d = romp["data"]
    body = {"poses": d.poses.tolist(), "tensions": d.exit_tensions.tolist(), "tension_std": 8.0}
    r = client.post(f"/api/v1/robots/{romp['id']}/estimation/payload", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    e = estimate_payload(romp["robot"], d.poses, d.exit_tensions, model="II", tension_std=8.0)
    assert out["mass"] == pytest.approx(e.mass, rel=1e-12)
    assert out["mass"] == pytest.approx(615.0, abs=1e-6)
    np.testing.assert_allclose(out["com"], [0.09, 0.01, -0.12], atol=1e-8)
    assert out["std_mass"] == pytest.approx(e.std_mass, rel=1e-12)
    anchor = body | {"tensions": d.anchor_tensions.tolist(), "tension_at": "anchor"}
    r = client.post(f"/api/v1/robots/{romp['id']}/estimation/payload", json=anchor)
    assert r.status_code == 200, r.text
    assert r.json()["mass"] == pytest.approx(615.0, abs=1e-6)


def test_payload_of_a_sagging_camera(client: TestClient, camera: dict[str, Any]) -> None:
    """camera4 (point mass): the mass from the exit readings; the straight preset reading
    the same numbers is 40–60 % heavy."""
    d = camera["data"]
    body = {"poses": d.poses.tolist(), "tensions": d.exit_tensions.tolist()}
    r = client.post(f"/api/v1/robots/{camera['id']}/estimation/payload", json=body)
    assert r.status_code == 200, r.text
    e = estimate_payload_reduced(camera["robot"], d.poses, d.exit_tensions)
    assert r.json()["mass"] == pytest.approx(e.mass, rel=1e-12)
    assert r.json()["mass"] == pytest.approx(d.mass, abs=1e-8)
    straight = client.post("/api/v1/robots/camera4/estimation/payload", json=body).json()
    assert 1.4 * d.mass < straight["mass"] < 1.6 * d.mass


def test_bad_input_is_422_naming_the_field(client: TestClient, camera: dict[str, Any]) -> None:
    d = camera["data"]
    url = f"/api/v1/robots/{camera['id']}/estimation/payload"
    body = {"poses": d.poses.tolist(), "tensions": d.exit_tensions.tolist()}
    r = client.post(url, json=body | {"tension_at": "middle"})
    assert r.status_code == 422
    low = body | {"tensions": [[5.0] * 4] * len(d.poses)}
    r = client.post(url, json=low)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == "tensions"


def test_session_of_a_sagging_robot(client: TestClient, romp: dict[str, Any]) -> None:
    """A recursive session (λ = 1) ends at the batch estimate; its config keeps tension_at
    only when given."""
    d = romp["data"]
    r = client.post(
        f"/api/v1/robots/{romp['id']}/estimation/sessions",
        json={"forgetting": 1.0, "tension_std": 8.0},
        headers=AUTH,
    )
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert "tension_at" not in r.json()["config"]
    samples = [
        {"pose": p.tolist(), "tensions": t.tolist()}
        for p, t in zip(d.poses, d.exit_tensions, strict=True)
    ]
    r = client.post(
        f"/api/v1/estimation/sessions/{sid}/samples", json={"samples": samples}, headers=AUTH
    )
    assert r.status_code == 200, r.text
    assert r.json()["estimate"]["mass"] == pytest.approx(615.0, abs=1e-6)
    r = client.post(
        f"/api/v1/robots/{romp['id']}/estimation/sessions",
        json={"tension_at": "anchor"},
        headers=AUTH,
    )
    assert r.status_code == 201, r.text
    assert r.json()["config"]["tension_at"] == "anchor"


def test_calibration_job_of_a_sagging_robot(client: TestClient, romp: dict[str, Any]) -> None:
    """POST calibration/jobs with sag data (ROMP, known orientations, noise-free): the job
    runs the catenary model and recovers the exit points; simulate and missing tensions are
    422 naming the field; the expected accuracy (catenary sensitivities) answers."""
    from solvers.estimation.sag_sim import simulate_sag_calibration
    from tests.testlib import wait_until

    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform([-0.6, -0.6, 0.4], [0.6, 0.6, 1.6], (16, 3)), np.zeros((16, 3))]
    sim = simulate_sag_calibration(romp["robot"], X, "M3")
    d = sim.data
    data = {
        "delta_lengths": d.delta_lengths.tolist(),
        "pose_guesses": d.pose_guesses.tolist(),
        "initial_lengths_guess": d.initial_lengths_guess.tolist(),
        "exit_points_guess": d.exit_points_guess.tolist(),
        "tensions": d.tensions.tolist(),
    }
    url = f"/api/v1/robots/{romp['id']}/calibration/jobs"
    body = {"data": data, "model": "M3", "known_orientations": True}
    r = client.post(url, json=body, headers=AUTH)
    assert r.status_code == 202, r.text
    job = r.json()["id"]
    wait_until(
        lambda: (
            client.get(f"/api/v1/jobs/{job}").json()["state"]
            in ("succeeded", "failed", "cancelled")
        ),
        "the sag calibration job",
    )
    out = client.get(f"/api/v1/jobs/{job}/result").json()
    res = out.get("result", out)
    assert res["status"] == "converged", res
    err = np.abs(np.asarray(res["exit_points"]) - sim.true_exit_points).max()
    assert err < 1e-8
    r = client.post(url, json={"simulate": {}}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "simulate"
    no_t = body | {"data": {k: v for k, v in data.items() if k != "tensions"}}
    r = client.post(url, json=no_t, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "data.tensions"
    r = client.post(
        f"/api/v1/robots/{romp['id']}/calibration/expected-accuracy",
        json={"poses": X.tolist(), "known_orientations": True},
        headers=AUTH,
    )
    assert r.status_code == 200, r.text
    assert r.json()["max_exit_point_std"] is not None
