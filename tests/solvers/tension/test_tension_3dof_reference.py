"""Reference cases for 3-DoF robots: the camera4 point mass and the planar4 / a
planar 5-cable robot. W is built in the test from first principles (not models/), the
reference tensions come from cvxpy + clarabel (QP: min ‖t‖², LP: max uniform slack), the closed
form from its formula (Pott 2014), the barycenter from an independent vertex enumeration of
the feasible polygon (the area centroid commutes with the affine map λ ↦ t)."""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError
from models.presets import preset
from models.stiffness import stiffness_matrix
from solvers.tension import DistributionContext, distribute, distribute_batch
from tests.robots_testlib import planar5_definition, planar_definition, planar_wrench_matrix

ATOL = 1e-6  # [N] against the reference solvers


def point_w(robot, p: np.ndarray) -> np.ndarray:
    """W (3, m): unit vectors from the point p to the exit points."""
    vec = np.asarray(robot.exit_points) - p
    return (vec / np.linalg.norm(vec, axis=1, keepdims=True)).T


def qp_reference(W, w, lo, hi) -> np.ndarray:
    t = cp.Variable(W.shape[1])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(t)), [W @ t == -w, t >= lo, t <= hi])
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == cp.OPTIMAL
    return np.asarray(t.value)


def lp_margin(W, w, lo, hi) -> float:
    t, s = cp.Variable(W.shape[1]), cp.Variable()
    prob = cp.Problem(cp.Maximize(s), [W @ t == -w, t >= lo + s, t <= hi - s])
    prob.solve(solver=cp.CLARABEL)
    return float(s.value) if prob.status == cp.OPTIMAL else -np.inf


def closed_form_reference(W, w, lo, hi) -> np.ndarray:
    """t = t_m − W⁺ (W t_m + w), t_m the median of the bounds (Eq. 4.9, Pott 2014)."""
    tm = 0.5 * (lo + hi)
    return tm - np.linalg.lstsq(W, W @ tm + w, rcond=None)[0]


def polygon_barycenter(W, w, lo, hi) -> np.ndarray:
    """Area centroid of {t : W t = −w, lo ≤ t ≤ hi} at redundancy 2, by brute force: every
    pair of bound constraints meets in a candidate vertex; keep the feasible ones, order them by
    angle, shoelace centroid."""
    t_p = -np.linalg.pinv(W) @ w
    N = np.linalg.svd(W)[2][W.shape[0] :].T  # (m, 2) null-space basis
    rows = [(N[i], lo[i] - t_p[i]) for i in range(len(lo))] + [
        (N[i], hi[i] - t_p[i]) for i in range(len(hi))
    ]  # lines n·λ = c
    verts = []
    for (n1, c1), (n2, c2) in itertools.combinations(rows, 2):
        M = np.stack([n1, n2])
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        lam = np.linalg.solve(M, [c1, c2])
        t = t_p + N @ lam
        if np.all(t >= lo - 1e-9) and np.all(t <= hi + 1e-9):
            verts.append(lam)
    V = np.array(verts)
    c = V.mean(axis=0)
    V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
    x, y = V[:, 0], V[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    lam = np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6 * area)
    return t_p + N @ lam


@pytest.fixture(scope="module")
def planar5():
    return robot_from_dict(planar5_definition())


CAMERA_CASES = [  # (position (3,), extra force (3,) [N] on the camera)
    ((0.0, 0.0, 20.0), (0.0, 0.0, 0.0)),
    ((25.0, -12.0, 8.0), (30.0, 0.0, 0.0)),
    ((-40.0, 25.0, 30.0), (0.0, -50.0, -100.0)),
]


@pytest.mark.parametrize(("p", "f"), CAMERA_CASES)
def test_camera4_against_cvxpy(p, f) -> None:
    """camera4, 20 kg, at three positions with a wind-like force: QP min-norm = clarabel QP on
    the independently built W; the closed forms = their formula; LP margin = clarabel LP."""
    cam = preset("camera4")
    X = np.array([*p, 0.0, 0.0, 0.0])
    W = point_w(cam, np.array(p))
    w = np.array([f[0], f[1], f[2] - 20.0 * 9.81])  # w = w_g + w_e, W t = −w
    lo, hi = np.asarray(cam.t_min), np.asarray(cam.t_max)
    ext = [*f, 0.0, 0.0, 0.0]
    qp = distribute(cam, X, external_wrench=ext, method="qp_min_norm")
    assert qp.status.value == "feasible"
    np.testing.assert_allclose(qp.tensions, qp_reference(W, w, lo, hi), atol=ATOL)
    cf = distribute(cam, X, external_wrench=ext, method="closed_form")
    t_cf = closed_form_reference(W, w, lo, hi)
    inside = bool(np.all(t_cf >= lo) and np.all(t_cf <= hi))
    assert cf.status.value == ("feasible" if inside else "out_of_bounds")
    if inside:  # else the improved form clamps and redistributes (Pott 2014)
        np.testing.assert_allclose(cf.tensions, t_cf, atol=ATOL)
    cfi = distribute(cam, X, external_wrench=ext, method="closed_form_improved")
    lp = distribute(cam, X, external_wrench=ext, method="lp_feasibility")
    assert lp.details["lp_margin"] == pytest.approx(lp_margin(W, w, lo, hi), abs=1e-4)
    for d in (qp, cfi, lp):
        assert d.status.value == "feasible"
        assert np.abs(W @ d.tensions + w).max() <= 1e-8
        assert np.all(d.tensions >= lo - 1e-9)
        assert np.all(d.tensions <= hi + 1e-9)


