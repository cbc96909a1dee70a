"""The compiled redundancy-2 kernel equals the numpy reference path (same feasible sets, margins to
rounding) on sample grids of ROMP and ROWC, models I and II, with and without wrench sets and
wrench closure; the poses it cannot decide go to the reference path."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from models import kinematics
from models.presets import preset
from solvers.workspace import _kernel, cone_set, grid_points
from solvers.workspace import feasibility as fz
from solvers.workspace.feasibility import (
    compiled_case,
    orientation_margins,
    pose_margins,
    reference_pose_margins,
)
from tests.solvers.workspace.workspace_testlib import random_robot

EBOX = (
    np.array([-20.0, -20.0, -30.0, -2.0, -2.0, -1.0]),
    np.array([20.0, 20.0, 0.0, 2.0, 2.0, 1.0]),
)  # [N, N·m] for ROMP's 2667 N; scaled
ABOX = (np.array([-1.0, -1.0, -1.0, 0.0, 0.0, 0.0]), np.array([1.0, 1.0, 2.0, 0.0, 0.0, 0.0]))
TOL = 1e-6  # [N] the maps' default feasibility tolerance


def _sample(robot, shape=(7, 6, 5), half_angle=0.3):
    spec = grid_points(robot, shape, inset=0.03)
    tilts = cone_set(half_angle, rings=2, azimuths=5)
    return spec.points, tilts.orientations


def _poses(points, orientations):
    n = len(points)
    return np.concatenate([np.hstack([points, np.broadcast_to(o, (n, 3))]) for o in orientations])


def _assert_same(got, ref, scale):
    """Same infinities, margins within 1e-10 of the robot's tension scale, same feasible set."""
    inf = np.isinf(ref)
    assert np.array_equal(np.isinf(got), inf)
    assert np.array_equal(got[inf], ref[inf])
    np.testing.assert_allclose(got[~inf], ref[~inf], rtol=0, atol=1e-10 * scale)
    assert np.array_equal(got >= -TOL, ref >= -TOL)


@pytest.mark.parametrize("name", ["romp", "rowc"])
@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("case", ["gravity", "boxes", "closure"])
def test_compiled_equals_reference(name, model, case):
    robot = preset(name)
    kw = {"model": model}
    if case == "boxes":
        scale = float(robot.t_max.max()) / 2667.0
        kw |= {"external_wrench_box": (EBOX[0] * scale, EBOX[1] * scale), "acceleration_box": ABOX}
    if case == "closure":
        kw |= {"wrench_closure": True}
    assert compiled_case(robot, model, case == "closure")
    points, orient = _sample(robot)
    poses = _poses(points, orient)
    ref = reference_pose_margins(robot, poses, **kw)
    got = orientation_margins(robot, points, orient, **kw)
    _assert_same(got.margin, ref.margin, float(robot.t_max.max()))
    assert not got.lp_mask.any()
    assert not ref.lp_mask.any()
    feasible = np.mean(ref.margin >= -TOL)
    assert 0.05 < feasible <= 1.0 if case == "closure" else 0.05 < feasible < 0.95
    # the per-pose entry computes every pose the same way, bit for bit
    np.testing.assert_array_equal(pose_margins(robot, poses, **kw).margin, got.margin)


@pytest.mark.parametrize("seed", [3, 4])
def test_random_robot_unequal_limits(seed):
    """Cable-dependent limits take the kernel's unequal-range branch."""
    robot = random_robot(seed)
    rng = np.random.default_rng(seed)
    robot = replace(robot, t_max=robot.t_max * rng.uniform(0.6, 1.4, robot.m))
    points, orient = _sample(robot, (6, 5, 4), 0.2)
    ref = reference_pose_margins(robot, _poses(points, orient)).margin
    got = orientation_margins(robot, points, orient).margin
    _assert_same(got, ref, float(robot.t_max.max()))


def test_upright_default_is_zero_orientation():
    robot = preset("romp")
    points, _ = _sample(robot, (4, 4, 3))
    a = orientation_margins(robot, points, None, model="II").margin
    b = orientation_margins(robot, points, np.zeros((1, 3)), model="II").margin
    np.testing.assert_array_equal(a, b)


def test_zero_length_cable_goes_to_the_reference_path():
    """An anchor on (or within rounding of) its exit point: W undefined or dominated by
    rounding; the reference path decides, as before (−inf where the length is exactly 0)."""
    base = preset("rowc")
    anchors = np.array(base.anchor_points)
    anchors[:2] = 0.0
    robot = replace(base, anchor_points=anchors)
    poses = np.array(
        [
            np.r_[robot.exit_points[0], 0.0, 0.0, 0.0],
            np.r_[robot.exit_points[1] * (1 + 1e-15), 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        ]
    )
    got = pose_margins(robot, poses)
    ref = reference_pose_margins(robot, poses)
    assert got.margin[0] == -np.inf
    assert got.lp_mask[0]
    assert not got.lp_mask[2]
    np.testing.assert_array_equal(got.lp_mask, ref.lp_mask)
    np.testing.assert_allclose(got.margin, ref.margin, rtol=1e-12)


def test_anchor_on_swivel_axis_goes_to_the_reference_path():
    robot = preset("romp")
    B = robot.exit_points[2] + 0.4 * robot.pulley_axis[2]
    poses = np.array([np.r_[B - robot.anchor_points[2], 0.0, 0.0, 0.0]])
    got = pose_margins(robot, poses, model="II")
    ref = reference_pose_margins(robot, poses, model="II")
    np.testing.assert_array_equal(got.margin, ref.margin)
    np.testing.assert_array_equal(got.lp_mask, ref.lp_mask)


def test_singular_basis_goes_to_the_reference_path():
    """Cables 1 and 2 identical: W_B is singular; the reference path's QR basis decides."""
    robot = random_robot(7)
    fields = {name: np.array(getattr(robot, name)) for name in ("exit_points", "anchor_points")}
    for arr in fields.values():
        arr[1] = arr[0]
    robot = replace(robot, **fields)
    points, orient = _sample(robot, (4, 4, 3), 0.1)
    got = orientation_margins(robot, points, orient)
    ref = reference_pose_margins(robot, _poses(points, orient))
    _assert_same(got.margin, ref.margin, float(robot.t_max.max()))
    np.testing.assert_array_equal(got.lp_mask, ref.lp_mask)


def test_other_redundancies_use_the_reference_path():
    robot = preset("romp").without_cable(0)
    assert not compiled_case(robot, "I", False)
    assert not compiled_case(preset("romp"), "III", False)


def test_kernel_constants_are_the_reference_ones():
    assert _kernel.BASIS_GROWTH == fz.BASIS_GROWTH
    assert _kernel.MIN_CABLE_LENGTH == kinematics.MIN_CABLE_LENGTH
    assert _kernel.LENGTH_REL_TOL == kinematics.LENGTH_REL_TOL
