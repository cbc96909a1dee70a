"""POST /robots/{id}/polygon answers the real feasible set at every served redundancy.

r = 1 (camera4, a 7-cable ROWC), r = 2 (ROWC), r = 3 (9 cables), r = 4 (10 cables): the kind
names the set by its dimension, the status is the one /distribute gives for the barycenter,
every corner is a feasible tension set (W t = −w within the bounds), every facet holds for all
corners with equality on its own, and the barycenter, SO and IS points are the distribution's.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
KIND_OF_DIMENSION = {
    -1: "empty",
    0: "point",
    1: "segment",
    2: "polygon",
    3: "polytope",
    4: "polytope",
}
#: robot id -> its redundancy (each feasible at its home pose)
ROBOTS = {"camera4": 1, "poly7": 1, "rowc": 2, "poly9": 3, "poly10": 4}


def _extended(base: dict[str, Any], m: int, seed: int, name: str) -> dict[str, Any]:
    """The base definition with m cables: its cables repeated and perturbed (exit points
    ±0.2 m, anchors ±0.03 m, normal), without the declared crossings."""
    rng = np.random.default_rng(seed)
    d = copy.deepcopy(base)
    d["name"] = name
    cables = [copy.deepcopy(base["cables"][i % len(base["cables"])]) for i in range(m)]
    exit_shift, anchor_shift = rng.normal(0.0, 0.2, (m, 3)), rng.normal(0.0, 0.03, (m, 3))
    for c, de, da in zip(cables, exit_shift, anchor_shift, strict=True):
        c["exit_point"] = (np.asarray(c["exit_point"]) + de).tolist()
        c["anchor_point"] = (np.asarray(c["anchor_point"]) + da).tolist()
    d["cables"] = cables
    d["crossing_cables"] = []
    return d


@pytest.fixture(scope="module")
def robots(client: TestClient) -> dict[str, int]:
    base = client.get("/api/v1/robots/rowc").json()["definition"]
    for name, m, seed in (("poly7", 7, 1), ("poly9", 9, 0), ("poly10", 10, 0)):
        r = client.post(
            "/api/v1/robots", json={"definition": _extended(base, m, seed, name)}, headers=AUTH
        )
        assert r.status_code == 201, r.text
    return ROBOTS


def _pose(client: TestClient, rid: str) -> list[float]:
    home: list[float] = (
        client.get(f"/api/v1/robots/{rid}")
        .json()["definition"]
        .get("reference_poses", {})
        .get("home")
    )
    return home


def _bounds(client: TestClient, rid: str, m: int) -> tuple[np.ndarray, np.ndarray]:
    lim = client.get(f"/api/v1/robots/{rid}").json()["definition"]["tension_limits"]
    return np.broadcast_to(np.asarray(lim["min"], float), (m,)), np.broadcast_to(
        np.asarray(lim["max"], float), (m,)
    )


@pytest.mark.parametrize("rid", list(ROBOTS))
def test_polygon_is_the_feasible_set(client: TestClient, robots: dict[str, int], rid: str) -> None:
    """Property: each corner t_p + N λ balances the wrench and lies within [t_min, t_max]
    (1e-6 N); each facet n·λ ≤ offset holds at every corner and with equality at its own;
    the barycenter, SO and IS are /distribute's barycenter, sotda_corners and intermediate."""
    pose = _pose(client, rid)
    body = {"pose": pose, "nu": 0.5}
    r = client.post(f"/api/v1/robots/{rid}/polygon", json=body)
    assert r.status_code == 200, r.text
    p = r.json()
    m = len(p["particular"])
    assert p["redundancy"] == robots[rid]
    assert p["status"] == "feasible"
    assert p["dimension"] == p["redundancy"]
    assert p["kind"] == KIND_OF_DIMENSION[p["dimension"]]
    V, T = np.array(p["vertices"]), np.array(p["corner_tensions"])
    N, t_p = np.array(p["null_basis"]), np.array(p["particular"])
    assert N.shape == (m, p["redundancy"])
    assert V.shape == (T.shape[0], p["redundancy"])
    assert len(V) >= p["redundancy"] + 1  # a full-dimensional set has at least r + 1 corners
    assert np.allclose(t_p + V @ N.T, T, atol=1e-6)
    lo, hi = _bounds(client, rid, m)
    assert (lo - 1e-6 <= T).all()
    assert (hi + 1e-6 >= T).all()
    assert len(p["active"]) == len(V)
    assert all(len(a) >= p["redundancy"] for a in p["active"])  # a vertex: r active bounds
    assert len(p["facets"]) >= p["redundancy"] + 1
    for f in p["facets"]:
        n, b = np.array(f["normal"]), f["offset"]
        slack = b - V @ n
        assert (slack >= -1e-6).all(), f
        assert np.allclose(slack[f["vertices"]], 0.0, atol=1e-6), f
        assert f["bound"] in sum(([*p["active"][i]] for i in f["vertices"]), [])
    assert p["volume"] > 0
    bm, so, is_ = p["barycenter"], p["so"], p["intermediate"]
    lam = np.array(bm["lam"])
    assert (
        np.array([f["offset"] for f in p["facets"]])
        - np.array([f["normal"] for f in p["facets"]]) @ lam
        > 0
    ).all()  # interior
    for method, point in (("barycenter", bm), ("sotda_corners", so), ("intermediate", is_)):
        d = client.post(f"/api/v1/robots/{rid}/distribute", json={**body, "method": method}).json()
        assert point["status"] == d["status"], method
        assert np.allclose(point["tensions"], d["tensions"], atol=1e-6), method
    assert np.allclose(
        is_["lam"], np.array(bm["lam"]) + 0.5 * (np.array(so["lam"]) - lam), atol=1e-6
    )
    if p["redundancy"] == 1:
        assert V[0, 0] <= V[1, 0]  # a segment's ends in ascending order


