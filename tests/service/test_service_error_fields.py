"""An error names the field that caused it, and the Python and REST bounds agree.

A non-finite ``t_min`` is reported on ``t_min`` (entry i of a per-cable bound on ``t_min[i]``),
an off-plane entry k of ``poses`` on ``poses[k]``, a robot version that does not exist on the
request's version field (a robot that does not exist on ``robot_id``). A lower tension bound
must be positive (a cable below it goes slack): Python refuses ``t_min = 0`` as REST does.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.errors import InvalidInputError
from models.kinematics import cable_lengths
from models.presets import preset
from solvers.tension import distribute
from solvers.tension.problem import solve_problem

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
NAN = math.nan


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"t_min": NAN}, "t_min"),
        ({"t_max": NAN}, "t_max"),
        ({"t_min": [10.0] * 7 + [NAN]}, "t_min[7]"),
        ({"t_max": [150.0] * 3 + [math.inf] + [150.0] * 4}, "t_max[3]"),
        ({"t_min": 0.0}, "t_min"),
        ({"t_min": [10.0, 0.0, *[10.0] * 6]}, "t_min[1]"),
        ({"t_min": -5.0}, "t_min"),
        ({"t_min": 200.0}, "t_min"),
        ({"t_max": 1e12}, "t_max"),
    ],
)
def test_python_bounds_name_the_offending_field(kwargs: dict[str, Any], field: str) -> None:
    robot = preset("rowc")
    for method in ("barycenter", "qp_min_norm"):
        with pytest.raises(InvalidInputError) as err:
            distribute(robot, np.array(ROWC_POSE), method=method, **kwargs)
        assert err.value.field == field, (method, err.value.message)


def test_python_refuses_a_zero_lower_bound_like_rest(client: TestClient) -> None:
    """t_min = 0 is refused on every surface: distribute, a raw problem, the REST routes."""
    W = np.eye(3, 4)
    W[:, 3] = -1.0
    with pytest.raises(InvalidInputError) as err:
        solve_problem(W, np.zeros(3), 0.0, 10.0, method="barycenter")
    assert err.value.field == "t_min"
    for url, body in (
        ("/api/v1/robots/rowc/distribute", {"pose": ROWC_POSE, "t_min": 0.0}),
        (
            "/api/v1/tension/solve",
            {"W": W.tolist(), "wrench": [0, 0, 0], "t_min": 0.0, "t_max": 10.0},
        ),
    ):
        r = client.post(url, json=body)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["field"] == "t_min"
    r = client.post(
        "/api/v1/tension/solve",
        json={"W": W.tolist(), "wrench": [0, 0, 0], "t_min": 1.0, "t_max": 10.0},
    )
    assert r.status_code == 200, r.text  # a positive bound is served


def test_rest_non_finite_bound_is_reported_on_it(client: TestClient) -> None:
    """JSON NaN (which Python's json accepts) in t_min is an error on t_min, not on t_max."""
    for field in ("t_min", "t_max"):
        r = client.post(
            "/api/v1/robots/rowc/distribute",
            content=f'{{"pose": {ROWC_POSE}, "{field}": NaN}}',
            headers={"Content-Type": "application/json"},
        )
        assert r.status_code == 422, r.text
        assert r.json()["error"]["field"] == field


def test_off_plane_entry_of_a_batch_is_named(client: TestClient) -> None:
    robot = preset("planar4")
    home = np.asarray(robot.home_pose, dtype=float)
    poses = np.tile(home, (5, 1))
    poses[3, 2] += 0.1  # off the plane
    with pytest.raises(InvalidInputError) as err:
        cable_lengths(robot, poses, name="poses")
    assert err.value.field == "poses[3]"
    with pytest.raises(InvalidInputError) as err:
        cable_lengths(robot, poses[3])
    assert err.value.field == "pose"
    r = client.post("/api/v1/robots/planar4/cable-lengths", json={"poses": poses.tolist()})
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == "poses[3]"
    poses[3, 2] -= 0.1
    assert (
        client.post(
            "/api/v1/robots/planar4/cable-lengths", json={"poses": poses.tolist()}
        ).status_code
        == 200
    )


def test_missing_version_names_the_version_field(
    client: TestClient, rowc_definition: dict[str, Any]
) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "fields-versions"
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    rid = r.json()["id"]
    for url, field in (
        (f"/api/v1/robots/{rid}/versions/1/diff/99", "b"),
        (f"/api/v1/robots/{rid}/versions/99/diff/1", "a"),
        ("/api/v1/robots/rowc/versions/7/diff/1", "a"),
        ("/api/v1/robots/no-such-robot/versions/1/diff/1", "robot_id"),
    ):
        r = client.get(url)
        assert r.status_code == 404, (url, r.text)
        assert r.json()["error"]["field"] == field, url
    r = client.post(f"/api/v1/robots/{rid}/rollback", json={"to_version": 99}, headers=AUTH)
    assert r.status_code == 404, r.text
    assert r.json()["error"]["field"] == "to_version"
    r = client.post(f"/api/v1/robots/{rid}/payload/rollback", json={"to_version": 5}, headers=AUTH)
    assert r.status_code == 404, r.text
    assert r.json()["error"]["field"] == "to_version"
    assert client.delete(f"/api/v1/robots/{rid}", headers=AUTH).status_code == 200
