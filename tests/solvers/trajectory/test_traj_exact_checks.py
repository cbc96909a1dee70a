"""Exact kinematic extrema of ruckig profiles and the dense tension check."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    Limits,
    MotionState,
    StopStatus,
    plan_emergency_stop,
    plan_point_to_point,
    sample,
)
from solvers.trajectory.checks import (
    check_tensions,
    kinematic_violations,
    phase_boundaries,
    profile_extrema,
)

ROMP = preset("romp")
ROMP_266 = ROMP.with_platform(ROMP.platform.with_mass(266.0))
MID = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))


def test_profile_extrema_match_a_fine_sampling() -> None:
    """Exact per-coordinate extrema equal a 20 000-point sampling that includes the phase
    boundaries (where |a| peaks; a plain grid misses them by up to j·Δt)."""
    rng = np.random.default_rng(3)
    lim = Limits.uniform(0.5, 1.0, 5.0)
    for _ in range(5):
        start = ROMP.home_pose + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.1, 0.1, 3)]
        target = ROMP.home_pose + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.1, 0.1, 3)]
        state = MotionState(
            start,
            np.r_[rng.uniform(-0.2, 0.2, 3), 0, 0, 0],
            np.r_[rng.uniform(-0.5, 0.5, 3), 0, 0, 0],
        )
        traj = plan_point_to_point(ROMP, state, target, lim)
        assert traj.ok
        ext = profile_extrema(traj.profile, traj.duration)
        t = np.union1d(np.linspace(0.0, traj.duration, 20001), phase_boundaries(traj))
        p, v, a, _ = traj.profile.evaluate(t)
        np.testing.assert_allclose(ext.position_min, p.min(axis=0), atol=1e-7)
        np.testing.assert_allclose(ext.position_max, p.max(axis=0), atol=1e-7)
        np.testing.assert_allclose(ext.max_velocity, np.abs(v).max(axis=0), atol=1e-6)
        np.testing.assert_allclose(ext.max_acceleration, np.abs(a).max(axis=0), atol=1e-5)
        assert np.all(ext.max_velocity <= lim.max_velocity + 1e-9)
        assert np.all(ext.max_acceleration <= lim.max_acceleration + 1e-9)
        assert np.all(ext.max_jerk <= lim.max_jerk + 1e-9)
        assert kinematic_violations(traj) == ()
    # the same profile judged against tighter limits: the exact peaks are named
    tight = dataclasses.replace(traj, limits=Limits.uniform(0.1, 0.2, 1.0))
    assert any(v.startswith("velocity") for v in kinematic_violations(tight))


def test_deceleration_peak_between_samples_is_caught() -> None:
    """Regression (14.2): with 237 m/s³ / 237 m/s² from 0.4 m/s the deceleration peaks at T/2
    between two 2 ms samples; the 2 ms grid says feasible, the exact check finds −1.8 N."""
    plan = plan_emergency_stop(ROMP_266, MID, "time_optimal", 237.0, 237.0)
    grid_only = sample(ROMP_266, plan.trajectory, check_step=None)
    assert grid_only.feasibility is FeasibilityStatus.FEASIBLE  # what the old check reported
    assert plan.status is StopStatus.INFEASIBLE
    assert plan.sampled is not None
    assert plan.sampled.min_margin == pytest.approx(-1.78, abs=0.05)
    assert plan.sampled.worst_time == pytest.approx(plan.stop_time / 2, abs=1e-9)
    assert 0 <= plan.sampled.worst_cable < ROMP.m
    assert plan.violations
    assert "cable" in plan.violations[0]
    # the exact peak deceleration (phase boundary) exceeds every grid sample's
    assert plan.peak_deceleration > np.linalg.norm(grid_only.acceleration[:, :3], axis=1).max()
    assert plan.stop_time / 2 in phase_boundaries(plan.trajectory)


def test_dense_check_agrees_with_brute_force() -> None:
    """The refined check equals a 0.005 ms brute-force scan on a stop near the limit."""
    for jerk in (230.0, 236.0, 240.0):
        traj = plan_emergency_stop(
            ROMP_266, MID, "time_optimal", jerk, jerk, feasibility=False
        ).trajectory
        assert traj is not None
        chk = check_tensions(ROMP_266, traj)
        brute = sample(ROMP_266, traj, times=np.linspace(0, traj.duration, 16001), check_step=None)
        assert chk.worst_margin == pytest.approx(brute.min_margin, abs=1e-3)
        assert chk.feasible == (brute.feasibility is FeasibilityStatus.FEASIBLE)
