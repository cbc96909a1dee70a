"""Calibration design of robots with catenary cables on the service: GET /robots/{id} lists
every calibration capability as served and each route answers (the domain's catenary
accuracy); bad input stays 422 naming the field."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers.estimation import experiment_design as ed

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
GAUGE = ["A2x", "A2y", "A2z", "A3y", "A3z", "A4z"]
_rng = np.random.default_rng(0)
POSES = np.c_[_rng.uniform([-0.6, -0.6, 0.4], [0.6, 0.6, 1.6], (14, 3)), np.zeros((14, 3))]


@pytest.fixture(scope="module")
def romp(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("romp") | {"name": "romp-sag-design"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return {"id": r.json()["id"], "robot": robot_from_dict(sagging_definition("romp"))}


def test_capabilities_list_every_calibration_route_served(
    client: TestClient, romp: dict[str, Any]
) -> None:
    caps = {
        c["capability"]: c
        for c in client.get(f"/api/v1/robots/{romp['id']}").json()["capabilities"]
    }
    for key in ("calibration", "calibration_design"):
        assert caps[key]["served"], caps[key]
    assert caps["calibration_design"]["reason"] is None
    # served, with the parts that stay straight named (the equilibrium rows, the simulator)
    assert "equilibrium" in caps["calibration"]["reason"]


def test_expected_accuracy_of_a_sagging_robot(client: TestClient, romp: dict[str, Any]) -> None:
    """The answer is the domain's catenary expected accuracy (M3, known orientations)."""
    body = {
        "poses": POSES.tolist(),
        "model": "M3",
        "fixed": GAUGE,
        "known_orientations": True,
        "encoder_noise": 1e-5,
    }
    url = f"/api/v1/robots/{romp['id']}/calibration/expected-accuracy"
    r = client.post(url, json=body, headers=AUTH)
    assert r.status_code == 200, r.text
    ref = ed.expected_accuracy(
        romp["robot"], POSES, 1e-5, model="M3", fixed=GAUGE, known_orientations=True
    )
    got = r.json()
    np.testing.assert_allclose(got["exit_point_std"], ref.exit_point_std, rtol=1e-9)
    assert got["max_exit_point_std"] == pytest.approx(ref.max_exit_point_std, rel=1e-9)
    bad = client.post(url, json=body | {"encoder_noise": -1.0}, headers=AUTH)
    assert bad.status_code == 422
    assert "encoder_noise" in bad.json()["error"]["field"]
    far = POSES.copy()
    far[2, :3] = [0.0, 0.0, 40.0]
    bad = client.post(url, json=body | {"poses": far.tolist()}, headers=AUTH)
    assert bad.status_code == 422, bad.text
    assert bad.json()["error"]["field"] == "poses"


def test_design_of_a_sagging_robot(client: TestClient, romp: dict[str, Any]) -> None:
    """Given candidates: 200 with n poses among them; too many generated candidates is 422
    naming grid."""
    url = f"/api/v1/robots/{romp['id']}/calibration/design"
    body = {
        "candidates": POSES.tolist(),
        "n_poses": 8,
        "model": "M3",
        "fixed": GAUGE,
        "known_orientations": True,
        "encoder_noise": 1e-5,
    }
    r = client.post(url, json=body, headers=AUTH)
    assert r.status_code == 200, r.text
    out = r.json()
    assert len(out["poses"]) == 8
    assert out["feasible_candidates"] == 14
    assert out["accuracy"]["max_exit_point_std"] is not None
    body = {k: v for k, v in body.items() if k != "candidates"} | {"grid": 8}
    r = client.post(url, json=body, headers=AUTH)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == "grid"
