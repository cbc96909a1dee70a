"""IGM I / II, wrench matrix and IKM (thesis §2.1–2.2, design §5)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.kinematics import (
    cable_geometry,
    cable_lengths,
    cable_rates,
    jacobian,
    wrench_matrix,
)
from models.presets import preset
from models.robot import _frozen
from tests.models.models_testlib import (
    ROBOTS,
    fd_twist,
    lengths_of,
    robot_by_name,
    rowc_with_pulleys,
)

ROWC_REFERENCE_POSE = np.array([1.5, 0.35, 0.59, 0.0, 0.0, 0.0])  # Tab. 4.6

offsets = st.tuples(
    *[st.floats(-0.25, 0.25) for _ in range(3)], *[st.floats(-0.15, 0.15) for _ in range(3)]
).map(np.array)


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("name", ROBOTS)
@given(offset=offsets)
def test_wrench_matrix_is_minus_length_gradient(name, model, offset):
    """W = −(dl/dX)ᵀ for the twist δX = [δp, δθ], any pose near home, both models."""
    robot = robot_by_name(name)
    X = robot.home_pose + offset
    W = wrench_matrix(robot, X, model)
    dl = fd_twist(lengths_of(robot, model), X)  # (m, 6)
    np.testing.assert_allclose(W, -dl.T, atol=2e-8)
    np.testing.assert_allclose(jacobian(robot, X, model), dl, atol=2e-8)


@pytest.mark.parametrize("model", ["I", "II"])
def test_cable_rates_match_length_derivative(model):
    """l̇ = −Wᵀ v for a moving pose X(t) with v = [ṗ, ω] (F_b)."""
    robot = preset("romp")
    v = np.array([0.1, -0.2, 0.05, 0.1, -0.05, 0.2])
    X0 = robot.home_pose + np.array([0.1, 0.0, -0.1, 0.05, 0.0, 0.02])
    from models.rotation import perturb_pose

    h = 1e-6
    lp = cable_lengths(robot, perturb_pose(X0, h * v), model)
    lm = cable_lengths(robot, perturb_pose(X0, -h * v), model)
    np.testing.assert_allclose(cable_rates(robot, X0, v, model), (lp - lm) / (2 * h), atol=1e-8)


@pytest.mark.parametrize("name", ["romp", "rowc-pulleys"])
@given(offset=offsets)
def test_igm2_tangent_point_geometry(name, offset):
    """A'_i lies on the sheave circle, in the sheave plane (which contains B_i), the segment
    A'_i→B_i is tangent to the circle and leaves in the cable's travel direction, and
    l = |B − A'| + r·(wrap angle) with the wrap measured from the axis entry point A_i."""
    robot = robot_by_name(name)
    X = robot.home_pose + offset
    g = cable_geometry(robot, X, "II")
    B = X[:3] + g.anchors
    for i in range(robot.m):
        A, w, r = robot.exit_points[i], robot.pulley_axis[i], robot.pulley_radius[i]
        d = B[i] - A
        x_p = d - (d @ w) * w
        x_p /= np.linalg.norm(x_p)
        c = A + r * x_p
        Ap = g.exit_points[i]
        normal = np.cross(x_p, w)
        assert abs((Ap - A) @ normal) < 1e-12  # A' in the sheave plane
        assert abs((B[i] - A) @ normal) < 1e-12  # the plane contains B
        assert abs(np.linalg.norm(Ap - c) - r) < 1e-12  # on the circle
        assert abs((Ap - c) @ (B[i] - Ap)) < 1e-10  # tangent
        # Circle parametrised from the entry point A (s = 0) in the travel direction w.
        s = np.arctan2((Ap - c) @ w, -(Ap - c) @ x_p) % (2 * np.pi)
        travel = np.sin(s) * x_p + np.cos(s) * w
        assert (B[i] - Ap) @ travel / np.linalg.norm(B[i] - Ap) > 1 - 1e-12
        assert g.wrap_lengths[i] == pytest.approx(r * s, abs=1e-12)
        assert g.free_lengths[i] == pytest.approx(np.linalg.norm(B[i] - Ap), abs=1e-12)
        assert g.lengths[i] == pytest.approx(g.free_lengths[i] + g.wrap_lengths[i], abs=1e-12)
        np.testing.assert_allclose(
            g.unit_vectors[i], (Ap - B[i]) / np.linalg.norm(Ap - B[i]), atol=1e-12
        )


def test_romp_wrap_is_about_a_half_turn():
    """ROMP cables arrive from below and go down to the platform: wrap angle in (π/2, π)."""
    robot = preset("romp")
    g = cable_geometry(robot, robot.home_pose, "II")
    angle = g.wrap_lengths / robot.pulley_radius
    assert np.all(angle > np.pi / 2)
    assert np.all(angle < np.pi)


def test_igm2_tends_to_igm1_as_radius_vanishes():
    """r_p → 0: model II lengths and W converge to model I (error O(r_p))."""
    base = preset("romp")
    X = base.home_pose + np.array([0.2, -0.1, 0.1, 0.05, -0.03, 0.1])
    lI = cable_lengths(base, X, "I")
    WI = wrench_matrix(base, X, "I")
    errors = []
    for r in (1e-2, 1e-4, 1e-6, 1e-8):
        from dataclasses import replace

        robot = replace(base, pulley_radius=_frozen(np.full(base.m, r)))
        errors.append(np.abs(cable_lengths(robot, X, "II") - lI).max())
        assert np.abs(wrench_matrix(robot, X, "II") - WI).max() < 10 * r
    assert errors[-1] < 1e-7
    assert all(b < a for a, b in zip(errors, errors[1:]))


