"""Decentralised joint controllers, one per motor (thesis §4.4).

Error convention (see :mod:`simulation.motors`): e_q = q − q_d, e_q̇ = q̇ − q̇_d, the thesis'
e_q; the output τ_c > 0 reels cable in.

* :class:`PD` — τ_c = K_p e_q + K_d e_q̇ (Eq. 4.15), diagonal gains (Eq. 4.16).
* :class:`SML` — balancing sliding-mode/linear controller (Eq. 4.19–4.30):
  σ = e_q̇ + λ e_q, σ̇ by a backward difference, α = max(1 − β(|σ|/(|σ|+ε_σ) + |σ̇|/(|σ̇|+ε_σ̇)), 0),
  u̇ = K_1 ⌈σ⌋^{α/(2−α)} + K_2 ⌈σ̇⌋^α with ⌈x⌋^a = |x|^a sign(x), u integrated by explicit
  Euler at the control rate (500 Hz). The thesis writes u̇ = −K_1… with b(q) < 0 implied by its
  angle convention (σ̇ = a + b τ, Eq. 4.24, and τ reels in); in ours b > 0 … i.e. the same law
  acting in the stabilising direction.

Units: the thesis' gains are per degree (Tab. 4.1, Tab. 4.2, errors plotted in degrees): with
K_p = 0.3 N·m/deg, a 615 kg PC1-PD static error of ≈ 10° follows (§4.5.1: 11°), whereas per
radian it would be ≈ 600°. Both controllers therefore work on errors in degrees
(``angle_unit="deg"``); gains given here are exactly the table values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
DEG = 180.0 / np.pi  # [deg/rad]

# Tab. 4.1 (per degree): ROMP K_p = 0.3 N·m/deg, K_d = 0.03 N·m·s/deg; ROWC 0.008, 0.0012.
PD_GAINS = {"romp": (0.3, 0.03), "rowc": (0.008, 0.0012)}


class PD:
    """τ_c = K_p e_q + K_d e_q̇ per motor; gains per ``angle_unit`` (default: degrees)."""

    name = "PD"

    def __init__(
        self, kp: float | npt.ArrayLike, kd: float | npt.ArrayLike, *, angle_unit: str = "deg"
    ) -> None:
        self.kp = np.asarray(kp, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.scale = DEG if angle_unit == "deg" else 1.0

    @classmethod
    def thesis(cls, robot_name: str) -> PD:
        """Tab. 4.1 gains for "romp" or "rowc"."""
        kp, kd = PD_GAINS[robot_name]
        return cls(kp, kd)

    def reset(self) -> None:
        return None

    def __call__(self, e: Array, ed: Array, dt: float) -> Array:
        return self.scale * (self.kp * e + self.kd * ed)

    @property
    def alpha(self) -> Array | None:
        return None


@dataclass(frozen=True)
class SMLParameters:
    """Tab. 4.2 (ROMP): λ = 0.15 s⁻¹, β = 1.01, ε_σ = 4, ε_σ̇ = 80, K_1 = 4, K_2 = 2."""

    lam: float = 0.15
    beta: float = 1.01
    eps_sigma: float = 4.0
    eps_sigma_dot: float = 80.0
    k1: float = 4.0
    k2: float = 2.0


class SML:
    """Balancing sliding-mode/linear controller (Eq. 4.19–4.30), Euler-integrated.

    State per motor: u (the output τ_c), the previous σ, and the last α (kept for reports:
    thesis Fig. 4.31–4.32). ``u0`` initialises the integrator (0: "the two controllers start
    from an initial null torque output", §4.5.1).
    """

    name = "SML"

    def __init__(
        self,
        params: SMLParameters | None = None,
        *,
        m: int = 8,
        angle_unit: str = "deg",
        u0: npt.ArrayLike | None = None,
    ) -> None:
        self.params = params or SMLParameters()
        self.m = m
        self.scale = DEG if angle_unit == "deg" else 1.0
        self._u0 = np.zeros(m) if u0 is None else np.asarray(u0, dtype=float).copy()
        self.reset()

    def reset(self) -> None:
        self.u = self._u0.copy()
        self.sigma_prev: Array | None = None
        self._alpha = np.ones(self.m)
        self.sigma = np.zeros(self.m)
        self.sigma_dot = np.zeros(self.m)
        self.u_dot = np.zeros(self.m)

    @property
    def alpha(self) -> Array | None:
        return self._alpha

    def __call__(self, e: Array, ed: Array, dt: float) -> Array:
        p = self.params
        sigma = self.scale * (ed + p.lam * e)
        sd = np.zeros_like(sigma) if self.sigma_prev is None else (sigma - self.sigma_prev) / dt
        a_s, a_sd = np.abs(sigma), np.abs(sd)
        ratio = a_s / (a_s + p.eps_sigma) + a_sd / (a_sd + p.eps_sigma_dot)
        alpha = np.maximum(1.0 - p.beta * ratio, 0.0)
        expo = alpha / (2.0 - alpha)
        u_dot = p.k1 * a_s**expo * np.sign(sigma) + p.k2 * a_sd**alpha * np.sign(sd)
        self.u = self.u + dt * u_dot
        self.sigma_prev = sigma
        self.sigma, self.sigma_dot, self.u_dot, self._alpha = sigma, sd, u_dot, alpha
        return self.u.copy()


@dataclass(frozen=True)
class TwistingReport:
    """Twisting-algorithm conditions (Eq. 4.33) and the SML energy condition (Eq. 4.36).

    a_M bounds |h| in σ̈ = h + j u̇ and 0 < b_m ≤ j ≤ b_M (per motor, in the controller's units:
    deg/s² per N·m/s). ``gains_ordered``: K_1 > K_2 > 0; ``reaching``: (K_1 − K_2) b_m > a_M;
    ``twisting``: (K_1 + K_2) b_m − a_M > (K_1 − K_2) b_M + a_M; ``energy``:
    K_1 ε_σ + K_2 ε_σ̇ < K_1 − K_2.
    """

    a_M: float
    b_m: float
    b_M: float
    gains_ordered: bool
    reaching: bool
    twisting: bool
    energy: bool
    energy_lhs: float
    energy_rhs: float

    @property
    def all_hold(self) -> bool:
        return self.gains_ordered and self.reaching and self.twisting and self.energy


def twisting_conditions(
    params: SMLParameters, a_M: float, b_m: float, b_M: float
) -> TwistingReport:
    """Evaluate Eq. 4.33 and Eq. 4.36 for given bounds (see :class:`TwistingReport`)."""
    k1, k2 = params.k1, params.k2
    lhs = k1 * params.eps_sigma + k2 * params.eps_sigma_dot
    return TwistingReport(
        a_M=float(a_M),
        b_m=float(b_m),
        b_M=float(b_M),
        gains_ordered=bool(k1 > k2 > 0),
        reaching=bool((k1 - k2) * b_m > a_M),
        twisting=bool((k1 + k2) * b_m - a_M > (k1 - k2) * b_M + a_M),
        energy=bool(lhs < k1 - k2),
        energy_lhs=float(lhs),
        energy_rhs=float(k1 - k2),
    )


def twisting_bounds(
    inertia: Array,
    ratio: Array,
    mass: float,
    sigma_ddot: Array,
    u_dot: Array,
    *,
    scale: float = DEG,
) -> tuple[float, float, float]:
    """Bounds (a_M, b_m, b_M) for :func:`twisting_conditions` from a recorded run.

    j = scale / J_eff: b_M with the bare motor inertia J, b_m with J + ρ² m (as if one motor
    carried the whole load: conservative). a_M = max |σ̈ − j u̇| over the run, with j taken per
    motor as scale / (J + ρ² m / m_cables) (a mid estimate); σ̈ and u̇ are (N, m) records.
    """
    m_c = inertia.shape[0]
    b_M = float(np.max(scale / inertia))
    b_m = float(np.min(scale / (inertia + ratio**2 * mass)))
    j = scale / (inertia + ratio**2 * mass / m_c)
    h = sigma_ddot - j * u_dot
    return float(np.max(np.abs(h))) if h.size else 0.0, b_m, b_M


__all__ = [
    "DEG",
    "PD",
    "PD_GAINS",
    "SML",
    "SMLParameters",
    "TwistingReport",
    "twisting_bounds",
    "twisting_conditions",
]
