"""Input validation of definitions and stiffness: regressions for defects found in review."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from models.definition import robot_from_dict, robot_to_dict
from models.errors import DefinitionError, InvalidInputError
from models.presets import preset
from models.rotation import euler_xyz_to_matrix
from models.stiffness import stiffness_matrix


def test_zero_length_cable_at_a_rotated_home_pose_is_rejected():
    data = copy.deepcopy(robot_to_dict(preset("rowc")))
    A = np.array(data["cables"][0]["exit_point"])
    b = np.array(data["cables"][0]["anchor_point"])
    phi = [0.0, 0.0, np.pi / 2]
    data["reference_poses"]["home"] = [*(A - euler_xyz_to_matrix(phi) @ b), *phi]
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(data)
    assert err.value.field == "reference_poses"


def test_stiffness_matrix_batch_pose_is_an_invalid_input():
    robot = preset("rowc")
    with pytest.raises(InvalidInputError) as err:
        stiffness_matrix(robot, np.tile(robot.home_pose, (2, 1)), np.ones(robot.m))
    assert err.value.field == "pose"


def test_stiffness_matrix_wrong_tension_count_is_an_invalid_input():
    robot = preset("rowc")
    with pytest.raises(InvalidInputError) as err:
        stiffness_matrix(robot, robot.home_pose, np.ones(robot.m - 1))
    assert err.value.field == "tensions"
