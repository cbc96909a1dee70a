"""Stops against obstacles: which strategies end before a ball on a cable's way, and the
shortest-feasible search that must also hit nothing."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from models.collision import ConvexShape, Obstacle
from models.kinematics import cable_geometry
from models.presets import preset
from models.robot import Robot
from solvers.interference.stops import stops_before_obstacle
from solvers.trajectory import MotionState, StopStatus, plan_emergency_stop

LIMITS = {"max_jerk": 100.0, "max_acceleration": 5.0}


def _cell() -> tuple[Robot, MotionState, float]:
    """ROMP moving at 0.5 m/s along x; a 3 mm ball on cable 0's midpoint where the platform is
    after 0.1 m (between the time-optimal stop's 0.0375 m and a 0.6 s window's 0.15 m)."""
    robot = preset("romp")
    st = MotionState(pose=robot.home_pose.copy(), twist=np.array([0.5, 0, 0, 0, 0, 0]))
    X = robot.home_pose + np.array([0.1, 0, 0, 0, 0, 0])
    g = cable_geometry(robot, X, "II")
    point = 0.5 * (g.exit_points[0] + X[:3] + g.anchors[0])
    ball = Obstacle("ball", "sphere", ConvexShape(point[None, :], 0.003), {})
    return replace(robot, obstacles=(ball,)), st, 0.1


def test_which_strategies_end_before_the_obstacle() -> None:
    robot, st, _ = _cell()
    rows = stops_before_obstacle(
        robot, st, "ball", strategies=("time_optimal", ("window", 0.6)), **LIMITS
    )
    by = {r.strategy: r for r in rows}
    assert by["time_optimal"].ends_before
    assert by["time_optimal"].stop_distance == pytest.approx(0.0375, abs=1e-9)
    assert not by["window"].ends_before
    cl = by["window"].clearance
    assert cl is not None
    assert cl.min_clearance < 0.0
    assert cl.pair is not None
    assert cl.pair.obstacle == "ball"


def test_interference_is_a_stop_status_and_the_search_respects_it() -> None:
    """A 0.6 s window stop checked for interference: tensions feasible, status INTERFERENCE,
    a violation naming the pair; the shortest feasible stop that hits nothing is found (the
    time-optimal one here), with its proven clear clearance."""
    robot, st, _ = _cell()
    win = plan_emergency_stop(robot, st, "window", window=0.6, interference=True, **LIMITS)
    assert win.status is StopStatus.INTERFERENCE
    assert any("ball" in v for v in win.violations)
    best = plan_emergency_stop(robot, st, "shortest_feasible", interference=True, **LIMITS)
    assert best.status is StopStatus.FEASIBLE
    assert best.clearance is not None
    assert best.clearance.clear
    assert best.stop_distance < 0.1


def test_no_stop_that_hits_nothing() -> None:
    """The ball where the platform is after 0.02 m: every stop of the family passes it, so the
    search reports NO_FEASIBLE_STOP although tensions are feasible."""
    robot = preset("romp")
    st = MotionState(pose=robot.home_pose.copy(), twist=np.array([0.5, 0, 0, 0, 0, 0]))
    X = robot.home_pose + np.array([0.02, 0, 0, 0, 0, 0])
    g = cable_geometry(robot, X, "II")
    point = 0.5 * (g.exit_points[0] + X[:3] + g.anchors[0])
    cell = replace(
        robot, obstacles=(Obstacle("ball", "sphere", ConvexShape(point[None, :], 0.003), {}),)
    )
    plan = plan_emergency_stop(
        cell, st, "shortest_feasible", interference=True, scan_points=4, **LIMITS
    )
    assert plan.status is StopStatus.NO_FEASIBLE_STOP
    assert any("interference" in v for v in plan.violations)
    plain = plan_emergency_stop(cell, st, "shortest_feasible", scan_points=4, **LIMITS)
    assert plain.status is StopStatus.FEASIBLE  # tensions alone: feasible
