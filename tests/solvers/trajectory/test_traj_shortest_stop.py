"""Shortest feasible emergency stop: a scan + bisection over the stop family."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    MotionState,
    StopStatus,
    plan_emergency_stop,
    sample,
)
from solvers.trajectory.estop import frame_excursion

ROMP = preset("romp")
ROMP_266 = ROMP.with_platform(ROMP.platform.with_mass(266.0))
BORDER = MotionState(np.array([0.0, -2.4, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))


def _brute_feasible(plan) -> bool:
    traj = plan.trajectory
    s = sample(ROMP_266, traj, times=np.linspace(0.0, traj.duration, 8001), check_step=None)
    return s.feasibility is FeasibilityStatus.FEASIBLE


def test_border_stop_is_found() -> None:
    """Regression: near the border soft stops leave the feasible set and λ = 1 is too hard;
    the old search gave up (253 mm plan). A ≤ 73 ms, ≤ 14.6 mm stop exists and is found."""
    full = plan_emergency_stop(ROMP_266, BORDER, "time_optimal", 1000.0, 1000.0)
    soft = plan_emergency_stop(ROMP_266, BORDER, "time_optimal", 1.0, 1.0)
    assert full.status is StopStatus.INFEASIBLE
    assert soft.status is StopStatus.INFEASIBLE
    plan = plan_emergency_stop(ROMP_266, BORDER, "shortest_feasible", 1000.0, 1000.0)
    assert plan.status is StopStatus.FEASIBLE
    assert plan.violations == ()
    assert plan.stop_time <= 0.073 + 1e-9
    assert plan.stop_distance <= 0.0146 + 1e-9
    assert _brute_feasible(plan)
    assert frame_excursion(ROMP_266, plan.trajectory) == 0.0
    # and it is the shortest in its neighbourhood: 1 % harder is infeasible
    harder = plan_emergency_stop(
        ROMP_266, BORDER, "time_optimal", plan.max_jerk * 1.01, plan.max_acceleration * 1.01
    )
    assert harder.status is StopStatus.INFEASIBLE


MID = MotionState(np.array([0.0, 0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))


def test_mid_workspace_shortest_stop() -> None:
    """docs/trajectory.md example: 1000 / 1000 from 0.4 m/s mid-workspace. Jerk and
    acceleration are scaled independently: full jerk, ≈ 9.65 m/s² (51.1 ms, 10.2 mm); scaling
    them together (λ = 0.235) gave 82.5 ms and 16.5 mm."""
    plan = plan_emergency_stop(ROMP_266, MID, "shortest_feasible", 1000.0, 1000.0)
    assert plan.status is StopStatus.FEASIBLE
    assert plan.scale == 1.0
    assert plan.max_acceleration == pytest.approx(9.65, abs=0.1)
    assert plan.stop_time == pytest.approx(0.0511, abs=0.0005)
    assert plan.stop_distance == pytest.approx(0.0102, abs=0.0002)
    assert plan.stop_time < 0.0522  # a time_optimal stop with the same jerk and a lower a
    assert _brute_feasible(plan)


def test_shortest_feasible_beats_the_acceleration_line() -> None:
    """No feasible stop with the full jerk and any lower acceleration limit (40 values) is
    shorter than the search's answer (to its 0.5 % bisection resolution)."""
    plan = plan_emergency_stop(ROMP_266, MID, "shortest_feasible", 1000.0, 1000.0)
    shortest = np.inf
    for acc in np.geomspace(1000.0, 1.0, 40):
        p = plan_emergency_stop(ROMP_266, MID, "time_optimal", 1000.0, float(acc))
        if p.status is StopStatus.FEASIBLE:
            shortest = min(shortest, p.stop_time)
    assert np.isfinite(shortest)
    assert plan.stop_time <= shortest * 1.005


def test_no_feasible_stop_reports_violations_and_stays_in_frame() -> None:
    """From 5 m/s near the border every stop with ≤ 10 m/s² runs out of the frame: the status
    says so, the violations name the excursion; the old code returned a 1,252 m plan."""
    st = MotionState(np.array([0.0, -2.4, 1.0, 0, 0, 0]), np.array([0.0, -5.0, 0, 0, 0, 0]))
    plan = plan_emergency_stop(ROMP_266, st, "shortest_feasible", 10.0, 10.0)
    assert plan.status is StopStatus.NO_FEASIBLE_STOP
    assert any("frame box" in v for v in plan.violations)
    assert plan.scale == 1.0  # the one leaving the frame least
    assert plan.stop_distance < 5.0
    # a robot with a big frame: the least-infeasible plan is inside it and has a tension
    # violation
    st2 = MotionState(np.array([0.0, -2.4, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    plan2 = plan_emergency_stop(ROMP_266, st2, "shortest_feasible", 1e5, 1e5, min_scale=0.5)
    assert plan2.status is StopStatus.NO_FEASIBLE_STOP
    assert frame_excursion(ROMP_266, plan2.trajectory) == 0.0
    assert any("tension margin" in v for v in plan2.violations)
    assert plan2.sampled is not None
    assert plan2.sampled.min_margin < 0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"min_scale": 0.0}, "min_scale"),
        ({"min_scale": 2.0}, "min_scale"),
        ({"scan_points": 1}, "scan_points"),
    ],
)
def test_invalid_search_options(kwargs, field) -> None:
    with pytest.raises(InvalidInputError) as err:
        plan_emergency_stop(ROMP_266, BORDER, "shortest_feasible", 10.0, 10.0, **kwargs)
    assert err.value.field == field
