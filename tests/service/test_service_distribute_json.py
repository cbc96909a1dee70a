"""/distribute's JSON is its declared answer model's, byte for byte.

For a kernel answer (barycenter, sotda_corners, intermediate at redundancy 2) the route
serialises the fields and the details read straight from the kernel's record
(service/routes/tension.py ``distribution_json``); every other answer goes through
:class:`DistributionResponse`. Both must give the bytes the model gives (field names and
order, every number to the last digit, null for non-finite details), for every robot, method,
status and geometric model; bad input keeps FastAPI's 422 with its field.
"""

from __future__ import annotations

import json
import re
from collections import Counter
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api_schemas.tension import DistributionRequest, DistributionResponse
from models.presets import preset
from service.routes import tension
from service.routes.tension import distribution_json, distribution_response
from service.state import AppState
from solvers.tension import distribute
from solvers.tension.kernel.polygon import KernelDistribution
from solvers.tension.result import Method
from tests.robots_testlib import KERNEL_METHODS, kernel_method_sweep

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
LEAN = {**AUTH, "Content-Type": "application/json"}
STANDARD = {**AUTH, "Content-Type": "application/json; charset=utf-8"}
TIMING = re.compile(rb'"compute_us":[^,}]+')


def _untimed(raw: bytes) -> bytes:
    return TIMING.sub(b'"compute_us":0', raw)


def _model_bytes(d: Any, compute_us: float, m: int, model: str) -> bytes:
    answer = distribution_response(d, compute_us, m)
    answer.geometric_model = model  # type: ignore[assignment]
    answer.cable_model = "straight"
    return answer.__pydantic_serializer__.to_json(answer)


def test_the_record_s_json_is_the_answer_model_s() -> None:
    """distribution_json against the model path on the same answers (no clock in between)."""
    seen: Counter[str] = Counter()
    for name, robot, i, method, model, d in kernel_method_sweep(11, 80, 0.25):
        fast = distribution_json(d, 17.25, robot.m, model)
        if fast is None:  # details given with the answer (an empty polygon)
            assert "details" in d.__dict__
            seen[f"model path {d.status.value}"] += 1
            continue
        assert type(d) is KernelDistribution
        assert fast == _model_bytes(d, 17.25, robot.m, model), (name, i, method)
        seen[f"record {d.status.value}"] += 1
    assert seen["record feasible"] > 300, seen
    assert seen["model path infeasible"] > 50, seen


def test_non_finite_details_are_null_as_in_the_model() -> None:
    """A non-finite number of the details (here the stiffness behind the eigenvalue) is null
    on both paths; a non-finite polygon area is 0."""
    robot = preset("rowc")
    d = distribute(robot, robot.home_pose, method="intermediate", nu=0.5)
    assert type(d) is KernelDistribution
    out, kd, _, _ = d._record
    lay = kd.layout
    out[lay.stiffness] = np.nan
    out[lay.vertices] = np.inf
    fast = distribution_json(d, 1.0, robot.m, "I")
    assert fast is not None
    details = json.loads(fast)["details"]
    assert details["stability_eigenvalue"] is None
    assert details["polygon"]["vertices"][0][0] is None
    assert fast == _model_bytes(d, 1.0, robot.m, "I")


def _bodies() -> list[tuple[str, dict[str, Any]]]:
    """(robot, body) over the presets, every method, feasible and infeasible wrenches, bounds,
    both geometric models, the interference check and SOTDA directions."""
    out: list[tuple[str, dict[str, Any]]] = []
    for name in ("rowc", "romp", "camera4", "planar4"):
        home = preset(name).home_pose.tolist()
        out += [(name, {"method": m.value, "pose": home}) for m in Method]
        for method in KERNEL_METHODS:
            out += [
                (name, {"method": method, "nu": 0.7, "external_wrench": [0, 30, 0, 0, 0, 0]}),
                (name, {"method": method, "wrench": [0, 0, 5000, 0, 0, 0]}),  # infeasible
                (name, {"method": method, "t_min": 20.0, "t_max": 90.0}),
                (name, {"method": method, "model": "I", "direction": [1, 0, 0, 0, 0, 0]}),
                (name, {"method": method, "model": "II"}),
                (name, {"method": method, "check_interference": True}),
            ]
    return out


BODIES = _bodies()


@pytest.mark.parametrize(
    ("robot", "body"), BODIES, ids=[f"{r}-{i}" for i, (r, _) in enumerate(BODIES)]
)
def test_the_route_answers_the_model_s_bytes(
    client: TestClient, robot: str, body: dict[str, Any]
) -> None:
    url = f"/api/v1/robots/{robot}/distribute"
    raw = json.dumps(body)
    lean = client.post(url, content=raw, headers=LEAN)
    standard = client.post(url, content=raw, headers=STANDARD)  # FastAPI's own handler
    assert lean.status_code == standard.status_code, (lean.text, standard.text)
    if lean.status_code != 200:  # a method this robot does not serve, or a bad bound
        assert lean.status_code == 422, lean.text
        assert lean.json() == standard.json()
        assert lean.json()["error"]["field"]
        return
    assert _untimed(lean.content) == _untimed(standard.content)
    assert lean.headers["X-CDPR-Model"] == standard.headers["X-CDPR-Model"]
    # the declared model reads the answer back and writes the same bytes
    declared = DistributionResponse.model_validate_json(lean.content)
    assert declared.__pydantic_serializer__.to_json(declared) == lean.content
    if body["method"] in KERNEL_METHODS:  # deterministic: the model path, computed here
        state: AppState = client.app.state.cdpr  # type: ignore[attr-defined]
        rec = state.registry.get(robot)
        want = tension._distribute(DistributionRequest.model_validate(body), rec, state)
        assert _untimed(lean.content) == _untimed(want.__pydantic_serializer__.to_json(want))


@pytest.mark.parametrize(
    ("raw", "field"),
    [
        ('{"method": "intermediate", "nu": 1.0}', "nu"),
        ('{"method": "barycenter", "direction": [0, 0, 0, 0, 0, 0, 0]}', "direction"),
        ('{"method": "barycenter", "model": "III"}', "model"),
        ('{"method": "intermediate", "external_wrench": [0, 1e400, 0, 0, 0, 0]}', None),
        ('{"method": "sotda_corners", "t_max": [1, 2, 3]}', "t_max"),
        ('{"check_interference": true, "interference_margin": 1e9}', "interference_margin"),
    ],
)
def test_bad_input_is_a_422_with_its_field(client: TestClient, raw: str, field: str | None) -> None:
    url = "/api/v1/robots/rowc/distribute"
    lean = client.post(url, content=raw, headers=LEAN)
    standard = client.post(url, content=raw, headers=STANDARD)
    assert lean.status_code == 422, lean.text
    assert lean.json() == standard.json()
    if field is not None:
        assert lean.json()["error"]["field"].startswith(field), lean.text
