"""Regression tests of the safety contract at the edges.

Each test uses the exact example of the issue where it gives one. A watchdog (generous,
10 s, a hang detector, not a timing test) guards the calls that used to hang in numpy's SVD.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import cvxpy as cp
import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError, UnsupportedError
from models.fastpath import kernel
from models.kinematics import cable_geometry, wrench_matrix
from models.presets import preset
from models.robot import Robot
from models.stiffness import stability_eigenvalue, stiffness_matrix
from solvers.tension import (
    DistributionContext,
    Method,
    Status,
    distribute,
    distribute_batch,
    warmup,
)
from solvers.tension.kernel.stream import StreamSolver
from solvers.tension.verdict import (
    VERDICTS,
    verdict_code,
    verdict_codes,
)
from tests.robots_testlib import point_mass_definition
from tests.testlib import call_with_watchdog

WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
ALL = list(Method)
KERNEL = [Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE]
HANG_LIMIT = 10.0  # [s] hang detector under load, not a timing requirement


def within_watchdog(fn: Callable[[], Any]) -> Any:
    """Run fn in a thread; fail if it does not return within HANG_LIMIT."""
    return call_with_watchdog(fn, HANG_LIMIT)


def assert_stop(d: Any) -> None:
    assert d.action == "emergency_stop", (d.method, d.status, d.message)
    assert np.all(np.isfinite(d.tensions))
    assert np.isfinite(d.residual)


@pytest.fixture(scope="module")
def rowc() -> Robot:
    return preset("rowc")


@pytest.fixture(scope="module", autouse=True)
def _loaded(rowc: Robot) -> None:
    """Load the compiled kernels and cvxpy before any watchdog starts counting."""
    warmup()
    distribute(rowc, rowc.home_pose, method="lp_feasibility")


# --- 12.1 zero / near-zero cable length -------------------------------------------------------
@pytest.mark.parametrize("offset", [0.0, 1e-12, 1e-9])
@pytest.mark.parametrize("method", ALL)
def test_zero_length_cable_is_singular_for_every_method(
    rowc: Robot, method: Method, offset: float
) -> None:
    """ROWC at position = first exit point − first platform anchor (the issue's example)."""
    X = np.r_[rowc.exit_points[0] - rowc.anchor_points[0] + offset, 0.0, 0.0, 0.0]
    for use_kernel in (True, False):
        ctx = DistributionContext(rowc, use_kernel=use_kernel)
        d = within_watchdog(lambda c=ctx: distribute(rowc, X, method=method, context=c, nu=0.5))
        assert d.status is Status.SINGULAR
        assert_stop(d)


@pytest.mark.parametrize("method", ALL)
def test_zero_length_cable_in_batch_and_stream(rowc: Robot, method: Method) -> None:
    X = np.r_[rowc.exit_points[0] - rowc.anchor_points[0], 0.0, 0.0, 0.0]
    P = np.array([X, rowc.home_pose])
    b = within_watchdog(lambda: distribute_batch(rowc, P, method=method, nu=0.5))
    assert b.status[0] is Status.SINGULAR
    assert np.all(np.isfinite(b.tensions))
    assert np.all(np.isfinite(b.residual))
    if method in KERNEL:
        ctx = DistributionContext(rowc)
        r = StreamSolver(rowc, ctx).solve(
            X.tolist(), None, None, method, 0.5, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0), "I"
        )
        assert r is not None
        assert r[2] == "singular"
        assert r[4] == "emergency_stop"
        assert (r.tensions, r.motor_torques, r.diagnostic_tensions) == (None, None, None)
    assert bool(np.all(np.isnan(b.command_tensions[0])))  # the reply rule: nothing to apply


