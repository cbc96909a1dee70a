"""POST /api/v1/tension/solve (raw problems): REST, the Python client and the CLI.

The same statuses and actions as /robots/{id}/distribute; shape errors are 422 naming the
field; a method that lacks its data (a stiffness model) is 422 with the reason.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from cdpr_client import ApiError, Client
from models.kinematics import wrench_matrix
from models.presets import preset
from models.stiffness import stiffness_matrix
from service.cli.commands import main

from .conftest import ROWC_POSE, TOKEN

URL = "/api/v1/tension/solve"


def rowc_problem(method: str = "barycenter") -> dict[str, Any]:
    """ROWC at its reference pose under the water jet (30 N along y) as a raw problem, with
    its stiffness model (cable stiffness and the per-tension K_a)."""
    rowc = preset("rowc")
    X = np.array(ROWC_POSE)
    W = wrench_matrix(rowc, X)
    w = np.array([0.0, 30.0, -14.0 * 9.81, 0.0, 0.0, 0.0])
    k = stiffness_matrix(rowc, X, np.zeros(8), gravity=False).cable_stiffness
    G = [stiffness_matrix(rowc, X, e, gravity=False).K_a.tolist() for e in np.eye(8)]
    return {
        "W": W.tolist(),
        "wrench": w.tolist(),
        "t_min": 10.0,
        "t_max": 150.0,
        "method": method,
        "nu": 0.5,
        "stiffness": {"probe": [0, 1, 0, 0, 0, 0], "cable_stiffness": k.tolist(), "per_tension": G},
    }


@pytest.mark.parametrize(
    "method",
    [
        "barycenter",
        "sotda_corners",
        "intermediate",
        "qp_min_norm",
        "qp_stiffness",
        "lp_feasibility",
    ],
)
def test_rest_answers_as_the_robot_route(client: TestClient, method: str) -> None:
    r = client.post(URL, json=rowc_problem(method))
    assert r.status_code == 200, r.text
    body = r.json()
    ref = client.post(
        "/api/v1/robots/rowc/distribute",
        json={
            "pose": ROWC_POSE,
            "external_wrench": [0, 30, 0, 0, 0, 0],
            "method": method,
            "nu": 0.5,
            "model": "I",
        },
    ).json()
    assert body["status"] == ref["status"] == "feasible"
    assert body["action"] == "none"
    assert body["redundancy"] == 2
    np.testing.assert_allclose(body["tensions"], ref["tensions"], atol=1e-6)


def test_rest_statuses_and_errors(client: TestClient) -> None:
    p = rowc_problem()
    p["wrench"] = [0, 3000.0, -137.34, 0, 0, 0]
    body = client.post(URL, json=p).json()
    assert body["status"] == "infeasible"
    assert body["action"] == "emergency_stop"
    three = rowc_problem()  # 3 rows of a 9-cable problem: redundancy 6 > 4 is refused
    three["W"] = [row + [0.1] for row in three["W"][:3]]
    three["wrench"] = three["wrench"][:3]
    three.pop("stiffness")
    r = client.post(URL, json=three)
    assert r.status_code == 422
    assert "redundancy 6" in r.text
    bad = rowc_problem()
    bad["wrench"] = bad["wrench"][:5]
    r = client.post(URL, json=bad)
    assert r.status_code == 422
    assert "wrench" in r.text
    nostiff = rowc_problem("sotda_corners")
    nostiff.pop("stiffness")
    r = client.post(URL, json=nostiff)
    assert r.status_code == 422
    assert "stiffness" in r.text


def test_client_and_cli(
    client: TestClient, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    transport: httpx.BaseTransport = client._transport
    with Client("http://testserver", token=TOKEN, transport=transport) as c:
        out = c.solve(**rowc_problem("sotda_exact"))
        assert out.status == "feasible"
        assert out.details["on_boundary"] in (True, False)
        with pytest.raises(ApiError) as err:
            c.solve(**dict(rowc_problem("sotda_exact"), stiffness=None))
        assert err.value.status == 422
    f = tmp_path / "problem.json"
    f.write_text(json.dumps(rowc_problem()))
    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    assert main([*base, "solve", str(f), "--method", "intermediate", "--nu", "0.3"]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert answer["status"] == "feasible"
    assert answer["method"] == "intermediate"
    assert main([*base, "solve", str(tmp_path / "missing.json")]) == 2
