"""Winch / gearbox / motor chains of the simulated robot (thesis Eq. 4.17, App. B).

Sign conventions (used everywhere in :mod:`simulation`):

* motor angle q [rad] follows ``models.drives``: q = R l / r_w, so paying cable out is positive
  and the cable length seen by the motor is l = ρ q with ρ = r_w / R [m/rad];
* motor torque τ [N·m] is positive when it reels cable in, i.e. when it holds tension: at rest
  τ = ρ t (``models.drives.tension_to_torque``), which is the thesis' sign for τ_m;
* the joint error is e_q = q − q_d (positive when a cable is longer than desired). Because the
  thesis measures q in the reeling sense, this is exactly the thesis' e_q = q_d − q, and the
  thesis controllers (Eq. 4.15, 4.19–4.30) keep their form.

Motor dynamics per chain (Eq. 4.17 in this convention)::

    J q̈ = ρ t − τ − τ_f(q̇),      τ_f(q̇) = F_c tanh(q̇ / ε) + F_v q̇      (Model A, App. B)

J lumps the motor rotor, the gearbox and the winch drum reflected to the motor shaft. The thesis
gives no inertia: the default 2.5e-3 kg·m² for ROMP is a typical rotor + brake + gearbox input
inertia of a 15 N·m synchronous servomotor (§1.3.1 gives 15.34 N·m nominal, 2200 rpm); ROWC
uses 2e-4 kg·m² (small servomotor, gearbox 5, 80 mm drum). Both are assumptions, documented in
docs/simulation.md. The friction sign is smoothed (ε = 0.05 rad/s) and integrated
linearly-implicitly so the stiff Coulomb slope F_c/ε does not limit the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.robot import Robot

Array = npt.NDArray[np.float64]

ROMP_MOTOR_INERTIA = 2.5e-3  # [kg·m²] assumption (see module docstring)
ROWC_MOTOR_INERTIA = 2.0e-4  # [kg·m²] assumption


@dataclass(frozen=True, eq=False)
class Drives:
    """Per-chain drive data (m,) used by the simulator.

    ratio            ρ = r_w / R [m/rad] (cable length per motor radian)
    inertia          J [kg·m²], motor side
    coulomb_friction F_c [N·m], viscous_friction F_v [N·m·s/rad] (Model A)
    friction_smoothing ε [rad/s] of tanh(q̇/ε)
    torque_limit     |τ| ≤ limit [N·m] (inf = no saturation)
    """

    ratio: Array
    inertia: Array
    coulomb_friction: Array
    viscous_friction: Array
    friction_smoothing: float = 0.05
    torque_limit: Array | None = None

    def friction(self, qd: Array) -> Array:
        """τ_f(q̇) (m,) [N·m]."""
        smooth = np.tanh(qd / self.friction_smoothing)
        return self.coulomb_friction * smooth + self.viscous_friction * qd

    def saturate(self, torque: Array) -> Array:
        if self.torque_limit is None:
            return torque
        return np.clip(torque, -self.torque_limit, self.torque_limit)


def default_drives(
    robot: Robot,
    inertia: float | npt.ArrayLike | None = None,
    *,
    friction: bool = True,
    torque_limit: bool = True,
) -> Drives:
    """Drives of ``robot``: ρ from winch radius and gear ratio, friction from the robot data.

    inertia [kg·m²]: scalar or (m,); default ROMP/ROWC assumption chosen by the gear ratio
    (≥ 20: ROMP-like heavy winch, else ROWC-like).
    """
    m = robot.m
    ratio = np.asarray(robot.winch_radius / robot.gear_ratio, dtype=float)
    if inertia is None:
        heavy = float(np.mean(robot.gear_ratio)) >= 20
        inertia = ROMP_MOTOR_INERTIA if heavy else ROWC_MOTOR_INERTIA
    J = np.broadcast_to(np.asarray(inertia, dtype=float), (m,)).copy()
    fc = robot.coulomb_friction.copy() if friction else np.zeros(m)
    fv = robot.viscous_friction.copy() if friction else np.zeros(m)
    lim = robot.max_motor_torque.copy() if torque_limit else None
    return Drives(
        ratio=ratio, inertia=J, coulomb_friction=fc, viscous_friction=fv, torque_limit=lim
    )


def motor_step(
    drives: Drives, q: Array, qd: Array, torque: Array, tensions: Array, dt: float
) -> tuple[Array, Array]:
    """One semi-implicit step of J q̈ = ρ t − τ − τ_f(q̇); returns (q, q̇) after dt [s].

    The friction is linearised at the current speed (q̇⁺ = q̇ + dt f / (J + dt τ_f')), which is
    unconditionally stable for the monotone friction law; the position uses the new speed.
    """
    th = np.tanh(qd / drives.friction_smoothing)
    fv = drives.viscous_friction
    f = drives.ratio * tensions - torque - drives.coulomb_friction * th - fv * qd
    slope = drives.coulomb_friction * (1.0 - th * th) / drives.friction_smoothing + fv
    qd_new = qd + dt * f / (drives.inertia + dt * slope)
    return q + dt * qd_new, qd_new


__all__ = ["ROMP_MOTOR_INERTIA", "ROWC_MOTOR_INERTIA", "Drives", "default_drives", "motor_step"]