def test_fast_geometry_uses_differences_near_an_exit_point(rowc: Robot) -> None:
    """The single-pose fast path no longer expands l² (which returned l = 0 here)."""
    for gap in (1e-9, 1e-6, 1e-3):
        X = np.r_[rowc.exit_points[0] - rowc.anchor_points[0] + [gap, 0.0, 0.0], 0.0, 0.0, 0.0]
        W, ln = kernel(rowc).single(X)
        assert ln[0] == pytest.approx(gap, rel=1e-6)
        geom = cable_geometry(rowc, X)
        np.testing.assert_allclose(ln, geom.lengths, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(W, wrench_matrix(rowc, X), atol=1e-6)


# --- 12.2 singular poses ----------------------------------------------------------------------
@pytest.mark.parametrize("method", ALL)
def test_rank_loss_is_singular_for_every_method(rowc: Robot, method: Method) -> None:
    """All anchors at one point: no moment rows, rank(W) = 3 < 6, at every pose."""
    robot = replace(rowc, anchor_points=np.zeros((8, 3)), name="one-point")
    for use_kernel in (True, False):
        ctx = DistributionContext(robot, use_kernel=use_kernel)
        d = within_watchdog(
            lambda c=ctx: distribute(robot, robot.home_pose, method=method, context=c, nu=0.5)
        )
        assert d.status is Status.SINGULAR
        assert_stop(d)
    b = distribute_batch(robot, np.array([robot.home_pose] * 2), method=method, nu=0.5)
    assert all(s is Status.SINGULAR for s in b.status)


# --- 12.3 one verdict rule --------------------------------------------------------------------
def _fixed_bounds(rowc: Robot, cables: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    t = distribute(rowc, X, external_wrench=WATER, method="barycenter").tensions
    lo, hi = rowc.t_min.copy(), rowc.t_max.copy()
    lo[cables] = hi[cables] = t[cables]
    return X, lo, hi


@pytest.mark.parametrize("cables", [[2], list(range(8))])
def test_fixed_cables_give_one_verdict(rowc: Robot, cables: list[int]) -> None:
    """t_min = t_max on a cable (or all): LP, polygon and QP methods all say degenerate
    (the LP margin of −2e-12 is rounding, not infeasibility); the closed forms are bound
    heuristics and may honestly answer out_of_bounds + emergency_stop."""
    X, lo, hi = _fixed_bounds(rowc, cables)
    heuristics = (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED)
    for method in ALL:
        for use_kernel in (True, False):
            ctx = DistributionContext(rowc, use_kernel=use_kernel)
            d = distribute(
                rowc,
                X,
                external_wrench=WATER,
                method=method,
                t_min=lo,
                t_max=hi,
                context=ctx,
                nu=0.5,
            )
            if method in heuristics and d.status is Status.OUT_OF_BOUNDS:
                assert d.action == "emergency_stop"
                continue
            assert d.status is Status.DEGENERATE, (method, d.status, d.message)
            assert d.action == "none"
            assert d.margin >= -1e-6


def test_verdict_forms_agree() -> None:
    """Scalar, vectorised and compiled forms of the one rule give the same codes."""
    from solvers.tension.kernel import compiled

    rng = np.random.default_rng(3)
    n = 400
    res = np.abs(rng.normal(0, 1e-7, n)) * rng.integers(0, 2, n)
    scale = rng.uniform(1.0, 100.0, n)
    mmin = rng.normal(0, 1e-6, n)
    mmax = rng.normal(0, 1e-6, n)
    deg = rng.integers(0, 2, n).astype(bool)
    vec = verdict_codes(res, scale, mmin, mmax, 150.0, deg)
    for i in range(n):
        c = verdict_code(res[i], scale[i], mmin[i], mmax[i], 150.0, bool(deg[i]), np.nan)
        assert (
            c
            == vec[i]
            == compiled.verdict_code(
                res[i], scale[i], mmin[i], mmax[i], 150.0, bool(deg[i]), np.nan
            )
        )
    assert VERDICTS[verdict_code(0.0, 1.0, 0.0, 0.0, 150.0, False, -2e-12)] is Status.DEGENERATE
    assert VERDICTS[verdict_code(0.0, 1.0, 0.0, 0.0, 150.0, False, -1.0)] is Status.INFEASIBLE
    assert (
        VERDICTS[verdict_code(np.nan, 1.0, 0.0, 0.0, 150.0, False, np.nan)] is Status.SOLVER_ERROR
    )


# --- 12.4 NaN / inf / zero SOTDA direction ----------------------------------------------------
@pytest.mark.parametrize(
    "direction", [[np.nan, 1, 0, 0, 0, 0], [0, np.inf, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0], [1, 2, 3]]
)
@pytest.mark.parametrize(
    "method", [Method.SOTDA_GRID, Method.SOTDA_CORNERS, Method.SOTDA_EXACT, Method.INTERMEDIATE]
)
def test_bad_direction_is_an_input_error(
    rowc: Robot, method: Method, direction: list[float]
) -> None:
    for use_kernel in (True, False):
        ctx = DistributionContext(rowc, use_kernel=use_kernel)
        with pytest.raises(InvalidInputError) as err:
            distribute(rowc, rowc.home_pose, method=method, direction=direction, context=ctx)
        assert err.value.field == "direction"
    with pytest.raises(InvalidInputError):
        distribute_batch(rowc, np.array([rowc.home_pose]), method=method, direction=direction)


@pytest.mark.parametrize("nu", ["x", None, [0.5], True, np.nan, 1.0, -0.1])
def test_bad_nu_is_an_input_error(rowc: Robot, nu: Any) -> None:
    """ν that is not a number in [0, 1) is an input error naming "nu" on every entry point
    (a string or list used to escape as a TypeError)."""
    for use_kernel in (True, False):
        ctx = DistributionContext(rowc, use_kernel=use_kernel)
        with pytest.raises(InvalidInputError) as err:
            distribute(rowc, rowc.home_pose, method="intermediate", nu=nu, context=ctx)
        assert err.value.field == "nu"
    with pytest.raises(InvalidInputError) as err:
        distribute_batch(rowc, np.array([rowc.home_pose]), method="intermediate", nu=nu)
    assert err.value.field == "nu"


# --- 12.5 far from the origin -----------------------------------------------------------------
@pytest.mark.parametrize("offset", [1e3, 1e5, 1e6])
@pytest.mark.parametrize(
    "method", [Method.BARYCENTER, Method.CLOSED_FORM, Method.QP_MIN_NORM, Method.INTERMEDIATE]
)
def test_far_from_origin_no_drift_and_honest_residual(
    rowc: Robot, offset: float, method: Method
) -> None:
    """Frame shifted by (offset, offset, offset): lengths, W and tensions match the unshifted
    robot; the residual is recomputed here from differences."""
    shift = np.full(3, offset)
    far = replace(rowc, exit_points=rowc.exit_points + shift, name="far")
    X = np.array([1.5, 0.35, 0.59, 0.01, -0.02, 0.03])
    Xf = X + np.r_[shift, 0, 0, 0]
    for model_kernel in (True, False):
        ctx = DistributionContext(far, use_kernel=model_kernel)
        _, lf = ctx.wrench_and_lengths(Xf, "I")
        _, l0 = DistributionContext(rowc).wrench_and_lengths(X, "I")
        np.testing.assert_allclose(lf, l0, atol=1e-15 * offset * 20)
        d0 = distribute(rowc, X, external_wrench=WATER, method=method, nu=0.5)
        d = distribute(far, Xf, external_wrench=WATER, method=method, nu=0.5, context=ctx)
        assert d.status is d0.status
        np.testing.assert_allclose(d.tensions, d0.tensions, rtol=1e-5, atol=1e-5)
        R = cable_geometry(rowc, X).rotation
        vec = far.exit_points - Xf[:3] - rowc.anchor_points @ R.T  # differences
        u = vec / np.linalg.norm(vec, axis=1)[:, None]
        W = np.vstack([u.T, np.cross(rowc.anchor_points @ R.T, u).T])
        honest = float(np.abs(W @ d.tensions + d.wrench).max())
        assert honest <= d.residual + 1e-12 * offset * float(np.abs(d.tensions).max())


# --- 12.6 point-mass robots -------------------------------------------------------------------
@pytest.fixture(scope="module")
def skycam5() -> Robot:
    corners = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3], [2, 1.5, 3.5]]
    return robot_from_dict(point_mass_definition(corners, "skycam5"))


