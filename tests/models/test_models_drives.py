"""Drive conversions, friction Model A and the feedforward torques (Eq. 2.1, 4.1–4.3, App. B)."""

from __future__ import annotations

import numpy as np
import pytest

from models.drives import (
    cable_lengths_from_motor,
    feedforward_torque,
    friction_compensation,
    friction_torque,
    motor_positions,
    motor_velocities,
    tension_to_torque,
    torque_to_tension,
)
from models.dynamics import dynamic_wrench
from models.kinematics import cable_rates, wrench_matrix
from models.presets import preset


def test_romp_torque_tension_reference_values():
    """ROMP (r_w = 0.06 m, R = 40): 1 N·m ↔ 666.7 N (§3.2), 4 N·m ↔ 2666.7 N (Fig. 1.17)."""
    robot = preset("romp")
    t = torque_to_tension(robot, np.array([1.0, 4.0] + [0.0] * 6))
    assert t[0] == pytest.approx(666.6667, abs=1e-3)
    assert t[1] == pytest.approx(2666.6667, abs=1e-3)
    np.testing.assert_allclose(tension_to_torque(robot, t), [1.0, 4.0] + [0.0] * 6)


def test_rowc_torque_tension():
    """ROWC (r_w = 0.04 m, R = 5): 150 N ↔ 1.2 N·m motor side."""
    robot = preset("rowc")
    np.testing.assert_allclose(tension_to_torque(robot, np.full(8, 150.0)), 1.2)


def test_motor_position_round_trip():
    robot = preset("romp")
    lengths = np.linspace(3.0, 4.5, 8)
    q = motor_positions(robot, lengths)
    np.testing.assert_allclose(q, lengths * 40 / 0.06)
    np.testing.assert_allclose(cable_lengths_from_motor(robot, q), lengths)
    np.testing.assert_allclose(motor_velocities(robot, np.full(8, 0.5)), 0.5 * 40 / 0.06)


def test_friction_model_a_table_b1():
    """τ_f = F_c sign(q̇) + F_v q̇ with Tab. B.1 coefficients; odd in q̇; smooth sign optional."""
    robot = preset("romp")
    qd = np.full(8, 10.0)
    expected = np.array([0.27, 0.26, 0.29, 0.29, 0.29, 0.26, 0.35, 0.29]) + 10 * np.array(
        [0.0022, 0.002, 0.002, 0.0027, 0.0022, 0.0023, 0.0018, 0.0018]
    )
    np.testing.assert_allclose(friction_torque(robot, qd), expected)
    np.testing.assert_allclose(friction_torque(robot, -qd), -expected)
    np.testing.assert_array_equal(friction_torque(robot, np.zeros(8)), 0.0)
    assert np.all(np.abs(friction_torque(robot, qd, smoothing=1.0) - expected) < 1e-6)


def test_feedforward_at_rest_is_the_holding_torque():
    """PC2 on ROMP: at rest τ_da = r_w W⁺(−w_g)/R ≈ 1.5 N·m per motor (§4.5: 'initial torque
    of around 1.5 N·m'), and no friction term."""
    robot = preset("romp")
    ff = feedforward_torque(robot, robot.home_pose, model="II")
    W = wrench_matrix(robot, robot.home_pose, "II")
    t = np.linalg.pinv(W) @ dynamic_wrench(robot, robot.home_pose)
    np.testing.assert_allclose(ff.tensions, t)
    np.testing.assert_allclose(ff.dynamic, t * 0.06 / 40)
    np.testing.assert_array_equal(ff.friction, 0.0)
    assert np.all((ff.dynamic > 1.2) & (ff.dynamic < 1.9))
    np.testing.assert_allclose(
        W @ ff.tensions, -robot.platform.mass * np.r_[0, 0, -9.81, 0, 0, 0], atol=1e-9
    )


def test_feedforward_friction_sign():
    """Lifting hauls every cable in (l̇ < 0): the friction term adds torque; lowering subtracts."""
    robot = preset("romp")
    X = robot.home_pose
    up = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    assert np.all(cable_rates(robot, X, up) < 0)
    ff_up = feedforward_torque(robot, X, up)
    ff_down = feedforward_torque(robot, X, -up)
    assert np.all(ff_up.friction > 0)
    assert np.all(ff_down.friction < 0)
    qd = motor_velocities(robot, cable_rates(robot, X, up))
    np.testing.assert_allclose(ff_up.friction, friction_compensation(robot, qd))
    np.testing.assert_allclose(ff_up.total, ff_up.dynamic + ff_up.friction)
    np.testing.assert_allclose(ff_up.friction, -friction_torque(robot, qd))


def test_feedforward_acceleration_and_batch():
    """Accelerating upwards needs more torque; batch equals single; PC2⁺ uses the total mass."""
    robot = preset("romp")
    X = np.tile(robot.home_pose, (4, 1)) + np.linspace(0, 0.2, 4)[:, None] * [1, 0, 0, 0, 0, 0]
    v = np.array([0.0, 0.1, 0.2, 0.0, 0.0, 0.0])
    a = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    ff = feedforward_torque(robot, X, v, a)
    rest = feedforward_torque(robot, X, v)
    assert np.all(ff.dynamic.sum(axis=-1) > rest.dynamic.sum(axis=-1))
    for k in range(4):
        np.testing.assert_allclose(ff.total[k], feedforward_torque(robot, X[k], v, a).total)
    heavy = feedforward_torque(robot, X[0], mass=615.0)
    light = feedforward_torque(robot, X[0])
    np.testing.assert_allclose(heavy.dynamic, light.dynamic * 615 / 366, rtol=1e-12)


def test_motor_model_round_trip_and_sign():
    """Eq. 4.17: paying out (q̇ > 0) friction helps the tension, hauling in it opposes; the
    tension estimate from torque minus friction inverts it."""
    from models.drives import motor_torque, tension_from_motor_torque

    robot = preset("romp")
    t = np.linspace(500.0, 1500.0, 8)
    qd = np.array([50.0, -50.0, 10.0, -10.0, 0.0, 100.0, -100.0, 1.0])
    qdd = np.linspace(-20.0, 20.0, 8)
    tau = motor_torque(robot, t, qd, qdd, rotor_inertia=1e-3)
    back = tension_from_motor_torque(robot, tau, qd, qdd, rotor_inertia=1e-3)
    np.testing.assert_allclose(back, t)
    static = tension_to_torque(robot, t)
    assert np.all(tau[qd > 0] < static[qd > 0])
    assert np.all(tau[qd < 0] > static[qd < 0])
