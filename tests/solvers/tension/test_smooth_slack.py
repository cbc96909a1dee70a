"""smooth_slack: the wrench-error bounds on random poses across the workspace border, the
threshold rule of its action, continuity through the border, the parameters' checks."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Robot
from solvers.tension import DistributionContext, distribute
from solvers.tension.literature import DEFAULT_PENALTY
from solvers.tension.result import Status

Array = npt.NDArray[np.float64]


def _random_states(robot: Robot, n: int, seed: int) -> list[tuple[Array, Array]]:
    """Poses around home (±0.6 m, ±0.3 rad) with external wrenches (σ 150 N, 15 N·m):
    mostly past the border of the wrench-feasible workspace, some inside."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        p = robot.home_pose.copy()
        p[:3] += rng.uniform(-0.6, 0.6, 3)
        p[3:] += rng.uniform(-0.3, 0.3, 3)
        ext = rng.normal(0.0, 150.0, 6)
        ext[3:] *= 0.1
        out.append((p, ext))
    return out


def test_wrench_error_bounds_across_the_border(rowc: Robot) -> None:
    """a posteriori ‖e‖₂ ≤ f² (‖∇B‖ + ‖∇φ‖) / (2ρ σ_min) everywhere; inside the workspace
    also the a priori ‖e‖₂ ≤ f √((B(t_ac) − B_min) / ρ); past it ‖e‖₂ within 1e-6
    relative of the best any tensions in the box can do (box-constrained least squares)."""
    from scipy.optimize import lsq_linear

    f = float(rowc.t_max.max())
    inside = outside = 0
    for pose, ext in _random_states(rowc, 40, 0):
        d = distribute(rowc, pose, method="smooth_slack", external_wrench=ext)
        assert d.details["converged"]
        assert d.margin > 0.0  # within the bounds, always
        e2 = d.details["wrench_error_2"]
        assert e2 <= d.details["wrench_error_bound"] * (1.0 + 1e-9)
        ac = distribute(rowc, pose, method="analytic_centre", external_wrench=ext)
        W = np.asarray(wrench_matrix(rowc, pose))
        if ac.status is Status.FEASIBLE:
            inside += 1
            lo, hi = rowc.t_min, rowc.t_max
            B = -float(np.sum(np.log(ac.tensions - lo) + np.log(hi - ac.tensions)))
            B_min = -float(np.sum(2.0 * np.log(0.5 * (hi - lo))))
            assert e2 <= f * math.sqrt((B - B_min) / DEFAULT_PENALTY)
            assert d.status is Status.FEASIBLE
        else:
            outside += 1
            ls = lsq_linear(W, -d.wrench, bounds=(rowc.t_min, rowc.t_max), tol=1e-12)
            best = float(np.linalg.norm(W @ ls.x + d.wrench))
            assert d.status is Status.WRENCH_ERROR
            assert best * (1 - 1e-9) <= e2 <= best * (1 + 1e-6) + 1e-9
    assert inside >= 3
    assert outside >= 20


def test_threshold_sets_the_action(rowc: Robot) -> None:
    pose = rowc.home_pose
    ext = np.array([0.0, 0.0, -400.0, 0.0, 0.0, 0.0])  # beyond what the cables can lift
    stop = distribute(rowc, pose, method="smooth_slack", external_wrench=ext)
    err = stop.details["wrench_error"]
    assert stop.status is Status.WRENCH_ERROR
    assert stop.action == "emergency_stop"  # default threshold 0: stop
    assert err > 1.0
    assert math.isclose(err, stop.residual)
    go = distribute(
        rowc, pose, method="smooth_slack", external_wrench=ext, wrench_error_threshold=2.0 * err
    )
    assert go.status is Status.WRENCH_ERROR
    assert go.action == "none"
    assert "within the threshold" in go.message
    np.testing.assert_array_equal(go.tensions, stop.tensions)


def test_continuous_through_the_border(rowc: Robot) -> None:
    """A load ramp through the border: the analytic centre jumps to a stop, smooth slack
    keeps a tension rate of the order of the load rate and a growing known error."""
    ctx = DistributionContext(rowc)
    loads = np.linspace(0.0, 600.0, 121)
    T, E, ac_ok = [], [], []
    for fz in loads:
        ext = np.array([0.0, 0.0, -fz, 0.0, 0.0, 0.0])
        d = distribute(
            rowc,
            rowc.home_pose,
            method="smooth_slack",
            external_wrench=ext,
            context=ctx,
            wrench_error_threshold=1e7,
        )
        T.append(d.tensions)
        E.append(d.details["wrench_error"])
        ac_ok.append(
            distribute(rowc, rowc.home_pose, method="analytic_centre", external_wrench=ext).feasible
        )
    step = np.abs(np.diff(np.array(T), axis=0)).max()
    assert step < 5.0 * (loads[1] - loads[0])  # N per 5 N of load: no jump
    assert not all(ac_ok)
    assert any(ac_ok)  # the ramp crosses the border
    assert np.all(np.diff(E[ac_ok.index(False) :]) >= -1e-6)  # the error grows past it


def test_large_penalty_tracks_the_analytic_centre(rowc: Robot) -> None:
    ac = distribute(rowc, rowc.home_pose, method="analytic_centre")
    ss = distribute(rowc, rowc.home_pose, method="smooth_slack")
    assert ss.status is Status.FEASIBLE
    np.testing.assert_allclose(ss.tensions, ac.tensions, rtol=1e-7)
    low = distribute(rowc, rowc.home_pose, method="smooth_slack", penalty=1e3)
    assert low.status is Status.WRENCH_ERROR  # ρ small: a visible error
    assert low.details["wrench_error_2"] <= low.details["wrench_error_bound"]


def test_three_dof_and_redundancy_four() -> None:
    from tests.solvers.tension.tension_helpers import extended_robot

    for robot in (
        preset("planar4"),
        preset("camera4"),
        extended_robot(preset("rowc"), 10, 0, "ext10"),
    ):
        d = distribute(robot, robot.home_pose, method="smooth_slack")
        assert d.status is Status.FEASIBLE
        ac = distribute(robot, robot.home_pose, method="analytic_centre")
        np.testing.assert_allclose(d.tensions, ac.tensions, rtol=1e-6)


@pytest.mark.parametrize(
    ("field", "kw"),
    [
        ("penalty", {"penalty": 0.0}),
        ("penalty", {"penalty": math.inf}),
        ("wrench_error_threshold", {"wrench_error_threshold": -1.0}),
        ("barrier_weights", {"barrier_weights": [1.0, 2.0]}),
    ],
)
def test_bad_parameters_name_the_field(rowc: Robot, field: str, kw: dict[str, float]) -> None:
    with pytest.raises(InvalidInputError) as err:
        distribute(rowc, rowc.home_pose, method="smooth_slack", **kw)  # type: ignore[arg-type]
    assert err.value.field == field