@pytest.mark.parametrize("rid", list(ROBOTS))
def test_an_infeasible_wrench_is_empty_and_infeasible(
    client: TestClient, robots: dict[str, int], rid: str
) -> None:
    """kind 'empty' comes with the status of the distribution (infeasible), never with
    'feasible'; nothing to draw and no SO / IS point."""
    body = {"pose": _pose(client, rid), "external_wrench": [0.0, 50_000.0, 0, 0, 0, 0]}
    r = client.post(f"/api/v1/robots/{rid}/polygon", json=body)
    assert r.status_code == 200, r.text
    p = r.json()
    d = client.post(f"/api/v1/robots/{rid}/distribute", json=body).json()
    assert d["status"] == "infeasible"
    assert (p["kind"], p["status"], p["dimension"]) == ("empty", "infeasible", -1)
    assert p["vertices"] == []
    assert p["facets"] == []
    assert p["so"] is None
    assert p["intermediate"] is None
    assert p["redundancy"] == robots[rid]


def test_rowc_polygon_is_unchanged_in_shape(client: TestClient) -> None:
    """At r = 2 the corners stay counter-clockwise and every edge is a facet whose bound is
    active at both of its corners (what the console draws)."""
    r = client.post(
        "/api/v1/robots/rowc/polygon",
        json={"pose": ROWC_POSE, "external_wrench": [0, 30, 0, 0, 0, 0]},
    )
    p = r.json()
    V = np.array(p["vertices"])
    x, y = V[:, 0], V[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(p["area"])
    assert p["volume"] == pytest.approx(p["area"])
    assert len(p["facets"]) == len(V)
    for f in p["facets"]:
        i, j = f["vertices"]
        assert f["bound"] in p["active"][i]
        assert f["bound"] in p["active"][j]


def test_a_robot_without_a_served_feasible_set_is_refused(client: TestClient) -> None:
    """Redundancy 0 (6 cables): no set to show, 422 naming the robot (not a `method` the
    polygon route does not have)."""
    base = client.get("/api/v1/robots/rowc").json()["definition"]
    d = _extended(base, 6, 0, "poly6")
    d["cables"] = base["cables"][:6]
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    r = client.post("/api/v1/robots/poly6/polygon", json={})
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == "robot_id"
    assert "redundancy 1 to 4" in r.json()["error"]["message"]
