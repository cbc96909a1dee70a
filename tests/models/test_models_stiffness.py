"""Gravity wrench, elastic cables, stiffness K = K_p + K_a and the elasto-static ground truth
(thesis §2.4, §2.6; design §5)."""

from __future__ import annotations

import numpy as np
import pytest

from models.dynamics import gravity_stiffness
from models.elastostatics import (
    EquilibriumStatus,
    cables_at,
    cables_from_unstrained,
    displacement,
    equilibrium,
    equilibrium_residual,
)
from models.kinematics import cable_geometry, wrench_matrix
from models.presets import preset
from models.robot import GRAVITY, Platform, _frozen
from models.rotation import euler_xyz_to_matrix
from models.statics import gravity_wrench, wrench_to_balance
from models.stiffness import cable_stiffness, stiffness_matrix
from tests.models.models_testlib import balanced_tensions, fd_twist, robot_by_name

CASES = [("romp", "I"), ("romp", "II"), ("rowc", "I"), ("rowc-pulleys", "II"), ("romp-dead", "II")]


def _offset_pose(robot):
    return robot.home_pose + np.array([0.05, -0.03, 0.04, 0.03, -0.02, 0.05])


def test_gravity_wrench_with_com_offset():
    """w_g = [m g ; (R s_p) × m g] (Eq. 2.19), batch and single agree."""
    robot = preset("romp")
    X = np.array([0.1, 0.2, 1.4, 0.1, -0.2, 0.3])
    com = np.array([0.05, -0.02, -0.3])
    w = gravity_wrench(robot, X, mass=400.0, com=com)
    f = np.array([0.0, 0.0, -400.0 * GRAVITY])
    lever = euler_xyz_to_matrix(X[3:]) @ com
    np.testing.assert_allclose(w, np.r_[f, np.cross(lever, f)], atol=1e-10)
    wb = gravity_wrench(robot, np.stack([X, X]), mass=400.0, com=com)
    np.testing.assert_allclose(wb, np.stack([w, w]), atol=1e-12)
    # Eq. 4.2 at zero orientation: moments [−m g y_G, m g x_G, 0].
    w0 = gravity_wrench(robot, np.r_[X[:3], 0, 0, 0], mass=400.0, com=com)
    mg = 400.0 * GRAVITY
    np.testing.assert_allclose(w0[3:], [-mg * com[1], mg * com[0], 0.0], atol=1e-10)
    ext = np.array([1.0, 2, 3, 4, 5, 6])
    np.testing.assert_allclose(wrench_to_balance(robot, X, ext), gravity_wrench(robot, X) + ext)


@pytest.mark.parametrize(("name", "model"), CASES)
def test_cable_stiffness_uses_total_length(name, model):
    robot = robot_by_name(name)
    X = robot.home_pose
    l_total = cable_geometry(robot, X, model).lengths + robot.dead_lengths
    np.testing.assert_allclose(
        cable_stiffness(robot, X, model),
        robot.young_modulus * robot.cross_section / l_total,
        rtol=1e-14,
    )


@pytest.mark.parametrize(("name", "model"), CASES)
def test_stiffness_against_finite_differences(name, model):
    """K_a = −(dW/dX) t at fixed t, K_p = −W dt/dX with t(X) from the elastic model, and
    K = −d(W(X) t(X))/dX, all by central differences in twist coordinates."""
    robot = robot_by_name(name)
    X = _offset_pose(robot)
    t0 = balanced_tensions(robot, X, model)
    cables = cables_at(robot, X, t0, model)
    np.testing.assert_allclose(cables.tensions(robot, X), t0, rtol=1e-12)
    K = stiffness_matrix(robot, X, t0, model)
    W0 = wrench_matrix(robot, X, model)
    Ka_fd = -fd_twist(lambda Y: wrench_matrix(robot, Y, model) @ t0, X)
    Kp_fd = -W0 @ fd_twist(lambda Y: cables.tensions(robot, Y), X)
    K_fd = -fd_twist(lambda Y: wrench_matrix(robot, Y, model) @ cables.tensions(robot, Y), X)
    scale_a = np.abs(K.K_a).max()
    scale = np.abs(K.K).max()
    np.testing.assert_allclose(K.K_a, Ka_fd, atol=1e-6 * scale_a)
    np.testing.assert_allclose(K.K_p, Kp_fd, atol=1e-7 * scale)
    np.testing.assert_allclose(K.K, K_fd, atol=1e-7 * scale)
    np.testing.assert_allclose(K.K_p, K.K_p.T, atol=1e-9 * scale)


