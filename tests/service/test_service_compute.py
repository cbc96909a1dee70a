"""Geometry, wrench matrix, lengths, distribution (all methods), polygon and stiffness through the
real app; physics checked on the answers (W t = −w, bounds), not only shapes."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

ROWC_POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
METHODS = [
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_grid",
    "sotda_corners",
    "sotda_exact",
    "intermediate",
    "qp_min_norm",
    "qp_reference",
    "qp_stiffness",
    "lp_feasibility",
    "analytic_centre",
    "analytic_centre_weighted",
    "smooth_slack",
]


def _W(client: TestClient, robot: str, pose: list[float]) -> np.ndarray:
    r = client.post(f"/api/v1/robots/{robot}/wrench-matrix", json={"pose": pose})
    assert r.status_code == 200
    return np.array(r.json()["matrix"])


def test_geometry_and_lengths_agree(client: TestClient) -> None:
    g = client.post("/api/v1/robots/romp/geometry", json={"model": "II"}).json()
    assert g["model"] == "II"
    assert len(g["lengths"]) == 8
    L = np.array(g["lengths"])
    assert np.allclose(L, np.array(g["free_lengths"]) + np.array(g["wrap_lengths"]))
    u = np.array(g["unit_vectors"])
    assert np.allclose(np.linalg.norm(u, axis=1), 1.0)
    # ROMP: q = R l / r_w with R = 40, r_w = 0.06
    assert np.allclose(g["motor_positions"], L * 40 / 0.06)
    r = client.post(
        "/api/v1/robots/romp/cable-lengths", json={"poses": [g["pose"], g["pose"]], "model": "II"}
    )
    assert r.status_code == 200
    assert np.allclose(r.json()["lengths"], [L, L])


def test_wrench_matrix_rank(client: TestClient) -> None:
    j = client.post("/api/v1/robots/rowc/wrench-matrix", json={"pose": ROWC_POSE}).json()
    W = np.array(j["matrix"])
    assert W.shape == (6, 8)
    assert j["rank"] == 6
    assert np.allclose(np.linalg.norm(W[:3], axis=0), 1.0)


@pytest.mark.parametrize("method", METHODS)
def test_distribute_every_method(client: TestClient, method: str) -> None:
    body = {"pose": ROWC_POSE, "method": method, "nu": 0.5, "external_wrench": [0, 30, 0, 0, 0, 0]}
    r = client.post("/api/v1/robots/rowc/distribute", json=body)
    assert r.status_code == 200, r.text
    d = r.json()
    assert d["method"] == method
    assert d["compute_us"] > 0
    # the reply rule: a stop (pseudo_inverse, bounds ignored) sends its candidate as a
    # diagnostic, never as tensions
    applicable = d["action"] == "none"
    assert (d["tensions"] is None) is not applicable
    t = np.array(d["tensions"] if applicable else d["diagnostic_tensions"])
    W = _W(client, "rowc", ROWC_POSE)
    assert np.abs(W @ t + np.array(d["wrench"])).max() <= 1e-6 * (1 + np.abs(t).max())
    if method != "pseudo_inverse":
        assert d["status"] == "feasible"
        assert d["action"] == "none"
        assert (t >= 10).all()  # exactly: applicable answers are clamped into the bounds
        assert (t <= 150).all()
        # tensions -> motor torques: τ = t r_w / R, ROWC r_w = 0.04, R = 5
        assert np.allclose(d["motor_torques"], t * 0.04 / 5)
    else:
        assert d["motor_torques"] is None


def test_infeasible_is_200_with_emergency_stop(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/rowc/distribute",
        json={"pose": ROWC_POSE, "external_wrench": [0, 5000, 0, 0, 0, 0]},
    )
    assert r.status_code == 200
    assert r.json()["status"] == "infeasible"
    assert r.json()["action"] == "emergency_stop"
    assert r.json()["feasible"] is False


def test_polygon_methods_by_redundancy(
    client: TestClient, rowc_definition: dict, auth: dict
) -> None:
    """Redundancy 1 (7 cables) is served by the polytope methods: 200 with a
    status; redundancy 0 (6 cables) is 422 naming the field."""
    for m in (7, 6):
        d = dict(rowc_definition)
        d["name"] = f"rowc{m}"
        d["cables"] = rowc_definition["cables"][:m]  # type: ignore[index]
        d["crossing_cables"] = [p for p in d["crossing_cables"] if max(p) < m]  # type: ignore
        r = client.post("/api/v1/robots", json={"definition": d}, headers=auth)
        assert r.status_code == 201, r.text
    r = client.post("/api/v1/robots/rowc7/distribute", json={"pose": ROWC_POSE})
    assert r.status_code == 200
    body = r.json()
    assert body["action"] == ("none" if body["feasible"] else "emergency_stop")
    r = client.post("/api/v1/robots/rowc6/distribute", json={"pose": ROWC_POSE})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "method"
    r = client.post(
        "/api/v1/robots/rowc7/distribute", json={"pose": ROWC_POSE, "method": "qp_min_norm"}
    )
    assert r.status_code == 200
    body = r.json()
    assert len(body["tensions"] if body["action"] == "none" else body["diagnostic_tensions"]) == 7


def test_polygon(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/rowc/polygon",
        json={"pose": ROWC_POSE, "nu": 0.5, "external_wrench": [0, 30, 0, 0, 0, 0]},
    )
    assert r.status_code == 200, r.text
    p = r.json()
    assert p["kind"] == "polygon"
    assert p["status"] == "feasible"
    V = np.array(p["vertices"])
    assert V.shape[1] == 2
    assert len(V) >= 3
    assert p["area"] > 0
    x, y = V[:, 0], V[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # counter-clockwise
    bm, so, is_ = (np.array(p[k]["tensions"]) for k in ("barycenter", "so", "intermediate"))
    assert np.allclose(is_, bm + 0.5 * (so - bm), atol=1e-6)
    assert len(p["active"]) == len(V)
    # empty polygon: infeasible wrench -> 200, kind 'empty'
    r = client.post(
        "/api/v1/robots/rowc/polygon",
        json={"pose": ROWC_POSE, "external_wrench": [0, 5000, 0, 0, 0, 0]},
    )
    assert r.status_code == 200
    assert r.json()["kind"] == "empty"
    assert r.json()["status"] == "infeasible"


def test_stiffness_displacement(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/rowc/stiffness",
        json={"pose": ROWC_POSE, "wrench_increment": [0, 1, 0, 0, 0, 0]},
    )
    assert r.status_code == 200, r.text
    s = r.json()
    K = np.array(s["K"])
    assert np.allclose(K, np.array(s["K_p"]) + np.array(s["K_a"]))
    assert np.allclose(K @ np.array(s["displacement"]), [0, 1, 0, 0, 0, 0], atol=1e-8)
    r = client.post("/api/v1/robots/rowc/stiffness", json={"tensions": [50.0] * 3})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "tensions"


def test_bad_input_names_the_field(client: TestClient) -> None:
    cases = [
        ({"pose": [1, 2, 3]}, "pose"),
        ({"pose": ROWC_POSE, "method": "nope"}, "method"),
        ({"pose": ROWC_POSE, "nu": 1.0}, "nu"),
        ({"pose": ROWC_POSE, "t_min": [1.0, 2.0]}, "t_min"),
        ({"pose": ROWC_POSE, "unknown": 1}, "unknown"),
    ]
    for body, field in cases:
        r = client.post("/api/v1/robots/rowc/distribute", json=body)
        assert r.status_code == 422, (body, r.text)
        assert r.json()["error"]["field"] == field, (body, r.json())
    r = client.post(
        "/api/v1/robots/rowc/distribute",
        content=b"{not json",
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422
