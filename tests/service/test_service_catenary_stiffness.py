"""POST /stiffness and the SOTDA family on the service for a robot with catenary cables: the
answer is the domain's catenary stiffness (named cable_model catenary), a tension too small
to hang is a status, and /distribute serves sotda_corners with the catenaries' K."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.catenary_stiffness import catenary_stiffness
from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers.tension.sag import distribute_sag

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def camera(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("camera4") | {"name": "camera4-sag-stiffness"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()


def test_stiffness_is_the_catenaries(client: TestClient, camera: dict[str, Any]) -> None:
    """K, its parts and the displacement equal the domain's (barycenter tensions); the
    straight preset still answers cable_model straight, and is 30× stiffer at home."""
    r = client.post(
        f"/api/v1/robots/{camera['id']}/stiffness",
        json={"wrench_increment": [0, 1.0, 0, 0, 0, 0]},
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["status"] == "ok"
    assert body["cable_model"] == "catenary"
    robot = robot_from_dict(sagging_definition("camera4"))
    s = distribute_sag(robot, robot.home_pose)
    assert s.cables is not None
    K = catenary_stiffness(robot, robot.home_pose, s.cables)
    np.testing.assert_allclose(body["K"], K.K, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(body["K_p"], K.K_c, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(body["cable_stiffness"], K.axial_stiffness, rtol=1e-9)
    np.testing.assert_allclose(body["tensions"], s.distribution.tensions, rtol=1e-9)
    dx = np.asarray(body["displacement"])
    np.testing.assert_allclose(dx, K.displacement([0, 1.0, 0, 0, 0, 0]), rtol=1e-9)
    straight = client.post(
        "/api/v1/robots/camera4/stiffness", json={"wrench_increment": [0, 1.0, 0, 0, 0, 0]}
    ).json()
    assert straight["cable_model"] == "straight"
    assert dx[1] > 30 * straight["displacement"][1]


def test_given_tensions_and_a_tension_too_small_to_hang(
    client: TestClient, camera: dict[str, Any]
) -> None:
    """Given anchor tensions fix the unstrained lengths; 1 N cannot hold 80 m of aramid:
    status infeasible with an emergency stop, no matrices; 0 N is 422 naming tensions."""
    url = f"/api/v1/robots/{camera['id']}/stiffness"
    ok = client.post(url, json={"tensions": [300.0] * 4}).json()
    assert ok["status"] == "ok"
    assert ok["tensions"] == pytest.approx([300.0] * 4)
    low = client.post(url, json={"tensions": [1.0] * 4}).json()
    assert low["status"] == "infeasible"
    assert low["action"] == "emergency_stop"
    assert low["K"] is None
    r = client.post(url, json={"tensions": [0.0] * 4})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "tensions"


def test_distribute_serves_sotda_with_the_catenaries(
    client: TestClient, camera: dict[str, Any]
) -> None:
    """sotda_exact answers the domain's tensions (to 1e-9 N), with the catenaries' stiffness
    named in details; sotda_corners, which does not settle on camera4, is a 200 with
    solver_error and the reason."""
    robot = robot_from_dict(sagging_definition("camera4"))
    url = f"/api/v1/robots/{camera['id']}/distribute"
    r = client.post(url, json={"method": "sotda_exact"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["status"] == "feasible"
    assert body["details"]["so_stiffness"] == "catenary"
    s = distribute_sag(robot, robot.home_pose, method="sotda_exact")
    np.testing.assert_allclose(body["tensions"], s.distribution.tensions, atol=1e-9)
    r = client.post(url, json={"method": "sotda_corners"})
    assert r.status_code == 200
    assert r.json()["status"] == "solver_error"
    assert "stiffness-oriented" in r.json()["message"]
