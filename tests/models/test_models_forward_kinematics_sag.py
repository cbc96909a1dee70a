"""Forward kinematics with sagging cables (models.forward_kinematics_sag): the round trip from
the sagging statics' unstrained lengths back to the pose, the equilibrium at the answer checked
with catenaries solved independently, and bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from models.catenary import cable_catenaries_from_lengths
from models.errors import InvalidInputError, UnsupportedError
from models.forward_kinematics import FkStatus
from models.forward_kinematics_sag import forward_kinematics_sag
from models.presets import preset, sagging_preset
from models.statics import wrench_to_balance
from solvers.tension.sag import distribute_sag


@pytest.mark.parametrize(
    ("name", "pose_name"), [("romp", "home"), ("camera4", "home"), ("camera4", "corner_flag")]
)
def test_round_trip_to_1e_9_m(name: str, pose_name: str) -> None:
    """Pose → sagging statics → unstrained lengths → forward kinematics: the pose to 1e-9 m
    (from the straight forward kinematics' start)."""
    robot = sagging_preset(name)
    X = robot.reference_poses[pose_name]
    s = distribute_sag(robot, X)
    assert s.converged
    assert s.unstrained_lengths is not None
    fk = forward_kinematics_sag(robot, s.unstrained_lengths)
    assert fk.status is FkStatus.CONVERGED, fk.message
    assert np.abs(fk.pose[:3] - X[:3]).max() <= 1e-9
    assert np.abs(fk.pose[3:] - X[3:]).max() <= 1e-9
    np.testing.assert_allclose(fk.anchor_tensions, s.distribution.tensions, rtol=1e-6)


def test_equilibrium_at_the_answer_off_a_statics_pose() -> None:
    """Lengths 5 mm longer than the home pose's on one ROMP cable: the answer balances the
    platform with catenaries re-solved from the lengths (‖r‖ ≤ 1e-8 of the weight)."""
    robot = sagging_preset("romp")
    X = robot.home_pose
    L = np.array(distribute_sag(robot, X).unstrained_lengths)
    L[0] += 0.005
    fk = forward_kinematics_sag(robot, L, X)
    assert fk.ok, fk.message
    cc = cable_catenaries_from_lengths(robot, fk.pose, L, robot.own_model)
    f = cc.anchor_forces
    w = wrench_to_balance(robot, fk.pose)
    r = np.concatenate([f.sum(axis=0), np.cross(cc.anchors, f).sum(axis=0)]) + w
    assert np.abs(robot.rows_of(r)).max() <= 1e-8 * np.abs(w).max()
    assert np.abs(fk.pose - X).max() > 1e-4  # it moved


def test_bad_input_is_named() -> None:
    robot = sagging_preset("camera4")
    with pytest.raises(InvalidInputError) as err:
        forward_kinematics_sag(robot, [1.0, 2.0])
    assert err.value.field == "unstrained_lengths"
    with pytest.raises(InvalidInputError) as err:
        forward_kinematics_sag(robot, np.full(robot.m, 50.0), max_iterations=0)
    assert err.value.field == "max_iterations"
    with pytest.raises(UnsupportedError):
        forward_kinematics_sag(preset("camera4"), np.full(robot.m, 50.0))
