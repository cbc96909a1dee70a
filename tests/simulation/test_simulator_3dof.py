"""The simulator on 3-DoF robots: a point mass and a planar platform move in their own rows.

Independent check: the first sub-step's acceleration equals the rows' block of the spatial
inertia (models.dynamics.spatial_inertia) solved against W t + w_g (models.kinematics,
models.statics) at the same state, for tensions away from equilibrium (a vertical planar robot
with a CoM offset, the camera point mass). At rest in equilibrium nothing moves; off-plane
coordinates never move; the closed loop tracks a line on planar4 with feasible tensions.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.dynamics import spatial_inertia
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Platform, Robot
from models.statics import gravity_wrench
from simulation import scenarios
from simulation.simulator import Simulator
from tests.robots_testlib import planar_definition


def _vertical() -> Robot:
    r = robot_from_dict(planar_definition(gravity=[0.0, -9.81, 0.0]))
    return r.with_platform(
        Platform(2.5, np.array([0.02, -0.01, 0.0]), np.diag([0.01, 0.01, 0.02]), r.platform.box)
    )


@pytest.mark.parametrize("robot", [_vertical(), preset("camera4")], ids=["planar", "point"])
def test_first_step_acceleration_is_the_rows_dynamics(robot: Robot) -> None:
    pose = np.asarray(robot.home_pose, dtype=float)
    t = np.linspace(40.0, 70.0, robot.m)
    sim = Simulator(robot, pose=pose, tensions=t)
    dt = sim.params.step
    sim.step(sim.hold_torques, duration=dt)
    acc = sim.twist / dt
    rows = robot.wrench_rows
    M = spatial_inertia(robot, pose)[np.ix_(rows, rows)]
    b = wrench_matrix(robot, pose) @ t + robot.rows_of(gravity_wrench(robot, pose))
    np.testing.assert_allclose(acc[rows], np.linalg.solve(M, b), rtol=1e-6, atol=1e-9)
    others = np.setdiff1d(np.arange(6), rows)
    assert np.all(acc[others] == 0.0)


@pytest.mark.parametrize("name", ["planar4", "camera4"])
def test_at_rest_in_equilibrium_nothing_moves(name: str) -> None:
    robot = preset(name)
    sim = Simulator(robot)
    for _ in range(100):
        sim.step(sim.hold_torques)
    np.testing.assert_allclose(sim.pose, robot.home_pose, atol=1e-9)


def test_closed_loop_on_planar4() -> None:
    """TC2 + PD along a line and back (4 s): sub-millimetre tracking, every cycle feasible,
    no motion off the plane."""
    rec = scenarios.planar_line(duration=4.0)
    err = rec.pose - rec.pose_d
    assert np.abs(err[:, :2]).max() < 1e-3
    assert np.abs(err[:, 5]).max() < 5e-3
    assert rec.feasible.all()
    assert np.all(rec.pose[:, 2:5] == rec.pose[0, 2:5])
