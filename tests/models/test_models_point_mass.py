"""A point-mass robot (dof 3, Skycam-like): the models serve it with 3-row wrench matrices."""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.drives import feedforward_torque
from models.dynamics import dynamic_wrench
from models.elastostatics import cables_at, equilibrium
from models.errors import UnsupportedError
from models.fastpath import wrench_and_lengths
from models.forward_kinematics import forward_kinematics
from models.kinematics import cable_lengths, wrench_matrix
from tests.robots_testlib import point_mass_definition


@pytest.fixture(scope="module")
def point_mass():
    corners = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3]]
    return robot_from_dict(point_mass_definition(corners, "skycam"))


def test_fast_path_and_dynamics_shapes(point_mass):
    X = point_mass.home_pose + np.array([0.3, -0.2, 0.1, 0, 0, 0])
    W, lengths = wrench_and_lengths(point_mass, X)
    np.testing.assert_allclose(W, wrench_matrix(point_mass, X), atol=1e-14)
    np.testing.assert_allclose(lengths, cable_lengths(point_mass, X), atol=1e-14)
    w = dynamic_wrench(point_mass, X, accel=[0, 0, 1.0, 0, 0, 0])
    np.testing.assert_allclose(w, [0, 0, 5.0 * (1.0 + 9.81)])
    ff = feedforward_torque(point_mass, X, [0.1, 0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0])
    np.testing.assert_allclose(W @ ff.tensions, w, atol=1e-9)


def test_forward_kinematics_solves_position_only(point_mass):
    X = point_mass.home_pose + np.array([0.4, 0.3, -0.2, 0, 0, 0])
    res = forward_kinematics(point_mass, cable_lengths(point_mass, X))
    assert res.ok
    np.testing.assert_allclose(res.pose, X, atol=1e-10)


def test_elastostatics_refuses_point_mass(point_mass):
    cables = cables_at(point_mass, point_mass.home_pose, np.full(4, 20.0))
    with pytest.raises(UnsupportedError) as err:
        equilibrium(point_mass, cables)
    assert err.value.field == "robot"
