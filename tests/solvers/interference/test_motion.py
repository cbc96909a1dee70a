"""Minimum clearance along motions: the proven bound holds against dense sampling, and a touch
between the samples of a coarse grid is caught."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from models.collision import ConvexShape, Obstacle
from models.kinematics import cable_geometry
from models.presets import preset
from solvers.interference import clearances
from solvers.interference.motion import MotionStatus, motion_clearance
from solvers.trajectory import plan_point_to_point

LIMITS = {"max_velocity": [0.5] * 6, "max_acceleration": [1.0] * 6, "max_jerk": [5.0] * 6}


def _romp_motion() -> tuple[object, object]:
    robot = preset("romp")
    X0 = robot.home_pose.copy()
    traj = plan_point_to_point(robot, X0, X0 + [0.3, 0.2, 0.1, 0, 0, 0.1], LIMITS)
    return robot, traj


def test_bound_holds_against_dense_sampling() -> None:
    """ROMP (model II) moving 0.37 m and turning 0.1 rad: CLEAR; the reported lower bound is
    below every one of 4001 sampled clearances and the minimum is the sampled one to the
    tolerance."""
    robot, traj = _romp_motion()
    mc = motion_clearance(robot, traj, tolerance=1e-5)
    assert mc.status is MotionStatus.CLEAR
    ts = np.linspace(0.0, traj.duration, 4001)  # type: ignore[attr-defined]
    dense = clearances(robot, traj.pose(ts)).worst  # type: ignore[attr-defined]
    assert mc.lower_bound <= dense.min() + 1e-12
    assert mc.min_clearance <= dense.min() + 1e-5
    assert mc.min_clearance >= mc.lower_bound


def test_touch_between_coarse_samples_is_caught() -> None:
    """A 4 mm sphere placed on cable 0's midpoint at the instant halfway between two samples of
    an 8-sample grid: every grid sample is clear, the motion interferes, found near that
    instant with the sphere as the pair."""
    robot, traj = _romp_motion()
    T = traj.duration  # type: ignore[attr-defined]
    grid = np.linspace(0.0, T, 8)
    t_hit = 0.5 * (grid[3] + grid[4])
    X = traj.pose(np.array([t_hit]))[0]  # type: ignore[attr-defined]
    g = cable_geometry(robot, X, "II")
    point = 0.5 * (g.exit_points[0] + X[:3] + g.anchors[0])
    ball = Obstacle("ball", "sphere", ConvexShape(point[None, :], 0.004), {})
    cell = replace(robot, obstacles=(ball,))
    coarse = clearances(cell, traj.pose(grid))  # type: ignore[attr-defined]
    assert np.all(coarse.worst > 0.0)
    mc = motion_clearance(cell, traj)
    assert mc.status is MotionStatus.INTERFERENCE
    assert mc.pair is not None
    assert mc.pair.obstacle == "ball"
    assert mc.time == pytest.approx(t_hit, abs=0.02)
    assert mc.min_clearance < 0.0


def test_margin_decides_clear_or_interference() -> None:
    """The same motion with a margin above its minimum clearance (0.5 mm, cable 7 along the
    platform at the start) interferes."""
    robot, traj = _romp_motion()
    mc = motion_clearance(robot, traj, margin=0.002)
    assert mc.status is MotionStatus.INTERFERENCE
    assert mc.min_clearance < 0.002


def test_path_is_proven_clear_with_its_bound() -> None:
    """ROMP's pick-and-place path (A → E, 30 s, model II): the closest approach is 0.28 mm
    (cable 3 against the platform at the start); the verdict-only refinement proves it clear,
    and its lower bound is below every one of 4001 sampled clearances."""
    from solvers.trajectory import plan_path, reference_limits, reference_path

    robot = preset("romp")
    limits, duration = reference_limits("romp_pick_and_place_one_way")
    traj = plan_path(
        robot, reference_path("romp_pick_and_place_one_way"), limits, duration=duration
    )
    mc = motion_clearance(robot, traj, minimum=False)
    assert mc.status is MotionStatus.CLEAR
    ts = np.linspace(0.0, traj.duration, 4001)
    dense = clearances(robot, traj.pose(ts)).worst
    assert 0.0 <= mc.lower_bound <= dense.min() + 1e-12
    assert mc.min_clearance == pytest.approx(2.8138e-4, abs=1e-7)