@pytest.mark.parametrize("model", ["I", "II"])
def test_lengths_are_continuous_along_a_path(model):
    """Along a path sampled finely, lengths change by at most (1 + |b|)·|δX| per step."""
    robot = preset("romp")
    start = robot.home_pose + np.array([-0.8, -0.8, -0.4, -0.2, -0.2, -0.5])
    stop = robot.home_pose + np.array([0.8, 0.8, 0.4, 0.2, 0.2, 0.5])
    path = np.linspace(start, stop, 2001)
    L = cable_lengths(robot, path, model)
    jumps = np.abs(np.diff(L, axis=0)).max()
    step = np.linalg.norm(np.diff(path, axis=0), axis=1).max()
    reach = 1.0 + np.linalg.norm(robot.anchor_points, axis=1).max()
    assert jumps <= 1.01 * reach * step


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("name", ROBOTS)
def test_batch_equals_single(name, model):
    robot = robot_by_name(name)
    rng = np.random.default_rng(1)
    X = robot.home_pose + rng.uniform(-0.1, 0.1, (7, 6))
    Wb = wrench_matrix(robot, X, model)
    lb = cable_lengths(robot, X, model)
    for k in range(7):
        np.testing.assert_allclose(Wb[k], wrench_matrix(robot, X[k], model), atol=1e-14)
        np.testing.assert_allclose(lb[k], cable_lengths(robot, X[k], model), atol=1e-14)


def test_rowc_reference_pose_full_rank_and_lengths():
    """ROWC at p = [1.5, 0.35, 0.59] (Tab. 4.6): W_I has rank 6; lengths pinned (Tab. 1.4/1.5)."""
    robot = preset("rowc")
    W = wrench_matrix(robot, ROWC_REFERENCE_POSE)
    s = np.linalg.svd(W, compute_uv=False)
    assert np.linalg.matrix_rank(W) == 6
    assert s[-1] > 0.1  # well conditioned: smallest singular value 0.164
    lengths = cable_lengths(robot, ROWC_REFERENCE_POSE)
    print("ROWC cable lengths at the reference pose [m]:", np.array2string(lengths, precision=6))
    # Independent: A from Tab. 1.4, B from Tab. 1.5, l = |A − p − B|.
    A = np.array(
        [
            [-0.54, 0.02, 2.71],
            [-0.08, 0.13, 0.44],
            [-0.08, 0.57, 0.44],
            [-0.54, 0.68, 2.71],
            [3.41, 0.68, 2.71],
            [2.95, 0.57, 0.44],
            [2.95, 0.13, 0.44],
            [3.41, 0.02, 2.71],
        ]
    )
    B = np.array(
        [
            [-0.21, 0.19, -0.24],
            [-0.21, 0.19, 0.24],
            [-0.21, -0.19, 0.24],
            [-0.21, -0.19, -0.24],
            [0.21, -0.19, -0.24],
            [0.21, -0.19, 0.24],
            [0.21, 0.19, 0.24],
            [0.21, 0.19, -0.24],
        ]
    )
    np.testing.assert_allclose(
        lengths, np.linalg.norm(A - ROWC_REFERENCE_POSE[:3] - B, axis=1), atol=1e-12
    )
    reference = [3.031320, 1.482262, 1.482262, 3.031320, 2.954657, 1.363011, 1.363011, 2.954657]
    np.testing.assert_allclose(lengths, reference, atol=1e-6)


def test_romp_home_lengths_pinned():
    """ROMP at home [0, −0.12, 1.5175]: model I (Tab. 1.1) and model II (r_p = 0.075 m)."""
    robot = preset("romp")
    ref_I = [3.783714, 3.759924, 3.327270, 4.169267, 4.004059, 3.910057, 3.496033, 4.370216]
    ref_II = [3.857426, 3.863874, 3.406213, 4.265140, 4.075752, 4.010771, 3.572848, 4.462865]
    np.testing.assert_allclose(cable_lengths(robot, robot.home_pose, "I"), ref_I, atol=1e-6)
    np.testing.assert_allclose(cable_lengths(robot, robot.home_pose, "II"), ref_II, atol=1e-6)


def test_model_ii_equals_model_i_without_pulleys():
    robot = preset("rowc")
    X = ROWC_REFERENCE_POSE + 0.05
    np.testing.assert_array_equal(wrench_matrix(robot, X, "II"), wrench_matrix(robot, X, "I"))


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((2, 3, 6)), [0, 0, np.nan, 0, 0, 0]])
def test_bad_pose_rejected(bad):
    with pytest.raises(InvalidInputError) as err:
        cable_lengths(preset("romp"), bad)
    assert err.value.field == "pose"


def test_unknown_model_rejected():
    with pytest.raises(InvalidInputError) as err:
        cable_lengths(rowc_with_pulleys(), ROWC_REFERENCE_POSE, "III")  # type: ignore[arg-type]
    assert err.value.field == "model"