PLANAR_CASES = [  # (x, y, θ), in-plane wrench (fx, fy, mz) [N, N·m]
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((0.3, -0.2, 0.1), (15.0, -5.0, 0.4)),
    ((-0.5, 0.3, -0.05), (-8.0, 20.0, -0.8)),
]


@pytest.mark.parametrize(("q", "wrench"), PLANAR_CASES)
def test_planar4_against_cvxpy(q, wrench) -> None:
    """planar4 (horizontal: no in-plane gravity) under an in-plane wrench; the out-of-plane
    part of the 6-vector (fz, mx, my) is the table's and changes nothing."""
    robot = preset("planar4")
    X = np.array([q[0], q[1], 0.0, 0.0, 0.0, q[2]])
    W = planar_wrench_matrix(robot, np.array(q))
    w = np.array(wrench)
    lo, hi = np.asarray(robot.t_min), np.asarray(robot.t_max)
    ext = [wrench[0], wrench[1], -40.0, 0.7, -0.3, wrench[2]]
    cf = distribute(robot, X, external_wrench=ext, method="closed_form")
    np.testing.assert_allclose(cf.tensions, closed_form_reference(W, w, lo, hi), atol=ATOL)
    assert np.abs(W @ cf.tensions + w).max() <= 1e-8  # in bounds or not: the formula's t
    for meth in (
        "qp_min_norm",
        "closed_form_improved",
        "lp_feasibility",
        "qp_stiffness",
        "qp_reference",
    ):
        d = distribute(robot, X, external_wrench=ext, method=meth)
        assert d.status.value == "feasible", meth
        assert np.abs(W @ d.tensions + w).max() <= 1e-8
        assert np.all(d.tensions >= lo - 1e-9)
        assert np.all(d.tensions <= hi + 1e-9)
        if meth == "qp_min_norm":
            np.testing.assert_allclose(d.tensions, qp_reference(W, w, lo, hi), atol=ATOL)
        if meth == "lp_feasibility":
            assert d.details["lp_margin"] == pytest.approx(lp_margin(W, w, lo, hi), abs=1e-4)
    three = distribute(robot, X, wrench=w, method="qp_min_norm")
    np.testing.assert_allclose(three.tensions, qp_reference(W, w, lo, hi), atol=ATOL)


@pytest.mark.parametrize(("q", "wrench"), PLANAR_CASES)
def test_planar5_barycenter_against_a_brute_force_polygon(planar5, q, wrench) -> None:
    """A planar 5-cable robot has redundancy 2: barycenter = the area centroid of the feasible
    polygon from an independent vertex enumeration; QP = clarabel. Where clarabel's LP finds
    no feasible tensions (the second case: margin ≈ −3.7 N) the polygon is empty: infeasible
    and an emergency stop."""
    X = np.array([q[0], q[1], 0.0, 0.0, 0.0, q[2]])
    W = planar_wrench_matrix(planar5, np.array(q))
    w = np.array(wrench)
    lo, hi = np.asarray(planar5.t_min), np.asarray(planar5.t_max)
    feasible = lp_margin(W, w, lo, hi) > 0
    for ctx_kernel in (True, False):
        ctx = DistributionContext(planar5, use_kernel=ctx_kernel)
        d = distribute(planar5, X, wrench=w, method="barycenter", context=ctx)
        if not feasible:
            assert d.status.value == "infeasible"
            assert d.action == "emergency_stop"
            continue
        assert d.status.value == "feasible"
        np.testing.assert_allclose(d.tensions, polygon_barycenter(W, w, lo, hi), atol=ATOL)
    if feasible:
        qp = distribute(planar5, X, wrench=w, method="qp_min_norm")
        np.testing.assert_allclose(qp.tensions, qp_reference(W, w, lo, hi), atol=ATOL)


