"""Drive conversions: winch, gearbox, motor, friction (thesis Eq. 2.1, §3.2, §4.2, App. B).

Per cable: winch radius r_w [m], gearbox ratio R [-] (motor turns per winch turn). Motor angle
q = R l / r_w [rad] (l = r_w q_winch, Eq. 2.1); tension t ↔ motor torque τ = t r_w / R [N·m]
(check: ROMP r_w = 0.06 m, R = 40: 1 N·m ↔ 666.7 N). Friction Model A (App. B), motor side:
τ_f = F_c sign(q̇) + F_v q̇, with an optional smooth sign (tanh(q̇/ε)) for simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel, wrench_matrix
from models.robot import Robot

Array = npt.NDArray[np.float64]


def torque_per_tension(robot: Robot) -> Array:
    """r_w / R (m,) [N·m/N]: the motor-side torque per newton of cable tension."""
    return np.asarray(robot.winch_radius / robot.gear_ratio, dtype=float)


def tension_to_torque(robot: Robot, tensions: npt.ArrayLike) -> Array:
    """Motor-side torque τ = t r_w / R (..., m) [N·m] for tensions (..., m) [N]."""
    return np.asarray(tensions, dtype=float) * torque_per_tension(robot)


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


# --- Feedforward (thesis §4.2.2, Eq. 4.1–4.3) -------------------------------------------------
# Torque sign convention: a positive motor torque produces tension (τ = t r_w / R above), while a
# positive motor speed pays cable out (q = R l / r_w). Friction opposes the motor's motion, so the
# torque that overcomes it, counted in the tension direction, is −friction_torque(q̇). The thesis
# (Eq. 4.3, 4.17) counts q̇ in the torque direction and writes +F_c sign(q̇) + F_v q̇; it is the
# same compensation: hauling cable in (l̇ < 0) needs more torque than the statics alone.


@dataclass(frozen=True, eq=False)
class Feedforward:
    """Feedforward motor torques (..., m) [N·m], positive = producing tension.

    dynamic: τ_da = r_w W⁺ (𝕀_p v̇ + C v − w_g − w_e) / R (Eq. 4.1);
    friction: τ_fc, the Model A friction compensation for the desired motor speeds (Eq. 4.3);
    tensions: W⁺ (…) the least-norm tensions behind τ_da (..., m) [N] (may be negative:
    Eq. 4.1 does not enforce tension bounds; a tension distribution does).
    """

    dynamic: Array
    friction: Array
    tensions: Array

    @property
    def total(self) -> Array:
        """τ_ff = τ_da + τ_fc (..., m) [N·m]."""
        return self.dynamic + self.friction


def friction_compensation(
    robot: Robot, motor_velocity: npt.ArrayLike, smoothing: float = 0.0
) -> Array:
    """τ_fc (..., m) [N·m] overcoming Model A friction at motor speeds q̇ (q = R l / r_w) [rad/s].

    Counted in the tension direction (see the note above): τ_fc = −(F_c sign(q̇) + F_v q̇).
    """
    return -friction_torque(robot, motor_velocity, smoothing)


def feedforward_torque(
    robot: Robot,
    pose: npt.ArrayLike,
    twist: npt.ArrayLike | None = None,
    accel: npt.ArrayLike | None = None,
    *,
    model: GeometricModel = "I",
    external: npt.ArrayLike | None = None,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    coriolis: bool = True,
    friction: bool = True,
    smoothing: float = 0.0,
) -> Feedforward:
    """Feedforward torques for a desired state (Eq. 4.1 + 4.3), one pose (6,) or a batch (N, 6).

    Args:
        pose, twist v_d = [ṗ, ω], accel v̇_d (F_b) [m, rad, m/s, rad/s, m/s², rad/s²].
        model: W_I or W_II; external: w_e (6,) or (N, 6) to anticipate [N, N·m].
        mass, com: the load the feedforward assumes (PC2: platform only; PC2⁺: total mass).
        coriolis: include C v (Eq. 4.1 omits it; it is part of Eq. 2.18).
        friction: add τ_fc for the desired motor speeds q̇_d = R l̇_d / r_w, l̇_d = −Wᵀ v_d.
        smoothing: ε of the smooth sign in the friction term [rad/s] (0 = exact sign).
    Sign check: W t = 𝕀_p v̇ + C v − w_g − w_e is Eq. 2.18 solved for the cable wrench, so at rest
    τ_da = r_w W⁺ (−w_g) / R is the static holding torque (positive on a suspended robot).
    """
    W = wrench_matrix(robot, pose, model)
    w = dynamic_wrench(robot, pose, twist, accel, external, mass=mass, com=com, coriolis=coriolis)
    t = np.einsum("...ij,...j->...i", np.linalg.pinv(W), w)
    tau_da = tension_to_torque(robot, t)
    if friction and twist is not None:
        v = np.broadcast_to(np.asarray(twist, dtype=float)[..., : w.shape[-1]], w.shape)
        rates = -np.einsum("...ji,...j->...i", W, v)  # l̇ = −Wᵀ v
        tau_fc = friction_compensation(robot, motor_velocities(robot, rates), smoothing)
    else:
        tau_fc = np.zeros_like(tau_da)
    return Feedforward(dynamic=tau_da, friction=tau_fc, tensions=t)


# --- Motor model (Eq. 4.17) --------------------------------------------------------------------
# With the conventions above (τ > 0 produces tension, q̇ > 0 pays cable out) Eq. 4.17 reads
#     τ = r_w t / R − friction_torque(q̇) − I_q q̈
# (the thesis counts q in the torque direction and writes τ = I_q q̈ + F_v q̇ + F_c sign(q̇) + …;
# its "R / r_w · t" is dimensionally a typo for r_w t / R, the §3.2 check 1 N·m ↔ 666.7 N).


def motor_torque(
    robot: Robot,
    tensions: npt.ArrayLike,
    motor_velocity: npt.ArrayLike,
    motor_acceleration: npt.ArrayLike | None = None,
    rotor_inertia: float = 0.0,
    smoothing: float = 0.0,
) -> Array:
    """Motor torque (..., m) [N·m] that holds tensions t [N] at motor speeds q̇ [rad/s] and
    accelerations q̈ [rad/s²]; rotor_inertia I_q [kg·m², motor side] (not in the robot file)."""
    tau = tension_to_torque(robot, tensions) - friction_torque(robot, motor_velocity, smoothing)
    if motor_acceleration is not None and rotor_inertia:
        tau = tau - rotor_inertia * np.asarray(motor_acceleration, dtype=float)
    return tau


def tension_from_motor_torque(
    robot: Robot,
    torques: npt.ArrayLike,
    motor_velocity: npt.ArrayLike,
    motor_acceleration: npt.ArrayLike | None = None,
    rotor_inertia: float = 0.0,
    smoothing: float = 0.0,
) -> Array:
    """Cable tensions (..., m) [N] from measured motor torques minus friction (and rotor inertia),
    the inverse of :func:`motor_torque` ('torques minus friction', §2.7.3)."""
    tau = np.asarray(torques, dtype=float) + friction_torque(robot, motor_velocity, smoothing)
    if motor_acceleration is not None and rotor_inertia:
        tau = tau + rotor_inertia * np.asarray(motor_acceleration, dtype=float)
    return torque_to_tension(robot, tau)