@pytest.mark.parametrize(("name", "model"), CASES)
def test_displacement_matches_elastostatic_equilibrium(name, model):
    """For a small δw the equilibrium displacement of the elastic model equals K⁻¹ δw
    (relative agreement better than 1e-3; measured ~1e-6 or better), one direction at a time."""
    robot = robot_by_name(name)
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0, model)
    cables = cables_at(robot, X0, t0, model)
    base = equilibrium(robot, cables, None, X0)
    assert base.status is EquilibriumStatus.CONVERGED
    assert base.iterations == 0
    K = stiffness_matrix(robot, X0, t0, model)
    worst = 0.0
    for j in range(6):
        dw = np.zeros(6)
        dw[j] = 10.0 if j < 3 else 2.0
        dX = displacement(robot, cables, X0, dw)
        ref = K.displacement(dw)
        worst = max(worst, np.linalg.norm(dX - ref) / np.linalg.norm(ref))
    assert worst < 1e-3, worst


def test_displacement_with_com_offset_needs_gravity_stiffness():
    """With the CoM off P the gravity moment turns with the platform: δX = (K + K_g)⁻¹ δw."""
    base = preset("romp")
    robot = base.with_platform(
        Platform(
            mass=base.platform.mass,
            com=_frozen([0.1, -0.05, -0.4]),
            inertia=base.platform.inertia,
            box=base.platform.box,
        )
    )
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0, "II")
    cables = cables_at(robot, X0, t0, "II")
    K = stiffness_matrix(robot, X0, t0, "II").K  # includes K_g by default
    K_without = stiffness_matrix(robot, X0, t0, "II", gravity=False).K
    np.testing.assert_allclose(K - K_without, gravity_stiffness(robot, X0), atol=1e-9)
    Kg_fd = -fd_twist(lambda Y: gravity_wrench(robot, Y), X0)
    np.testing.assert_allclose(gravity_stiffness(robot, X0), Kg_fd, atol=1e-6)
    for j in (3, 4):
        dw = np.zeros(6)
        dw[j] = 2.0
        dX = displacement(robot, cables, X0, dw)
        ref = np.linalg.solve(K, dw)
        assert np.linalg.norm(dX - ref) / np.linalg.norm(ref) < 1e-3


def test_unstrained_hooke_model_differs_by_the_strain():
    """Hooke's law on unstrained lengths (k = E S / L) is stiffer than K's E S / l_total by the
    strain t/(E S) ≈ 0.1–0.4 %: documented, and the reason K's ground truth is `cables_at`."""
    robot = preset("romp")
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0, "I")
    l_total = cable_geometry(robot, X0, "I").lengths
    ES = robot.young_modulus * robot.cross_section
    L = l_total / (1.0 + t0 / ES)  # unstrained lengths giving t0 at X0
    hooke = cables_from_unstrained(robot, L, "I")
    np.testing.assert_allclose(hooke.tensions(robot, X0), t0, rtol=1e-9)
    ratio = hooke.stiffness / cables_at(robot, X0, t0, "I").stiffness
    np.testing.assert_allclose(ratio, 1.0 + t0 / ES, rtol=1e-12)
    assert np.all(ratio - 1 > 1e-3)


def test_equilibrium_under_load_and_residual():
    """A 50 N lateral water-jet load on ROWC: converged, residual tiny, tensions positive."""
    robot = preset("rowc")
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0)
    cables = cables_at(robot, X0, t0)
    eq = equilibrium(robot, cables, np.array([0.0, 50.0, 0, 0, 0, 0]), X0)
    assert eq.ok
    assert eq.residual < 1e-8
    F, t = equilibrium_residual(robot, cables, eq.pose, np.array([0.0, 50.0, 0, 0, 0, 0]))
    assert np.abs(F).max() < 1e-8
    np.testing.assert_allclose(t, eq.tensions)
    assert not eq.slack.any()
    assert 0 < eq.pose[1] - X0[1] < 1e-2  # pushed along +y by a fraction of a mm to mm


def test_equilibrium_reports_slack_cables():
    """A large pull along −x slackens the +x cables: equilibrium found, slack flagged."""
    robot = preset("rowc")
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0)
    cables = cables_at(robot, X0, t0)
    eq = equilibrium(robot, cables, np.array([-2000.0, 0, 0, 0, 0, 0]), X0)
    assert eq.ok
    assert eq.slack.any()
    assert np.all(eq.tensions[eq.slack] == 0)


def test_equilibrium_no_solution_is_a_status():
    """A suspended robot cannot hold a platform pushed upwards harder than its weight."""
    robot = preset("romp")
    X0 = robot.home_pose
    t0 = balanced_tensions(robot, X0)
    cables = cables_at(robot, X0, t0)
    up = np.array([0, 0, 3 * robot.platform.mass * GRAVITY, 0, 0, 0])
    eq = equilibrium(robot, cables, up, X0, max_iterations=30)
    assert not eq.ok
    assert eq.status in (EquilibriumStatus.DIVERGED, EquilibriumStatus.MAX_ITERATIONS)
