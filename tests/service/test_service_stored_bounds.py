"""Every number that is stored is bounded (api_schemas/limits.py): payload mass, CoM and inertia,
robot-definition coordinates, masses and every other value; out of range is 422 naming the
field, never a 500 and never stored."""

from __future__ import annotations

import copy
from typing import Any

import pytest
from fastapi.testclient import TestClient

from api_schemas import limits
from models import definition

ROBOT = "bounds-rowc"


@pytest.fixture(scope="module")
def robot(client: TestClient) -> str:
    d = client.get("/api/v1/robots/rowc").json()["definition"]
    r = client.post(
        "/api/v1/robots",
        json={"definition": d, "id": ROBOT},
        headers={"Authorization": "Bearer test-token-0123456789"},
    )
    assert r.status_code == 201, r.text
    return ROBOT


def test_the_definition_bounds_are_the_wire_limits() -> None:
    """The definition loader reads the wire's bounds module (api_schemas/limits.py)."""
    assert definition.MAX_COORDINATE is limits.MAX_POSITION
    assert definition.MAX_MASS is limits.MAX_MASS
    assert definition.MAX_CABLES is limits.MAX_CABLES


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"mass": 1.0, "inertia": [[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]]}, "inertia.1"),
        ({"mass": 1.0, "inertia": [[1e308, 0, 0], [0, 1, 0], [0, 0, 1]]}, "inertia.0.0"),
        ({"mass": 1.0, "inertia": [[1e300, 0, 0], [0, 1, 0], [0, 0, 1]]}, "inertia.0.0"),
        ({"mass": 1.0, "com": [0.0, 1e308, 0.0]}, "com.1"),
        ({"mass": 1e300}, "mass"),
        ({"estimate": {"mass": 10.0, "com": [1e300, 0.0, 0.0]}}, "estimate.com.0"),
    ],
)
def test_payload_out_of_range_is_422_naming_the_field(
    client: TestClient, auth: dict[str, str], robot: str, body: dict[str, Any], field: str
) -> None:
    before = client.get(f"/api/v1/robots/{robot}/payload/versions").json()["versions"]
    r = client.put(f"/api/v1/robots/{robot}/payload", json=body, headers=auth)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"].replace("[", ".").replace("]", "") == field
    after = client.get(f"/api/v1/robots/{robot}/payload/versions").json()["versions"]
    assert after == before  # nothing stored


def test_a_payload_in_range_is_stored(client: TestClient, auth: dict[str, str], robot: str) -> None:
    r = client.put(
        f"/api/v1/robots/{robot}/payload",
        headers=auth,
        json={"mass": 1.0, "inertia": [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]},
    )
    assert r.status_code == 200, r.text
    assert r.json()["inertia"][0][0] == pytest.approx(0.1)


def _set(d: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(d)
    target: Any = out
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return out


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("cables", 0, "exit_point", 0), 1e308, "cables[0].exit_point[0]"),
        (("cables", 2, "exit_point", 1), 2e4, "cables[2].exit_point[1]"),
        (("platform", "mass"), 1e300, "platform.mass"),
        (("platform", "com", 2), -1e10, "platform.com[2]"),
        (("cable_material", "young_modulus"), 1e300, "cable_material.young_modulus"),
        (("tension_limits", "max"), 10**400, "tension_limits.max"),
    ],
)
def test_definition_magnitudes_are_bounded(
    client: TestClient,
    auth: dict[str, str],
    rowc_definition: dict[str, Any],
    path: tuple[Any, ...],
    value: Any,
    field: str,
) -> None:
    bad = _set(rowc_definition, path, value)
    r = client.post("/api/v1/robots", json={"definition": bad, "id": "bounds-bad"}, headers=auth)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == field
    assert client.get("/api/v1/robots/bounds-bad").status_code == 404
