"""The fast path (models/fastpath.py) reproduces the reference kinematics to ~1e-15."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.fastpath import WrenchKernel, kernel, wrench_and_lengths
from models.kinematics import cable_geometry, wrench_from_geometry
from models.presets import preset
from tests.models.models_testlib import ROBOTS, robot_by_name

offsets = st.tuples(
    *[st.floats(-0.4, 0.4) for _ in range(3)], *[st.floats(-0.3, 0.3) for _ in range(3)]
).map(np.array)


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("name", ROBOTS)
@given(offset=offsets)
def test_single_matches_reference(name, model, offset):
    robot = robot_by_name(name)
    X = robot.home_pose + offset
    geom = cable_geometry(robot, X, model)
    W, lengths = kernel(robot, model).single(X)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), rtol=0, atol=1e-13)
    np.testing.assert_allclose(lengths, geom.lengths, rtol=0, atol=1e-13)
    W2, l2 = kernel(robot, model).single(list(X))
    np.testing.assert_array_equal(W2, W)
    np.testing.assert_array_equal(l2, lengths)


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("name", ROBOTS)
def test_batch_matches_reference(name, model):
    robot = robot_by_name(name)
    X = robot.home_pose + np.random.default_rng(5).uniform(-0.4, 0.4, (500, 6))
    geom = cable_geometry(robot, X, model)
    W, lengths = wrench_and_lengths(robot, X, model)
    assert W.shape == (500, 6, robot.m)
    assert lengths.shape == (500, robot.m)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), rtol=0, atol=1e-13)
    np.testing.assert_allclose(lengths, geom.lengths, rtol=0, atol=1e-13)


def test_mixed_pulleys_and_points():
    """A robot where only some cables have pulleys (r_p = 0 for the others)."""
    from dataclasses import replace

    from models.robot import _frozen

    base = preset("romp")
    radius = base.pulley_radius.copy()
    radius[::2] = 0.0
    robot = replace(base, pulley_radius=_frozen(radius))
    X = robot.home_pose + np.random.default_rng(2).uniform(-0.3, 0.3, (50, 6))
    geom = cable_geometry(robot, X, "II")
    W, lengths = kernel(robot, "II").batch(X)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), atol=1e-13)
    np.testing.assert_allclose(lengths, geom.lengths, atol=1e-13)
    Ws, ls = kernel(robot, "II").single(X[3])
    np.testing.assert_allclose(Ws, wrench_from_geometry(geom)[3], atol=1e-13)
    np.testing.assert_allclose(ls, geom.lengths[3], atol=1e-13)


def test_anchor_on_swivel_axis_falls_back_to_reference():
    """B_1 exactly below A_1 (the model II singularity): same answer as the reference."""
    robot = preset("romp")
    X = np.r_[robot.exit_points[0] - robot.anchor_points[0] - [0, 0, 2.0], 0, 0, 0]
    geom = cable_geometry(robot, X, "II")
    W, lengths = kernel(robot, "II").single(X)
    np.testing.assert_allclose(lengths, geom.lengths, atol=1e-12)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), atol=1e-12)
    Wb, lb = kernel(robot, "II").batch(np.stack([X, robot.home_pose]))
    np.testing.assert_allclose(lb[0], geom.lengths, atol=1e-12)


def test_kernel_is_memoised_and_validates():
    robot = preset("rowc")
    assert kernel(robot, "I") is kernel(robot, "I")
    with pytest.raises(InvalidInputError) as err:
        WrenchKernel(robot, "III")  # type: ignore[arg-type]
    assert err.value.field == "model"
    with pytest.raises(InvalidInputError) as err:
        wrench_and_lengths(robot, [0.0, np.nan, 0, 0, 0, 0])
    assert err.value.field == "pose"


def _tilted_axes_robot():
    from dataclasses import replace

    from models.robot import _frozen

    base = preset("romp")
    axes = np.tile([0.2, -0.1, 1.0], (base.m, 1))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return replace(base, pulley_axis=_frozen(axes))


@pytest.mark.parametrize(
    "robot_factory",
    [lambda: preset("romp"), _tilted_axes_robot],
    ids=["vertical-axes", "tilted-axes"],
)
def test_close_to_the_swivel_axis(robot_factory):
    """Anchor 1e-3 … 1e-7 m from the swivel axis of cable 1: still the reference's values."""
    robot = robot_factory()
    w = robot.pulley_axis[0]
    side = np.cross(w, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    poses = [
        np.r_[robot.exit_points[0] - robot.anchor_points[0] - 2.0 * w + eps * side, 0, 0, 0]
        for eps in (1e-3, 1e-5, 1e-7)
    ]
    X = np.stack(poses)
    geom = cable_geometry(robot, X, "II")
    W, lengths = kernel(robot, "II").batch(X)
    np.testing.assert_allclose(lengths, geom.lengths, atol=1e-12)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), atol=1e-8)
    for k in range(3):
        Ws, ls = kernel(robot, "II").single(X[k])
        np.testing.assert_allclose(ls, geom.lengths[k], atol=1e-12)
        np.testing.assert_allclose(Ws, wrench_from_geometry(geom)[k], atol=1e-8)


def test_tilted_axes_match_reference():
    robot = _tilted_axes_robot()
    X = robot.home_pose + np.random.default_rng(9).uniform(-0.3, 0.3, (200, 6))
    geom = cable_geometry(robot, X, "II")
    W, lengths = kernel(robot, "II").batch(X)
    np.testing.assert_allclose(W, wrench_from_geometry(geom), atol=1e-13)
    np.testing.assert_allclose(lengths, geom.lengths, atol=1e-13)
