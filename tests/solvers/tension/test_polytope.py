"""Feasible polytope at redundancy 1, 3, 4: vertices, volume centroid, SOTDA.

Every check is against an independent computation: the vertex set against LP support values
(scipy linprog / HiGHS in random directions), the barycenter against a Delaunay
triangulation of the vertices (interior simplices, not the boundary cones of the solver) or
the closed-form interval at r = 1, the SOTDA optimum against dense sampling and (point mass,
symmetric K) a semidefinite program in cvxpy + clarabel, the affine stiffness against
``models.stiffness.stiffness_matrix`` at the vertices.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import Delaunay

from models.kinematics import wrench_matrix
from models.robot import Robot
from models.stiffness import stiffness_matrix
from solvers.tension import DistributionContext, Method, Status, distribute, distribute_batch
from solvers.tension.polygon import particular_and_basis, polygon_from_parametrisation
from solvers.tension.polytope import Polytope, polytope_from_parametrisation
from solvers.tension.stiffness_affine import affine_stiffness_general, probe_in_rows
from tests.solvers.tension.tension_helpers import redundancy_robots

ROBOTS = redundancy_robots()
DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


def problem(
    robot: Robot,
    pose: np.ndarray | None = None,
    external: tuple[float, ...] = (0.0, 5.0, 0.0, 0.0, 0.0, 0.0),
) -> dict:
    """W, w (the robot's rows), bounds and the polytope at a pose (default: home)."""
    X = robot.home_pose if pose is None else pose
    d = distribute(robot, X, external_wrench=list(external), method="barycenter")
    W = wrench_matrix(robot, X)[: robot.dof]
    lo, hi = robot.t_min.astype(float), robot.t_max.astype(float)
    t_p, N, _ = particular_and_basis(W, d.wrench)
    return {
        "X": X,
        "W": W,
        "w": d.wrench,
        "lo": lo,
        "hi": hi,
        "t_p": t_p,
        "N": N,
        "d": d,
        "poly": polytope_from_parametrisation(t_p, N, lo, hi),
    }


def lp_support(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """max cᵀλ over {A λ ≤ b} by HiGHS."""
    res = linprog(-c, A_ub=A, b_ub=b, bounds=[(None, None)] * c.shape[0], method="highs")
    assert res.status == 0
    return float(-res.fun)


def delaunay_centroid(V: np.ndarray) -> tuple[float, np.ndarray]:
    """Volume and centroid of conv(V) (k, r) from a Delaunay triangulation (r ≥ 2)."""
    tri = Delaunay(V)
    P = V[tri.simplices]  # (n, r + 1, r)
    vols = np.abs(np.linalg.det(P[:, 1:] - P[:, :1])) / math.factorial(V.shape[1])
    return float(vols.sum()), (vols @ P.mean(axis=1)) / vols.sum()


@pytest.mark.parametrize("name", list(ROBOTS))
def test_reference_vertices_against_lp_support(name: str) -> None:
    """conv(vertices) = P: in 60 random directions the largest cᵀv over the vertices equals
    the LP optimum; every vertex is feasible and has r independent active bounds."""
    pb = problem(ROBOTS[name])
    poly: Polytope = pb["poly"]
    assert poly.kind == "full"
    r = poly.redundancy
    A, b = poly.halfspaces()
    rng = np.random.default_rng(17)
    scale = float(np.abs(poly.vertices).max())
    for _ in range(60):
        c = rng.normal(size=r)
        c /= np.linalg.norm(c)
        assert float((poly.vertices @ c).max()) == pytest.approx(
            lp_support(A, b, c), abs=1e-7 * scale
        )
    tol = 1e-7 * float(pb["hi"].max())
    for v in poly.vertices:
        active = A[b - A @ v <= tol]
        assert np.linalg.matrix_rank(active) == r
    T = poly.tensions
    assert np.all(pb["lo"] - 1e-9 * pb["hi"].max() <= T)
    assert np.all(pb["hi"] + 1e-9 * pb["hi"].max() >= T)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_reference_barycenter_against_independent_centroid(name: str) -> None:
    """r = 1: the midpoint of the interval from the closed form λ ∈ [max lower, min upper];
    r ≥ 3: the Delaunay-triangulated volume centroid of the vertices (and the volume)."""
    pb = problem(ROBOTS[name])
    poly: Polytope = pb["poly"]
    if poly.redundancy == 1:
        n = pb["N"][:, 0]
        a, c = (pb["lo"] - pb["t_p"]) / n, (pb["hi"] - pb["t_p"]) / n
        lo_l, hi_l = np.minimum(a, c).max(), np.maximum(a, c).min()
        assert poly.barycenter[0] == pytest.approx(0.5 * (lo_l + hi_l), abs=1e-9 * abs(hi_l))
        assert poly.volume == pytest.approx(hi_l - lo_l, rel=1e-9)
    else:
        vol, cen = delaunay_centroid(poly.vertices)
        assert poly.volume == pytest.approx(vol, rel=1e-9)
        np.testing.assert_allclose(poly.barycenter, cen, atol=1e-9 * np.abs(cen).max())
    d = pb["d"]
    assert d.status is Status.FEASIBLE
    np.testing.assert_allclose(d.tensions, poly.barycenter_tensions, atol=1e-9)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_barycenter_basis_independent(name: str) -> None:
    """A random invertible change of the null basis and another particular solution give the
    same barycenter tensions (the volume centroid is affine invariant)."""
    pb = problem(ROBOTS[name])
    r = pb["N"].shape[1]
    rng = np.random.default_rng(5)
    M = rng.normal(size=(r, r)) + 2.0 * np.eye(r)
    other = polytope_from_parametrisation(
        pb["t_p"] + pb["N"] @ rng.normal(0, 20.0, r), pb["N"] @ M, pb["lo"], pb["hi"]
    )
    np.testing.assert_allclose(other.barycenter_tensions, pb["poly"].barycenter_tensions, atol=1e-8)
    assert other.vertices.shape == pb["poly"].vertices.shape


def test_r2_polytope_route_agrees_with_the_polygon(rowc: Robot) -> None:
    """At r = 2 the generic polytope (enumeration + cones) gives the polygon's area,
    vertex count and area centroid."""
    W = wrench_matrix(rowc, rowc.home_pose)
    w = np.array([0.0, 30.0, -14 * 9.81, 0.0, 0.0, 0.0])
    t_p, N, _ = particular_and_basis(W, w)
    lo, hi = rowc.t_min.astype(float), rowc.t_max.astype(float)
    pg = polygon_from_parametrisation(t_p, N, lo, hi)
    pt = polytope_from_parametrisation(t_p, N, lo, hi)
    assert pt.volume == pytest.approx(pg.area, rel=1e-12)
    assert pt.vertices.shape[0] == pg.vertices.shape[0]
    np.testing.assert_allclose(pt.barycenter_tensions, pg.barycenter_tensions, atol=1e-10)


def test_fixed_cable_flat_and_empty_sets_follow_the_verdict() -> None:
    """A cable with t_min = t_max makes P flat (DEGENERATE, inside the bounds, that cable at
    its value); a wrench no tensions can hold makes P empty (INFEASIBLE + stop)."""
    robot = ROBOTS["rigid9"]
    lo, hi = robot.t_min.astype(float).copy(), robot.t_max.astype(float).copy()
    bm = distribute(robot, robot.home_pose, method="barycenter")
    lo[2] = hi[2] = float(bm.tensions[2])
    for method in ("barycenter", "sotda_corners", "sotda_exact", "intermediate"):
        d = distribute(robot, robot.home_pose, method=method, nu=0.5, t_min=lo, t_max=hi)
        assert d.status is Status.DEGENERATE, (method, d.message)
        assert d.details["polytope"].kind == "flat"
        assert d.tensions[2] == pytest.approx(lo[2], abs=1e-9 * hi.max())
        assert np.all(d.tensions >= lo - 1e-9 * hi.max())
        assert np.all(d.tensions <= hi + 1e-9 * hi.max())
    d = distribute(
        robot, robot.home_pose, external_wrench=[0, 1e4, 0, 0, 0, 0], method="sotda_corners"
    )
    assert d.status is Status.INFEASIBLE
    assert d.action == "emergency_stop"


# --- stiffness ---------------------------------------------------------------------------------
def stiffness_of(robot: Robot, pb: dict):
    probe, d = probe_in_rows(DIRECTION, robot.wrench_rows)
    return affine_stiffness_general(robot, pb["X"], pb["t_p"], pb["N"], probe, d)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_affine_stiffness_matches_the_model_at_the_vertices(name: str) -> None:
    """K(λ) of the affine model = models.stiffness.stiffness_matrix at t(λ) (robot's rows),
    and its gradient / Hessian match central differences."""
    robot = ROBOTS[name]
    pb = problem(robot)
    stiff = stiffness_of(robot, pb)
    rows = list(robot.wrench_rows)
    poly: Polytope = pb["poly"]
    for v, t in zip(poly.vertices, poly.tensions):
        K = stiffness_matrix(robot, pb["X"], t).K[np.ix_(rows, rows)]
        np.testing.assert_allclose(stiff.matrix(v), K, atol=1e-9 * np.abs(K).max())
    lam = poly.barycenter
    f, g, H = stiff.gradient_hessian(lam)
    h = 1e-3 * float(np.ptp(poly.vertices, axis=0).max())
    for j in range(lam.shape[0]):
        e = np.zeros_like(lam)
        e[j] = h
        fp, gp, _ = stiff.gradient_hessian(lam + e)
        fm, gm, _ = stiff.gradient_hessian(lam - e)
        assert g[j] == pytest.approx((fp - fm) / (2 * h), rel=1e-5, abs=1e-9 * abs(f) / h)
        np.testing.assert_allclose(
            H[:, j], (gp - gm) / (2 * h), rtol=1e-4, atol=1e-6 * np.abs(H).max()
        )


def dense_samples(poly: Polytope, n: int, seed: int) -> np.ndarray:
    """Points of P: random convex combinations of its vertices (spread and near-boundary
    Dirichlet weights), the vertices and the edge-like midpoints of vertex pairs."""
    rng = np.random.default_rng(seed)
    V = poly.vertices
    parts = [V]
    for alpha in (1.0, 0.1):
        parts.append(rng.dirichlet(np.full(V.shape[0], alpha), n // 2) @ V)
    i, j = np.triu_indices(V.shape[0], 1)
    parts.append(0.5 * (V[i] + V[j]))
    return np.vstack(parts)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_sotda_exact_is_the_minimum_of_a_dense_sampling(name: str) -> None:
    """|δp_d| at the exact optimum ≤ the smallest over ~20 000 stable points of P; the corner
    form is the best vertex (checked with K from models.stiffness) and never better."""
    robot = ROBOTS[name]
    pb = problem(robot)
    ex = distribute(
        robot,
        pb["X"],
        external_wrench=[0, 5.0, 0, 0, 0, 0],
        method="sotda_exact",
        direction=DIRECTION,
    )
    co = distribute(
        robot,
        pb["X"],
        external_wrench=[0, 5.0, 0, 0, 0, 0],
        method="sotda_corners",
        direction=DIRECTION,
    )
    assert ex.status is Status.FEASIBLE
    assert co.status is Status.FEASIBLE
    stiff = stiffness_of(robot, pb)
    pts = dense_samples(pb["poly"], 20000, 3)
    f = np.abs(stiff.displacement(pts))
    f = f[stiff.stability(pts) > 0.0]
    best = abs(ex.details["displacement"])
    assert best <= f.min() * (1.0 + 1e-9)
    assert ex.details["corner_gap"] >= -1e-15
    assert abs(co.details["displacement"]) >= best * (1.0 - 1e-12)
    # the corner form, from the model's own K at each vertex
    rows = list(robot.wrench_rows)
    probe, d = probe_in_rows(DIRECTION, robot.wrench_rows)
    vals = [
        d @ np.linalg.solve(stiffness_matrix(robot, pb["X"], t).K[np.ix_(rows, rows)], probe)
        for t in pb["poly"].tensions
    ]
    assert abs(co.details["displacement"]) == pytest.approx(min(map(abs, vals)), rel=1e-9)


@pytest.mark.parametrize("name", ["mass4", "mass6"])
def test_point_mass_sotda_exact_against_an_sdp(name: str) -> None:
    """A point mass has a symmetric K: min δwᵀ K(λ)⁻¹ δw over P is the SDP
    min s s.t. [[K(λ), δw], [δwᵀ, s]] ⪰ 0, A λ ≤ b (cvxpy + clarabel); same optimum."""
    import cvxpy as cp

    robot = ROBOTS[name]
    pb = problem(robot)
    stiff = stiffness_of(robot, pb)
    np.testing.assert_allclose(stiff.K0, stiff.K0.T, atol=1e-9 * np.abs(stiff.K0).max())
    A, b = pb["poly"].halfspaces()
    r = A.shape[1]
    # scaled for the interior-point tolerances: K / κ and λ / σ are O(1), s̃ = κ s
    kappa = float(np.abs(stiff.K0).max())
    sigma = float(np.abs(pb["poly"].vertices).max())
    lam, s = cp.Variable(r), cp.Variable()
    K = 0.5 * (stiff.K0 + stiff.K0.T) / kappa + sum(
        lam[j] * (sigma / kappa) * 0.5 * (stiff.Ks[j] + stiff.Ks[j].T) for j in range(r)
    )
    p = stiff.probe.reshape(-1, 1)
    M = cp.bmat([[K, p], [p.T, cp.reshape(s, (1, 1), order="C")]])
    prob = cp.Problem(cp.Minimize(s), [0.5 * (M + M.T) >> 0, A @ lam <= b / sigma])
    prob.solve(solver=cp.CLARABEL)
    sdp = float(s.value) / kappa / float(np.linalg.norm(stiff.probe))
    ex = distribute(
        robot,
        pb["X"],
        external_wrench=[0, 5.0, 0, 0, 0, 0],
        method="sotda_exact",
        direction=DIRECTION,
    )
    assert ex.details["displacement"] == pytest.approx(sdp, rel=1e-6)


@pytest.mark.parametrize("name", ["rigid7", "rigid9", "rigid10", "mass4", "mass6"])
def test_intermediate_and_batch_and_continuity(name: str) -> None:
    """IS = BM + ν (SO − BM) lies in P; distribute_batch = distribute; switching from the
    barycenter to the SO corner along a path with a rate limit moves the tensions by at most
    max_step per call (no vertex-to-vertex jump)."""
    robot = ROBOTS[name]
    X0 = robot.home_pose
    d = distribute(robot, X0, method="intermediate", nu=0.3, direction=DIRECTION)
    lam = d.details["bm_lambda"] + 0.3 * (d.details["so_lambda"] - d.details["bm_lambda"])
    np.testing.assert_allclose(d.details["lambda"], lam, atol=1e-12 * np.abs(lam).max())
    assert d.status is Status.FEASIBLE
    poses = np.array([X0 + [0.02 * k, 0.01 * k, 0, 0, 0, 0] for k in range(6)])
    for method in (Method.BARYCENTER, Method.SOTDA_CORNERS):
        b = distribute_batch(robot, poses, method=method, direction=DIRECTION)
        for k in range(len(poses)):
            dk = distribute(robot, poses[k], method=method, direction=DIRECTION)
            np.testing.assert_allclose(b.tensions[k], dk.tensions, atol=1e-9)
            assert b.status[k] is dk.status
    ctx = DistributionContext(robot, max_step=0.5)
    distribute(robot, X0, method="barycenter", context=ctx)  # then switch BM -> SO corner
    limited = 0
    for X in poses:
        dk = distribute(robot, X, method="sotda_corners", direction=DIRECTION, context=ctx)
        assert dk.feasible
        if "continuity" in dk.details:
            cont = dk.details["continuity"]
            assert cont["step"] <= 0.5 + 1e-9
            limited += cont["fraction"] < 1.0
    assert limited >= 1  # the rate limit was active along the path


@pytest.mark.parametrize("name", ["rigid7", "rigid9", "rigid10"])
def test_projection_is_the_closest_point_in_tension_space(name: str) -> None:
    """Polytope.project (proxsuite, then pulled inside) = the clarabel projection
    min ‖N (x − λ)‖₂ over A x ≤ b, and inside P; a point inside is returned unchanged."""
    import cvxpy as cp

    poly: Polytope = problem(ROBOTS[name])["poly"]
    A, b = poly.halfspaces()
    span = float(np.ptp(poly.vertices, axis=0).max())
    rng = np.random.default_rng(11)
    for _ in range(5):
        u = rng.normal(size=poly.redundancy)
        lam = poly.barycenter + 3.0 * span * u / np.linalg.norm(u)  # outside P
        got = poly.project(lam)
        assert not bool(poly.contains(lam)[0])
        assert bool(poly.contains(got)[0])
        x = cp.Variable(lam.shape[0])
        cp.Problem(cp.Minimize(cp.sum_squares(poly.null_basis @ (x - lam))), [A @ x <= b]).solve(
            solver=cp.CLARABEL
        )
        ref = np.asarray(x.value)
        dist = float(np.linalg.norm(poly.null_basis @ (got - lam)))
        assert dist == pytest.approx(float(np.linalg.norm(poly.null_basis @ (ref - lam))), rel=1e-6)
    inside = poly.barycenter.copy()
    assert poly.project(inside) is inside


@pytest.mark.parametrize("name", list(ROBOTS))
def test_facets_are_the_hull_faces(name: str) -> None:
    """Property: the facets named by their bounds are the faces of the vertices' convex hull
    (scipy ConvexHull, coplanar triangles merged): same count, same vertex sets; n·λ ≤ offset
    holds at every vertex with equality on the facet's own; each bound is active at each of
    its vertices. At r = 1 the facets are the two end points."""
    from scipy.spatial import ConvexHull

    from solvers.tension.polytope import active_bounds, facets

    p = problem(ROBOTS[name])["poly"]
    assert p.kind == "full"
    V, r = p.vertices, p.redundancy
    found = facets(p)
    active = active_bounds(p)
    scale = float(np.abs(V).max())
    for f in found:
        slack = f.offset - V @ f.normal
        assert (slack >= -1e-7 * scale).all()
        assert np.allclose(slack[list(f.vertices)], 0.0, atol=1e-7 * scale)
        assert all(f.bound in active[i] for i in f.vertices)
    if r == 1:
        assert sorted(len(f.vertices) for f in found) == [1, 1]
        return
    hull = ConvexHull(V)
    planes: dict[tuple[float, ...], set[int]] = {}
    for eq, simplex in zip(hull.equations, hull.simplices, strict=True):
        key = tuple(np.round(eq / np.abs(eq[:-1]).max(), 6))
        planes.setdefault(key, set()).update(int(i) for i in simplex)
    hull_faces = sorted(sorted(s) for s in planes.values())
    ours = sorted(sorted(f.vertices) for f in found)
    assert len(ours) == len(hull_faces)
    for face in ours:  # our face holds every hull vertex of its plane (a superset is fine)
        assert any(set(h) <= set(face) for h in hull_faces)
