"""Workspace and orientation-workspace routes for robots with catenary cables: the map is the
domain's sagging map (one sagging statics per pose, as sag_workspace), bounded (413 naming
region), options it does not model are 422 naming them, and the job routes serve it too."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.definition import robot_from_dict
from models.presets import sagging_definition
from solvers.workspace.sag import MAX_SAG_SYNC_POSES, sag_workspace

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
SLICE = {"kind": "slice", "axis": "z", "value": 20.0, "shape": [3, 2], "inset": 1.0}


@pytest.fixture(scope="module")
def camera(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("camera4") | {"name": "camera4-sag-workspace"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()


@pytest.fixture(scope="module")
def romp(client: TestClient) -> dict[str, Any]:
    d = sagging_definition("romp") | {"name": "romp-sag-workspace"}
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()


def test_slice_is_the_sagging_map(client: TestClient, camera: dict[str, Any]) -> None:
    """Feasibility and margins per point equal sag_workspace's at the same points; the
    straight preset's map of the same slice refuses cells the catenary holds."""
    r = client.post(f"/api/v1/robots/{camera['id']}/workspace", json={"region": SLICE})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["n_points"] == 6
    robot = robot_from_dict(sagging_definition("camera4"))
    ref = sag_workspace(robot, np.asarray(body["points"]))
    assert body["feasible"] == ref.feasible.tolist()
    margin = np.array([np.nan if m is None else m for m in body["margin"]])
    np.testing.assert_allclose(margin, ref.margins, rtol=1e-9, equal_nan=True)
    assert body["feasible_fraction"] == pytest.approx(ref.fraction)
    straight = client.post("/api/v1/robots/camera4/workspace", json={"region": SLICE}).json()
    assert body["feasible_fraction"] >= straight["feasible_fraction"]


def test_bounds_and_unmodelled_options(client: TestClient, camera: dict[str, Any]) -> None:
    url = f"/api/v1/robots/{camera['id']}/workspace"
    n = int(np.ceil(np.sqrt(MAX_SAG_SYNC_POSES + 1)))
    r = client.post(url, json={"region": {"kind": "slice", "shape": [n, n]}})
    assert r.status_code == 413
    assert r.json()["error"]["field"] == "region"
    for name, value in (
        ("wrench_closure", True),
        ("remove_cable", 0),
        ("external_wrench_box", {"min": [-1.0] * 6, "max": [1.0] * 6}),
    ):
        r = client.post(url, json={"region": SLICE, name: value})
        assert r.status_code == 422, name
        assert r.json()["error"]["field"] == name


def test_orientation_map_of_a_sagging_romp(client: TestClient, romp: dict[str, Any]) -> None:
    """Two positions, a cone of 1 + 1·4 orientations: max_tilt per point; the upright ring
    alone is the position map's feasibility."""
    pts = [[0.0, -0.12, 1.0], [1.4, 1.0, 0.5]]
    r = client.post(
        f"/api/v1/robots/{romp['id']}/workspace/orientation",
        json={
            "region": {"kind": "points", "points": pts},
            "kind": "max_tilt",
            "half_angle": 0.1,
            "rings": 1,
            "azimuths": 4,
        },
    )
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["n_poses"] == 10
    upright = client.post(
        f"/api/v1/robots/{romp['id']}/workspace",
        json={"region": {"kind": "points", "points": pts}},
    ).json()
    for tilt, ok in zip(body["max_tilt"], upright["feasible"], strict=True):
        assert (tilt is not None) == ok
    assert body["max_tilt"][0] is not None


def test_workspace_job_of_a_catenary_robot(
    client: TestClient, camera: dict[str, Any], auth: dict[str, str]
) -> None:
    """The job answers the synchronous map's feasibility (serial, progress to 1)."""
    r = client.post(
        f"/api/v1/robots/{camera['id']}/workspace/jobs", json={"region": SLICE}, headers=auth
    )
    assert r.status_code == 202, r.text
    job = r.json()["id"]
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        info = client.get(f"/api/v1/jobs/{job}", headers=auth).json()
        if info["state"] in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.1)
    assert info["state"] == "succeeded", info
    res = client.get(f"/api/v1/jobs/{job}/result", headers=auth).json()
    sync = client.post(f"/api/v1/robots/{camera['id']}/workspace", json={"region": SLICE}).json()
    assert res["result"]["feasible"] == sync["feasible"]