def _cvx_min_norm(W: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    t = cp.Variable(W.shape[1])
    cp.Problem(cp.Minimize(cp.sum_squares(t)), [W @ t == -w, t >= lo, t <= hi]).solve(
        solver=cp.CLARABEL
    )
    return np.asarray(t.value, dtype=float)


@pytest.mark.parametrize(
    "method",
    [
        m
        for m in ALL
        if m
        not in (Method.SOTDA_GRID, Method.SOTDA_CORNERS, Method.SOTDA_EXACT, Method.INTERMEDIATE)
    ],
)
def test_point_mass_distribution(skycam5: Robot, method: Method) -> None:
    """5 cables on a point mass (redundancy 2): QP, LP, closed forms, barycenter."""
    X = skycam5.home_pose + np.array([0.3, -0.2, 0.1, 0, 0, 0])
    d = distribute(skycam5, X, method=method, external_wrench=[0, 5.0, 0, 0, 0, 0])
    W = wrench_matrix(skycam5, X)
    w = np.array([0.0, 5.0, -5.0 * 9.81])
    np.testing.assert_allclose(d.wrench, w)
    if method in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM) and not d.feasible:
        assert d.status is Status.OUT_OF_BOUNDS
        assert d.action == "emergency_stop"
    else:
        assert d.status in (Status.FEASIBLE, Status.DEGENERATE), (method, d.message)
        assert np.abs(W @ d.tensions + w).max() <= 1e-8
        assert np.all(d.tensions >= skycam5.t_min - 1e-9)
        assert np.all(d.tensions <= skycam5.t_max + 1e-9)
    if method is Method.QP_MIN_NORM:
        ref = _cvx_min_norm(W, w, skycam5.t_min, skycam5.t_max)
        np.testing.assert_allclose(d.tensions, ref, atol=1e-5)
    b = distribute_batch(
        skycam5, np.array([X, X]), method=method, external_wrench=[0, 5.0, 0, 0, 0, 0]
    )
    np.testing.assert_allclose(b.tensions[0], d.tensions, atol=1e-9)


