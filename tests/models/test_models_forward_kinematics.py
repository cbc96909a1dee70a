"""Forward kinematics by NLLS (thesis §2.5): exact recovery, warm start, elasticity, failures."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.forward_kinematics import FkStatus, forward_kinematics, twist_between
from models.kinematics import cable_lengths
from models.presets import preset
from models.rotation import perturb_pose
from tests.models.models_testlib import ROBOTS, robot_by_name


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("name", ROBOTS)
def test_recovers_random_poses_from_igm_lengths(name, model):
    """Cold start from home: every random pose within ±0.3 m / ±0.2 rad recovered to < 1e-9."""
    robot = robot_by_name(name)
    rng = np.random.default_rng(7)
    for _ in range(15):
        X = robot.home_pose + np.r_[rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.2, 0.2, 3)]
        res = forward_kinematics(robot, cable_lengths(robot, X, model), model=model)
        assert res.status is FkStatus.CONVERGED, res.message
        assert np.abs(twist_between(res.pose, X)).max() < 1e-9
        assert res.residual < 1e-12
        assert res.iterations <= 10


def test_warm_start_takes_few_iterations():
    """Control-cycle use: from the previous pose (2 ms at 0.5 m/s = 1 mm) it converges in ≤ 3."""
    robot = preset("romp")
    X = robot.home_pose + np.array([0.2, 0.1, -0.1, 0.02, 0.01, 0.05])
    previous = perturb_pose(X, [0.001, 0.0, 0.0, 0.0, 0.0, 0.0005])
    res = forward_kinematics(robot, cable_lengths(robot, X, "II"), previous, model="II")
    assert res.ok
    assert res.iterations <= 3
    assert np.abs(twist_between(res.pose, X)).max() < 1e-10


def test_elastic_correction():
    """With measured tensions, lengths at the pre-tension state map to the stretched pose."""
    robot = preset("romp")
    X = robot.home_pose + np.array([0.1, 0.0, 0.1, 0.0, 0.0, 0.02])
    geometric = cable_lengths(robot, X, "II")
    t = np.linspace(900.0, 1300.0, robot.m)
    ES = robot.young_modulus * robot.cross_section
    measured = geometric - (t - robot.pretension) * (geometric + robot.dead_lengths) / ES
    res = forward_kinematics(robot, measured, model="II", tensions=t)
    assert res.ok
    assert np.abs(twist_between(res.pose, X)).max() < 1e-9
    plain = forward_kinematics(robot, measured, model="II")
    assert np.abs(twist_between(plain.pose, X)).max() > 1e-4  # elongations are mm-scale


@pytest.mark.parametrize("length", [0.1, 1.0])
def test_lengths_too_short_to_close_the_loop(length):
    robot = preset("romp")
    res = forward_kinematics(robot, np.full(robot.m, length))
    assert res.status is FkStatus.INCONSISTENT
    assert not res.ok
    assert "cannot close the loop" in res.message


def test_inconsistent_lengths_give_a_large_residual():
    """Lengths of another pose with one cable 0.3 m too long: no exact solution exists."""
    robot = preset("rowc")
    lengths = cable_lengths(robot, robot.home_pose)
    lengths[2] += 0.3
    res = forward_kinematics(robot, lengths)
    assert not res.ok
    assert res.status in (FkStatus.INCONSISTENT, FkStatus.MAX_ITERATIONS)
    assert res.residual > 1e-3
    assert res.message


def test_nonpositive_length_is_a_status():
    robot = preset("rowc")
    lengths = cable_lengths(robot, robot.home_pose)
    lengths[0] = -1.0
    res = forward_kinematics(robot, lengths)
    assert res.status is FkStatus.INCONSISTENT
    assert "not positive" in res.message


@pytest.mark.parametrize(("lengths", "field"), [(np.ones(7), "lengths"), ([np.nan] * 8, "lengths")])
def test_malformed_input_raises(lengths, field):
    with pytest.raises(InvalidInputError) as err:
        forward_kinematics(preset("rowc"), lengths)
    assert err.value.field == field


def test_twist_between_inverts_perturb_pose():
    a = np.array([0.1, 0.2, 0.3, 0.2, -0.3, 0.4])
    d = np.array([0.01, -0.02, 0.03, 0.1, 0.05, -0.2])
    np.testing.assert_allclose(twist_between(a, perturb_pose(a, d)), d, atol=1e-12)
