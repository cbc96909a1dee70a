"""The analytic centre and smooth slack methods through the real app: /distribute with their
parameters, the wrench_error status and its threshold action, 422 naming the field."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.presets import preset
from solvers.tension import distribute

ROWC_POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
URL = "/api/v1/robots/rowc/distribute"


@pytest.mark.parametrize("method", ["analytic_centre", "analytic_centre_weighted", "smooth_slack"])
def test_literature_methods_match_the_library(client: TestClient, method: str) -> None:
    body = {"pose": ROWC_POSE, "method": method, "stiffness_gain": 1.0}
    r = client.post(URL, json=body)
    assert r.status_code == 200, r.text
    d = r.json()
    assert d["status"] == "feasible"
    assert d["action"] == "none"
    assert d["details"]["converged"] is True
    gain = 0.0 if method == "analytic_centre" else 1.0  # the plain centre has no weights
    ref = distribute(preset("rowc"), np.array(ROWC_POSE), method=method, stiffness_gain=gain)
    np.testing.assert_allclose(d["tensions"], ref.tensions, rtol=1e-12)


def test_barrier_weights_on_the_wire(client: TestClient) -> None:
    plain = client.post(URL, json={"pose": ROWC_POSE, "method": "analytic_centre"}).json()
    pair = [[4.0] * 8, [1.0] * 8]  # lower barriers 4×: more pretension
    d = client.post(
        URL, json={"pose": ROWC_POSE, "method": "analytic_centre_weighted", "barrier_weights": pair}
    ).json()
    assert d["status"] == "feasible"
    assert min(np.subtract(d["tensions"], plain["tensions"])) > 0.0


def test_wrench_error_status_and_threshold(client: TestClient) -> None:
    body = {"pose": ROWC_POSE, "method": "smooth_slack", "external_wrench": [0, 0, -400, 0, 0, 0]}
    stop = client.post(URL, json=body).json()
    assert stop["status"] == "wrench_error"
    assert stop["action"] == "emergency_stop"
    assert stop["feasible"] is False
    err = stop["details"]["wrench_error"]
    assert err > 1.0
    assert stop["details"]["wrench_error_bound"] >= stop["details"]["wrench_error_2"]
    go = client.post(URL, json={**body, "wrench_error_threshold": 2 * err}).json()
    assert go["status"] == "wrench_error"
    assert go["action"] == "none"
    # the reply rule: the stop carries them as a diagnostic, the continue as a command
    assert stop["tensions"] is None
    assert go["tensions"] == stop["diagnostic_tensions"]
    ac = client.post(URL, json={**body, "method": "analytic_centre"}).json()
    assert ac["status"] == "infeasible"
    assert ac["action"] == "emergency_stop"


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("penalty", 0.0),
        ("penalty", 1e17),
        ("stiffness_gain", -1.0),
        ("wrench_error_threshold", -0.5),
        ("barrier_weights", [1.0, 0.0]),
        ("barrier_weights", [1.0, 2.0, 3.0]),  # not one per cable: the solver names it
    ],
)
def test_bad_parameters_are_422_naming_the_field(
    client: TestClient, field: str, value: object
) -> None:
    r = client.post(URL, json={"pose": ROWC_POSE, "method": "smooth_slack", field: value})
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"].split(".")[0].split("[")[0] == field