def test_point_mass_stiffness_methods_and_refusals(skycam5: Robot) -> None:
    """A point mass has a translational stiffness (3 × 3 block): the SOTDA methods apply
    and report a stable choice; a moment (in the wrench or in the probe direction)
    is an input error naming the field; redundancy 1 (4 cables) is a segment."""
    X = skycam5.home_pose
    for method in (Method.SOTDA_CORNERS, Method.INTERMEDIATE, Method.SOTDA_GRID):
        d = distribute(skycam5, X, method=method, nu=0.5)
        assert d.feasible, (method, d.message)
        assert d.details["stable"]
        assert d.details["displacement"] > 0.0
    with pytest.raises(InvalidInputError, match="moment"):
        distribute(skycam5, X, method="qp_min_norm", external_wrench=[0, 0, 0, 1.0, 0, 0])
    with pytest.raises(InvalidInputError) as err:
        distribute(skycam5, X, method="sotda_corners", direction=[0, 1, 0, 0.5, 0, 0])
    assert err.value.field == "direction"
    four = skycam5.without_cable(4)  # redundancy 1: the feasible set is a segment
    d = distribute(four, X, method="barycenter")
    assert d.feasible
    assert d.details["polytope"].dimension == 1
    with pytest.raises(UnsupportedError, match="redundancy is 0"):
        distribute(four.without_cable(3), X, method="barycenter")


# --- 12.7 elastic instability -----------------------------------------------------------------
@pytest.mark.parametrize(
    "method",
    [
        Method.SOTDA_CORNERS,
        Method.SOTDA_GRID,
        Method.SOTDA_EXACT,
        Method.INTERMEDIATE,
        Method.QP_STIFFNESS,
    ],
)
def test_long_dead_lengths_never_pick_an_unstable_point(rowc: Robot, method: Method) -> None:
    """ROWC, 10–20 m of dead length per cable, t_max = 400 N: K at the barycenter is
    indefinite; the stiffness methods pick stable points or answer unstable + stop."""
    robot = replace(rowc, dead_lengths=np.linspace(10.0, 20.0, 8)).with_tension_limits(10, 400)
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    bm = distribute(robot, X, external_wrench=WATER, method="barycenter")
    for use_kernel in (True, False):
        ctx = DistributionContext(robot, use_kernel=use_kernel)
        d = distribute(robot, X, external_wrench=WATER, method=method, nu=0.5, context=ctx)
        eig = stability_eigenvalue(stiffness_matrix(robot, X, d.tensions).K)
        assert "stable" in d.details
        assert "stability_eigenvalue" in d.details
        assert d.details["stability_eigenvalue"] == pytest.approx(eig, rel=1e-6, abs=1e-6)
        if d.status is Status.UNSTABLE:
            assert d.action == "emergency_stop"
        else:
            assert d.feasible
            assert d.details["stable"]
            assert eig > 0
            if method is not Method.QP_STIFFNESS:
                assert d.details["displacement"] > 0  # a stiff, stable choice
    assert bm.feasible


def test_no_stable_corner_is_unstable(rowc: Robot) -> None:
    robot = replace(rowc, dead_lengths=np.full(8, 400.0)).with_tension_limits(100, 400)
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    poly = distribute(robot, X, method="barycenter").details["polygon"]
    eigs = [stability_eigenvalue(stiffness_matrix(robot, X, t).K) for t in poly.tensions]
    assert max(eigs) < 0  # the premise: every corner unstable
    for use_kernel in (True, False):
        ctx = DistributionContext(robot, use_kernel=use_kernel)
        d = distribute(robot, X, method="sotda_corners", context=ctx)
        assert d.status is Status.UNSTABLE
        assert d.action == "emergency_stop"
        assert d.details["so_stable"] is False
    b = distribute_batch(robot, np.array([X, X]), method="sotda_corners")
    assert all(s is Status.UNSTABLE for s in b.status)
