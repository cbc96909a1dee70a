"""/distribute's lean route (service/routes/lean_route.py) answers as FastAPI's handler does.

A body sent as ``application/json`` is validated once from its bytes and the endpoint called
directly; any other content type (``application/json; charset=utf-8`` included) goes through
FastAPI's own handler. The same body under both content types must get the same answer:
status, error code, message and field for bad input, every field of a distribution (but its
``compute_us``) for good input.
"""

from __future__ import annotations

import json
from typing import Any

import fastapi.dependencies.utils
import fastapi.routing
import pytest
from fastapi.testclient import TestClient

from service.routes import tension
from service.routes.lean_route import JsonBodyRoute

from .conftest import ROWC_POSE, TOKEN

URL = "/api/v1/robots/rowc/distribute"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
LEAN = {**AUTH, "Content-Type": "application/json"}
STANDARD = {**AUTH, "Content-Type": "application/json; charset=utf-8"}

GOOD: list[dict[str, Any]] = [
    {},
    {"pose": ROWC_POSE},
    {
        "pose": ROWC_POSE,
        "method": "intermediate",
        "nu": 0.5,
        "external_wrench": [0, 30, 0, 0, 0, 0],
    },
    {"pose": ROWC_POSE, "method": "qp_min_norm"},  # not a stream method: the thread pool
    {"pose": ROWC_POSE, "wrench": [0, 0, 5000, 0, 0, 0]},  # infeasible: a status, no tensions
    {"pose": ROWC_POSE, "t_min": 10.0, "t_max": 150.0},
]

BAD: list[tuple[str, str | None]] = [
    ('{"nu": 1.5}', "nu"),
    ('{"pose": [1, 2, 3]}', "pose"),
    ('{"pose": [1.5, 0.35, 0.59, 0, 0, 9]}', "pose"),
    ('{"method": "nope"}', "method"),
    ('{"unknown": 1}', "unknown"),
    ('{"t_min": [10, 10]}', "t_min"),  # the endpoint's own check (InvalidInputError)
    ('{"t_min": 0.0}', "t_min"),
    ('{"pose": [1.5, 0.35, 0.59, 0, 0, NaN]}', "pose[5]"),
    ('{"nu": "x"}', "nu"),
    ('{"pose": ', None),  # not JSON
    ("[1, 2]", None),
    ('"text"', None),
]


@pytest.fixture
def no_fastapi_resolution(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Record every call of FastAPI's dependency resolution (its handler's path)."""
    calls: list[str] = []
    original = fastapi.dependencies.utils.solve_dependencies

    async def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs["request"].url.path)
        return await original(*args, **kwargs)

    monkeypatch.setattr(fastapi.routing, "solve_dependencies", spy)
    monkeypatch.setattr(fastapi.dependencies.utils, "solve_dependencies", spy)
    return calls


def _without_timing(answer: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in answer.items() if k != "compute_us"}


def test_distribute_is_a_lean_route() -> None:
    routes = [r for r in tension.router.routes if getattr(r, "path", "").endswith("/distribute")]
    assert len(routes) == 1
    assert isinstance(routes[0], JsonBodyRoute)


def test_good_bodies_take_the_lean_path(
    client: TestClient, no_fastapi_resolution: list[str]
) -> None:
    for body in GOOD:
        r = client.post(URL, content=json.dumps(body), headers=LEAN)
        assert r.status_code == 200, r.text
        assert r.headers["content-type"] == "application/json"
        assert r.headers["X-CDPR-Model"].startswith("rowc@")
    assert no_fastapi_resolution == []  # none went through FastAPI's handler
    r = client.post(URL, content=json.dumps(GOOD[1]), headers=STANDARD)
    assert r.status_code == 200
    assert no_fastapi_resolution == [URL]  # the other content type did


@pytest.mark.parametrize("body", GOOD)
def test_good_bodies_answer_as_fastapi_does(client: TestClient, body: dict[str, Any]) -> None:
    lean = client.post(URL, content=json.dumps(body), headers=LEAN)
    standard = client.post(URL, content=json.dumps(body), headers=STANDARD)
    assert lean.status_code == standard.status_code == 200
    assert _without_timing(lean.json()) == _without_timing(standard.json())
    assert lean.headers["X-CDPR-Model"] == standard.headers["X-CDPR-Model"]
    a = lean.json()
    if a["action"] != "none":  # the reply rule holds on the lean path
        assert a["tensions"] is None
        assert a["motor_torques"] is None


@pytest.mark.parametrize(("raw", "field"), BAD)
def test_bad_bodies_get_fastapi_s_422(client: TestClient, raw: str, field: str | None) -> None:
    lean = client.post(URL, content=raw, headers=LEAN)
    standard = client.post(URL, content=raw, headers=STANDARD)
    assert lean.status_code == 422, lean.text
    assert lean.json() == standard.json()
    if field is not None:
        assert lean.json()["error"]["field"] == field, lean.text


def test_other_content_types_and_empty_bodies_are_fastapi_s(client: TestClient) -> None:
    body = json.dumps({"pose": ROWC_POSE})
    for headers, content in (
        ({**AUTH, "Content-Type": "text/plain"}, body),
        (AUTH, body),  # no content type
        (LEAN, ""),
    ):
        r = client.post(URL, content=content, headers=headers)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] == "invalid_input"


def test_path_parameter_checks_hold(client: TestClient) -> None:
    body = json.dumps({"pose": ROWC_POSE})
    long_id = client.post(URL.replace("rowc", "r" * 65), content=body, headers=LEAN)
    assert long_id.status_code == 422, long_id.text
    assert long_id.json()["error"]["field"] == "robot_id"
    unknown = client.post(URL.replace("rowc", "nosuchrobot"), content=body, headers=LEAN)
    assert unknown.status_code == 404, unknown.text
    assert unknown.json()["error"]["field"] == "robot_id"


def test_credentials_are_still_checked(client: TestClient) -> None:
    """The auth middleware runs before the route: a wrong token is refused on the lean path;
    no token is the anonymous caller (``CDPR_ANONYMOUS=compute``: stateless routes open)."""
    body = json.dumps({"pose": ROWC_POSE})
    bad = {"Authorization": "Bearer wrong", "Content-Type": "application/json"}
    assert client.post(URL, content=body, headers=bad).status_code == 401
    anonymous = client.post(URL, content=body, headers={"Content-Type": "application/json"})
    assert anonymous.status_code == 200, anonymous.text
