"""The analytic centre (plain, weighted, stiffness-weighted): independent references at
redundancy 1–4, degenerate and empty sets, 3-DoF robots, the stiffness effect."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Robot
from models.stiffness import stability_eigenvalue, stiffness_matrix
from solvers.tension import distribute
from solvers.tension.literature import MAX_NEWTON, distribute_literature
from solvers.tension.result import Method, Status
from tests.solvers.tension.tension_helpers import extended_robot, random_robot

Array = npt.NDArray[np.float64]

#: (m, seeds) of feasible random robots at the ROWC home pose: r = m − 6
CASES = [(7, (2, 3, 13)), (8, (0, 1, 2)), (9, (0, 1, 2)), (10, (0, 1, 2))]


def _robot(m: int, seed: int) -> Robot:
    return (
        random_robot(seed, m)
        if m <= 8
        else extended_robot(preset("rowc"), m, seed, f"ext{m}-{seed}")
    )


def kkt_centre(
    W: Array, w: Array, lo: Array, hi: Array, a: Array | None = None, b: Array | None = None
) -> Array:
    """Independent reference: infeasible-start Newton on the full KKT system in (t, ν)
    (t-space with multipliers, not the null-space coordinates of the product)."""
    n, m = W.shape
    a = np.ones(m) if a is None else a
    b = np.ones(m) if b is None else b
    t, nu = 0.5 * (lo + hi), np.zeros(n)

    def resid(t: Array, nu: Array) -> Array:
        return np.concatenate([b / (hi - t) - a / (t - lo) + W.T @ nu, W @ t + w])

    for _ in range(300):
        r = resid(t, nu)
        if np.linalg.norm(r) < 1e-15 * (1.0 + np.abs(w).max()):
            break
        h = a / (t - lo) ** 2 + b / (hi - t) ** 2
        K = np.block([[np.diag(h), W.T], [W, np.zeros((n, n))]])
        step = np.linalg.solve(K, -r)
        dt, dnu = step[:m], step[m:]
        s = 1.0
        while np.any(t + s * dt <= lo) or np.any(t + s * dt >= hi):
            s *= 0.5
        while (
            np.linalg.norm(resid(t + s * dt, nu + s * dnu)) > (1 - 0.01 * s) * np.linalg.norm(r)
            and s > 1e-12
        ):
            s *= 0.5
        t, nu = t + s * dt, nu + s * dnu
    return t


@pytest.mark.parametrize(("m", "seeds"), CASES)
def test_analytic_centre_matches_kkt_newton(m: int, seeds: tuple[int, ...]) -> None:
    rowc = preset("rowc")
    for seed in seeds:
        robot = _robot(m, seed)
        d = distribute(robot, rowc.home_pose, method="analytic_centre")
        assert d.status is Status.FEASIBLE
        assert d.details["converged"]
        assert 0 < d.details["iterations"] <= MAX_NEWTON
        W = np.asarray(wrench_matrix(robot, rowc.home_pose))
        ref = kkt_centre(W, d.wrench, robot.t_min, robot.t_max)
        rel = np.abs(d.tensions - ref).max() / np.abs(ref).max()
        assert rel < 1e-8, (m, seed, rel)


@pytest.mark.parametrize(("m", "seeds"), [(7, (2,)), (8, (0,)), (9, (0,)), (10, (0,))])
def test_analytic_centre_matches_cvxpy_exponential_cone(m: int, seeds: tuple[int, ...]) -> None:
    """cvxpy's log objective (clarabel, exponential cone): agreement to the cone solver's
    accuracy (measured ≤ 5e-10 relative on these cases)."""
    import cvxpy as cp

    rowc = preset("rowc")
    for seed in seeds:
        robot = _robot(m, seed)
        d = distribute(robot, rowc.home_pose, method="analytic_centre")
        W = np.asarray(wrench_matrix(robot, rowc.home_pose))
        lo, hi = robot.t_min, robot.t_max
        t = cp.Variable(robot.m)
        logs = cp.log(t - lo) + cp.log(hi - t)  # type: ignore[attr-defined]
        prob = cp.Problem(
            cp.Maximize(cp.sum(logs)),  # type: ignore[attr-defined]
            [W @ t == -d.wrench],
        )
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
        assert prob.status == "optimal"
        ref = np.asarray(t.value, dtype=float)
        rel = np.abs(d.tensions - ref).max() / np.abs(ref).max()
        assert rel < 1e-8, (m, seed, rel)


def test_weighted_matches_kkt_newton_and_moves() -> None:
    rowc = preset("rowc")
    rng = np.random.default_rng(5)
    for m, seed in ((7, 2), (8, 1), (10, 2)):
        robot = _robot(m, seed)
        wts = rng.uniform(0.2, 5.0, (2, robot.m))
        d = distribute(
            robot, rowc.home_pose, method="analytic_centre_weighted", barrier_weights=wts
        )
        plain = distribute(robot, rowc.home_pose, method="analytic_centre")
        W = np.asarray(wrench_matrix(robot, rowc.home_pose))
        ref = kkt_centre(W, d.wrench, robot.t_min, robot.t_max, wts[0], wts[1])
        assert d.status is Status.FEASIBLE
        assert np.abs(d.tensions - ref).max() / np.abs(ref).max() < 1e-8
        assert np.abs(d.tensions - plain.tensions).max() > 1.0  # the weights act


def test_equal_weights_are_the_plain_centre(rowc: Robot) -> None:
    plain = distribute(rowc, rowc.home_pose, method="analytic_centre")
    same = distribute(
        rowc,
        rowc.home_pose,
        method="analytic_centre_weighted",
        barrier_weights=np.full(rowc.m, 3.0),
    )
    np.testing.assert_allclose(same.tensions, plain.tensions, rtol=1e-10)


def test_stiffness_weighting_raises_the_geometric_stiffness(rowc: Robot) -> None:
    """Measured with models.stiffness at the ROWC home pose: γ raises the pretension of the
    stiff (short) cables and with it the tension-dependent translational stiffness
    tr K_a[:3, :3] and the x / z stiffness 1 / (K⁻¹)_ii; the weak y direction and the
    smallest eigenvalue of sym(K) lose a little (it is a pretension knob, not a
    direction-selective one: that is SOTDA's job)."""
    pose = rowc.home_pose
    ka, kx, kz, ky, mean_t = [], [], [], [], []
    for gain in (0.0, 1.0, 4.0):
        d = distribute(rowc, pose, method="analytic_centre_weighted", stiffness_gain=gain)
        assert d.status is Status.FEASIBLE
        S = stiffness_matrix(rowc, pose, d.tensions)
        C = np.linalg.inv(S.K)
        ka.append(float(np.trace(S.K_a[:3, :3])))
        kx.append(1.0 / C[0, 0])
        ky.append(1.0 / C[1, 1])
        kz.append(1.0 / C[2, 2])
        mean_t.append(float(d.tensions.mean()))
    assert mean_t[0] < mean_t[1] < mean_t[2]
    assert ka[0] < ka[1] < ka[2]
    assert ka[1] > 1.2 * ka[0]
    assert kx[0] < kx[1] < kx[2]
    assert kz[0] < kz[1] < kz[2]
    assert ky[2] < ky[0]
    assert stability_eigenvalue(stiffness_matrix(rowc, pose, d.tensions).K) > 0.0


def test_fixed_cable_and_degenerate_sets(rowc: Robot) -> None:
    base = distribute(rowc, rowc.home_pose, method="analytic_centre")
    lo, hi = rowc.t_min.copy(), rowc.t_max.copy()
    lo[2] = hi[2] = base.tensions[2]  # fix cable 3 at its centre tension
    d = distribute(rowc, rowc.home_pose, method="analytic_centre", t_min=lo, t_max=hi)
    assert d.status is Status.DEGENERATE
    assert d.action == "none"
    assert d.details["fixed_cables"] == [2]
    assert d.tensions[2] == lo[2]
    assert d.residual < 1e-6
    hi2 = rowc.t_max.copy()
    hi2[:] = lo  # every cable fixed at t_min: infeasible for gravity
    d2 = distribute(rowc, rowc.home_pose, method="analytic_centre", t_min=lo, t_max=lo)
    assert d2.status is Status.INFEASIBLE
    assert d2.action == "emergency_stop"


def test_empty_interior_is_an_emergency_stop(rowc: Robot) -> None:
    huge = np.array([0.0, 0.0, -1e5, 0.0, 0.0, 0.0])
    for meth in ("analytic_centre", "analytic_centre_weighted"):
        d = distribute(rowc, rowc.home_pose, method=meth, wrench=huge)
        assert d.status is Status.INFEASIBLE
        assert d.action == "emergency_stop"
    r7 = _robot(7, 0)  # redundancy 1: the LP phase I decides
    d = distribute(r7, rowc.home_pose, method="analytic_centre", wrench=huge)
    assert d.status is Status.INFEASIBLE
    assert d.details["start"] == "lp_centre"


def test_phase_one_start_when_the_median_is_outside(rowc: Robot) -> None:
    """A wrench the median projection does not balance inside the box: the centre starts
    from the polygon barycenter (r = 2) or the LP centre (r ≠ 2) and still matches."""
    for robot in (rowc, _robot(9, 0)):
        pose = rowc.home_pose
        bm = distribute(robot, pose, method="lp_feasibility")
        W = np.asarray(wrench_matrix(robot, pose))
        lo, hi = robot.t_min, robot.t_max
        # tilt the bounds so that the median is far from the feasible set
        lo2, hi2 = lo.copy(), np.minimum(hi, bm.tensions + 0.3 * (hi - bm.tensions))
        lo2 = np.maximum(lo, bm.tensions - 0.9 * (bm.tensions - lo))
        d = distribute(robot, pose, method="analytic_centre", t_min=lo2, t_max=hi2)
        assert d.status is Status.FEASIBLE
        ref = kkt_centre(W, d.wrench, lo2, hi2)
        assert np.abs(d.tensions - ref).max() / np.abs(ref).max() < 1e-8
        assert d.details["start"] in ("median", "barycenter", "lp_centre")


def test_three_dof_robots() -> None:
    for name in ("planar4", "camera4"):
        robot = preset(name)
        d = distribute(robot, robot.home_pose, method="analytic_centre")
        assert d.status is Status.FEASIBLE
        W = np.asarray(wrench_matrix(robot, robot.home_pose))
        ref = kkt_centre(W, d.wrench, robot.t_min, robot.t_max)
        assert np.abs(d.tensions - ref).max() / np.abs(ref).max() < 1e-8


def test_previous_tensions_warm_start(rowc: Robot) -> None:
    from solvers.tension import DistributionContext

    ctx = DistributionContext(rowc)
    first = distribute(rowc, rowc.home_pose, method="analytic_centre", context=ctx)
    pose = rowc.home_pose + np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    second = distribute(rowc, pose, method="analytic_centre", context=ctx)
    cold = distribute(rowc, pose, method="analytic_centre")
    assert first.feasible
    assert second.details["start"] == "previous"
    np.testing.assert_allclose(second.tensions, cold.tensions, rtol=1e-10)


def test_raw_problem_and_bad_weights(rowc: Robot) -> None:
    W = np.asarray(wrench_matrix(rowc, rowc.home_pose))
    w = distribute(rowc, rowc.home_pose).wrench
    d = distribute_literature(None, None, Method.ANALYTIC_CENTRE, W, w, rowc.t_min, rowc.t_max)
    assert d.status is Status.FEASIBLE
    assert d.motor_torques.size == 0
    with pytest.raises(InvalidInputError) as err:
        distribute(
            rowc, rowc.home_pose, method="analytic_centre_weighted", barrier_weights=[1.0, -1.0] * 4
        )
    assert err.value.field == "barrier_weights"
    with pytest.raises(InvalidInputError) as err:
        distribute(rowc, rowc.home_pose, method="analytic_centre_weighted", stiffness_gain=math.nan)
    assert err.value.field == "stiffness_gain"
