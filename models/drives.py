"""Drive conversions: winch, gearbox, motor, friction (thesis Eq. 2.1, §3.2, §4.2, App. B).

Per cable: winch radius r_w [m], gearbox ratio R [-] (motor turns per winch turn). Motor angle
q = R l / r_w [rad] (l = r_w q_winch, Eq. 2.1); tension t ↔ motor torque τ = t r_w / R [N·m]
(check: ROMP r_w = 0.06 m, R = 40: 1 N·m ↔ 666.7 N). Friction Model A (App. B), motor side:
τ_f = F_c sign(q̇) + F_v q̇, with an optional smooth sign (tanh(q̇/ε)) for simulation.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.robot import Robot

Array = npt.NDArray[np.float64]


def tension_to_torque(robot: Robot, tensions: npt.ArrayLike) -> Array:
    """Motor-side torque τ = t r_w / R (..., m) [N·m] for tensions (..., m) [N]."""
    return np.asarray(tensions, dtype=float) * (robot.winch_radius / robot.gear_ratio)


def torque_to_tension(robot: Robot, torques: npt.ArrayLike) -> Array:
    """Tension t = τ R / r_w (..., m) [N] for motor-side torques (..., m) [N·m]."""
    return np.asarray(torques, dtype=float) * (robot.gear_ratio / robot.winch_radius)


def motor_positions(robot: Robot, lengths: npt.ArrayLike) -> Array:
    """Motor angles q = R l / r_w (..., m) [rad] for cable lengths (..., m) [m]."""
    return np.asarray(lengths, dtype=float) * (robot.gear_ratio / robot.winch_radius)


def cable_lengths_from_motor(robot: Robot, positions: npt.ArrayLike) -> Array:
    """Cable lengths l = r_w q / R (..., m) [m] for motor angles (..., m) [rad]."""
    return np.asarray(positions, dtype=float) * (robot.winch_radius / robot.gear_ratio)


def motor_velocities(robot: Robot, rates: npt.ArrayLike) -> Array:
    """Motor speeds q̇ = R l̇ / r_w (..., m) [rad/s] for cable rates (..., m) [m/s]."""
    return np.asarray(rates, dtype=float) * (robot.gear_ratio / robot.winch_radius)


def friction_torque(robot: Robot, motor_velocity: npt.ArrayLike, smoothing: float = 0.0) -> Array:
    """Model A friction τ_f = F_c sign(q̇) + F_v q̇ (..., m) [N·m], motor side.

    smoothing ε > 0 [rad/s] replaces sign by tanh(q̇/ε) (for integration); 0 gives the exact sign.
    """
    qd = np.asarray(motor_velocity, dtype=float)
    sign = np.tanh(qd / smoothing) if smoothing > 0 else np.sign(qd)
    return robot.coulomb_friction * sign + robot.viscous_friction * qd