def test_vertical_planar_robot_holds_its_weight_in_the_plane() -> None:
    """planar4 stood up (gravity −y in its plane), CoM offset: the wrench includes m g and its
    moment about P; QP = clarabel on W with w = [0, −m g, (r × m g)_z]."""
    d = planar_definition(gravity=[0.0, -9.81, 0.0])
    d["platform"]["com"] = [0.04, 0.0, 0.0]
    robot = robot_from_dict(d)
    q = np.array([0.1, 0.1, 0.05])  # LP margin ≈ 45 N (at θ = 0.2 rad nothing holds it)
    X = np.array([q[0], q[1], 0.0, 0.0, 0.0, q[2]])
    r = 0.04 * np.array([np.cos(q[2]), np.sin(q[2])])
    w = np.array([0.0, -2.0 * 9.81, r[0] * (-2.0 * 9.81)])
    res = distribute(robot, X, method="qp_min_norm")
    assert res.status.value == "feasible"
    np.testing.assert_allclose(
        res.tensions,
        qp_reference(planar_wrench_matrix(robot, q), w, robot.t_min, robot.t_max),
        atol=ATOL,
    )


def test_infeasible_is_an_emergency_stop_and_rates_stay_in_the_plane(planar5) -> None:
    robot = preset("planar4")
    X = robot.home_pose
    d = distribute(robot, X, external_wrench=[900.0, 0, 0, 0, 0, 0], method="qp_min_norm")
    assert d.status.value == "infeasible"
    assert d.action == "emergency_stop"
    d = distribute(robot, X, external_wrench=[900.0, 0, 0, 0, 0, 0], method="closed_form")
    assert d.action == "emergency_stop"
    with pytest.raises(InvalidInputError) as err:
        distribute(robot, X + [0, 0, 0.05, 0, 0, 0], method="qp_min_norm")
    assert err.value.field == "pose"
    with pytest.raises(InvalidInputError) as err:
        distribute(robot, X, twist=[0, 0, 0, 0.1, 0, 0], method="qp_min_norm")
    assert err.value.field == "twist"


def test_batches_of_3_row_wrenches_match_single_calls(planar5) -> None:
    rng = np.random.default_rng(11)
    poses = np.zeros((5, 6))
    poses[:, :2] = rng.uniform(-0.4, 0.4, (5, 2))
    poses[:, 5] = rng.uniform(-0.1, 0.1, 5)
    ws = rng.uniform(-5, 5, (5, 3))
    for meth in ("qp_min_norm", "barycenter"):
        b = distribute_batch(planar5, poses, wrenches=ws, method=meth)
        for i in range(5):
            d = distribute(planar5, poses[i], wrench=ws[i], method=meth)
            assert b.status[i] == d.status
            if d.feasible:  # an infeasible QP's tensions depend on its warm start
                np.testing.assert_allclose(b.tensions[i], d.tensions, atol=1e-9)
    with pytest.raises(InvalidInputError) as err:
        distribute_batch(planar5, poses + [0, 0, 0, 0.1, 0, 0], method="qp_min_norm")
    assert err.value.field == "poses[0]"  # the first off-plane entry


def test_planar_sotda_on_the_planar_stiffness_block(planar5) -> None:
    """SOTDA on a planar robot selects on the (x, y, θ) block of K (out-of-plane motion is held
    by the plane's support): the reported displacement is dᵀ K_b⁻¹ δw with K_b computed here
    from models.stiffness at the chosen tensions; the exact minimum is no worse than the
    corners and the barycenter; a probe with an out-of-plane component is an input error."""
    X = preset("planar4").home_pose
    direction = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    found = {}
    for meth in ("barycenter", "sotda_corners", "sotda_exact", "intermediate"):
        d = distribute(planar5, X, method=meth, direction=direction)
        assert d.status.value == "feasible", (meth, d.status)
        assert np.all(d.tensions >= planar5.t_min - 1e-9)
        assert np.all(d.tensions <= planar5.t_max + 1e-9)
        assert d.residual < 1e-6
        if meth != "barycenter":
            K = stiffness_matrix(planar5, X, d.tensions).K
            rows = list(planar5.wrench_rows)
            Kb = K[np.ix_(rows, rows)]
            probe = direction[rows]
            expected = abs(probe @ np.linalg.solve(Kb, probe))
            assert d.details["displacement"] == pytest.approx(expected, rel=1e-6)
            found[meth] = d.details["displacement"]
    assert found["sotda_exact"] <= found["sotda_corners"] + 1e-12
    with pytest.raises(InvalidInputError) as err:
        distribute(planar5, X, method="sotda_corners", direction=[0, 1.0, 1.0, 0, 0, 0])
    assert err.value.field == "direction"
