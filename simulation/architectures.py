"""Control architectures of the thesis (§4.2–4.3, Fig. 4.2–4.7).

All are joint-space and decentralised: the reference pose X_d, twist v_d, acceleration v̇_d is
turned into desired motor positions/speeds with the IGM/IKM (model II for ROMP, §4.2.1),
q_d = R l(X_d) / r_w, q̇_d = R l̇ / r_w, and one controller per motor produces τ_c.

=======  ==================================================================================
PC1      τ_m = τ_c                                                            (Fig. 4.2)
PC2      τ_m = τ_c + τ_da(m_MP) + τ_fc                     (Fig. 4.3, Eq. 4.1–4.3)
PC2+     PC2 with the total mass (platform + payload) in τ_da
PC3      PC2 with the real-time mass estimate m(t) in τ_da                (Fig. 4.4, Eq. 4.4)
PCE      PC2+ with q_d → q_d − δq_E, δq_E = R (l + L_WA)(t − t_Cal)/(E S r_w) (Fig. 4.5, 4.6)
TC2      τ_m = ρ·TDA(𝕀 v̇_d + C v_d − w_g + f_c) + τ_fc, f_c = W diag(1/ρ) τ_c  (Fig. 4.7)
=======  ==================================================================================

τ_da = ρ W⁺(𝕀 v̇_d + C v_d − w_g) (Eq. 4.1; the thesis drops C v, which is negligible here),
with ρ = r_w / R; it comes from a :class:`simulation.sources.TensionSource` (pseudo-inverse in
process, vectorised over the whole reference, or per cycle from the service). Friction
compensation (Eq. 4.3, App. B) in this module's sign convention is τ_fc = −(F_c sign(q̇_d) +
F_v q̇_d) (paying out, the friction helps to hold the load). In TC2 an infeasible distribution
returns the prescribed action ``"emergency_stop"`` (§4.3.3, §5.4); the loop then brakes.
δq_E (PCE) uses the force-sensor tensions and is low-pass filtered (time constant 1 s, our
choice, well below the servo and platform dynamics; the thesis neglects its time variation; with
0.2 s the correction loop oscillated and diverged in our simulation). Deviation from Eq. 4.6
(``elasticity_projection``, default on): only the range-space part W⁺W (t − t_Cal) of the
measured tension change is used.
The null-space (internal-tension) part closes a loop of gain exactly 1 around the
internal-tension mode of a redundant robot (shortening a cable raises its tension by k Δl, which
Eq. 4.6 turns back into the same Δl): neutral in statics, unstable with the servo lag in our
simulation (internal tensions oscillate and grow within 3 s with PD). The load-carrying part
is what sags the platform, so the height correction is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import numpy.typing as npt

from models.drives import friction_torque, motor_positions, motor_velocities
from models.dynamics import dynamic_wrench
from models.errors import UnsupportedError
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import GRAVITY, Robot
from simulation.controllers import PD, SML
from simulation.simulator import Measurement
from simulation.sources import InProcessSource, TensionQuery, TensionSource
from solvers.tension import DEFAULT_DIRECTION

if TYPE_CHECKING:
    from solvers.estimation.payload import RecursivePayloadEstimator

Array = npt.NDArray[np.float64]
ArchitectureName = Literal["PC1", "PC2", "PC2+", "PC3", "PCE", "TC2"]
ARCHITECTURES: tuple[str, ...] = ("PC1", "PC2", "PC2+", "PC3", "PCE", "TC2")
Controller = PD | SML


@dataclass(frozen=True, eq=False)
class Reference:
    """A sampled reference: times (N,) [s], poses (N, 6), twists (N, 6), accelerations (N, 6)
    (twists/accelerations [ṗ, ω], [p̈, ω̇] in F_b), at the control period."""

    times: Array
    poses: Array
    twists: Array
    accelerations: Array

    @property
    def period(self) -> float:
        return float(self.times[1] - self.times[0]) if self.times.size > 1 else 0.002

    def __len__(self) -> int:
        return int(self.times.shape[0])


@dataclass(frozen=True, eq=False)
class Command:
    """One cycle's output: torque (m,) [N·m] and what led to it (for records)."""

    torque: Array
    q_d: Array
    qd_d: Array
    error: Array  # e_q = q − q_d (m,) [rad]
    controller: Array  # τ_c (m,)
    feedforward: Array  # τ_ff = τ_da + τ_fc (m,)
    feasible: bool = True
    action: str = "none"
    mass_estimate: float = float("nan")
    compute_time: float = 0.0
    distribution: Array | None = None  # TC2 tensions [N]


@dataclass
class _Plan:
    q_d: Array
    qd_d: Array
    W: Array  # (N, 6, m)
    tau_fc: Array  # (N, m)
    ff_tensions: Array | None  # (N, m) for the feedforward mass (fast path)
    ff_mass: float
    lengths: Array  # (N, m) geometric lengths
    target: Array | None = None  # (N, 6) 𝕀 v̇_d + C v_d − w_g (TC2)


@dataclass
class Architecture:
    """One control architecture around one controller (see module docstring).

    Args:
        name: "PC1" | "PC2" | "PC2+" | "PC3" | "PCE" | "TC2".
        robot: the controller's robot model (nominal data).
        controller: :class:`simulation.controllers.PD` or :class:`SML`.
        source: tension source (default in-process). Per-cycle requests when the source has no
            ``feedforward_batch`` (the service in the loop) or for TC2.
        model: IGM/IKM/W model ("II" for ROMP as in §4.2.1; ROWC has no pulleys: "I").
        feedforward_mass: m in τ_da (PC2: the platform's mass m_MP; PC2+/PCE: the total mass);
            None = the robot's platform mass.
        method, nu, direction: TC2 distribution (barycenter, sotda_corners, intermediate(ν)).
        calibration_tensions: t_Cal for PCE (default robot.pretension).
        estimator_forgetting: PC3 recursive estimator forgetting factor (memory 1/(1−λ) cycles).
    """

    name: str
    robot: Robot
    controller: Controller
    source: TensionSource | None = None
    model: GeometricModel = "II"
    feedforward_mass: float | None = None
    method: str = "barycenter"
    nu: float = 0.0
    direction: tuple[float, ...] = DEFAULT_DIRECTION
    calibration_tensions: Array | None = None
    estimator_forgetting: float = 0.995
    elasticity_time_constant: float = 1.0
    elasticity_projection: bool = True
    elasticity_gain: float = 1.0
    _plan: _Plan | None = field(default=None, init=False, repr=False)
    _reference: Reference | None = field(default=None, init=False, repr=False)
    _dq_e: Array | None = field(default=None, init=False, repr=False)
    _estimator: RecursivePayloadEstimator | None = field(default=None, init=False, repr=False)
    _mass_hat: float = field(default=float("nan"), init=False, repr=False)

    def __post_init__(self) -> None:
        if self.name not in ARCHITECTURES:
            raise UnsupportedError(
                f"unknown architecture '{self.name}', expected one of {', '.join(ARCHITECTURES)}",
                field="architecture",
            )
        if not self.robot.has_pulleys:
            self.model = "I"
        if self.source is None:
            self.source = InProcessSource(self.robot, model=self.model)

    @property
    def label(self) -> str:
        return f"{self.name}-{self.controller.name}"

    # ------------------------------------------------------------------ preparation
    def prepare(self, reference: Reference) -> None:
        """Precompute q_d, q̇_d, W(X_d), τ_fc (and the pseudo-inverse feedforward when the
        source can do it in one vectorised call) for the whole reference."""
        robot = self.robot
        geom = cable_geometry(robot, reference.poses, self.model)
        W = wrench_from_geometry(geom)  # (N, 6, m)
        rates = -np.einsum("nim,ni->nm", W, reference.twists)
        q_d = motor_positions(robot, geom.lengths)
        qd_d = motor_velocities(robot, rates)
        tau_fc = -friction_torque(robot, qd_d)
        m_ff = (
            robot.platform.mass if self.feedforward_mass is None else float(self.feedforward_mass)
        )
        ff = None
        target = None
        if self.name == "TC2":  # the feedforward wrench along the reference, once
            target = dynamic_wrench(
                robot, reference.poses, reference.twists, reference.accelerations, mass=m_ff
            )
        batch = getattr(self.source, "feedforward_batch", None)
        if batch is not None and self.name != "PC1":
            ff = batch(reference.poses, reference.twists, reference.accelerations, mass=m_ff)
        self._plan = _Plan(q_d, qd_d, W, tau_fc, ff, m_ff, np.asarray(geom.lengths), target)
        self._reference = reference
        self._dq_e = np.zeros(robot.m)
        self._mass_hat = m_ff
        self.controller.reset()
        if self.name == "PC3":
            self._estimator = _make_estimator(robot, self.model, self.estimator_forgetting)

    # ------------------------------------------------------------------ one cycle
    def command(self, k: int, meas: Measurement) -> Command:
        """τ_m for reference sample k given the measurement at that instant."""
        plan, ref = self._plan, self._reference
        if plan is None or ref is None:
            raise RuntimeError("call prepare(reference) first")
        robot = self.robot
        dt = ref.period
        q_d, qd_d = plan.q_d[k], plan.qd_d[k]
        ratio = robot.winch_radius / robot.gear_ratio
        if self.name == "PCE":
            t_cal = (
                robot.pretension if self.calibration_tensions is None else self.calibration_tensions
            )
            dt_e = meas.tensions - t_cal
            if self.elasticity_projection:
                W = plan.W[k]
                dt_e = np.linalg.pinv(W) @ (W @ dt_e)  # range-space (load-carrying) part
            dl = (plan.lengths[k] + robot.dead_lengths) * dt_e / robot.stiffness_coefficients
            a = dt / (self.elasticity_time_constant + dt)
            assert self._dq_e is not None
            self._dq_e = self._dq_e + a * (self.elasticity_gain * dl / ratio - self._dq_e)
            q_d = q_d - self._dq_e
        e = meas.q - q_d
        ed = meas.qd - qd_d
        tau_c = self.controller(e, ed, dt)
        if self.name == "PC1":
            return Command(tau_c, q_d, qd_d, e, tau_c, np.zeros(robot.m))
        if self.name == "TC2":
            return self._tc2(k, q_d, qd_d, e, tau_c, ratio)
        m_ff = plan.ff_mass
        if self.name == "PC3":
            m_ff = self._estimate_mass(k, meas)
        compute = 0.0
        if plan.ff_tensions is not None:
            t_ff = plan.ff_tensions[k] * (m_ff / plan.ff_mass)
        else:
            assert self.source is not None
            reply = self.source.request(
                TensionQuery(ref.poses[k], ref.twists[k], ref.accelerations[k], mass=m_ff)
            )
            t_ff, compute = reply.tensions, reply.compute_time
        tau_ff = ratio * t_ff + plan.tau_fc[k]
        return Command(
            tau_c + tau_ff, q_d, qd_d, e, tau_c, tau_ff, mass_estimate=m_ff, compute_time=compute
        )

    def _tc2(
        self, k: int, q_d: Array, qd_d: Array, e: Array, tau_c: Array, ratio: Array
    ) -> Command:
        plan, ref = self._plan, self._reference
        assert plan is not None
        assert ref is not None
        assert self.source is not None
        f_c = plan.W[k] @ (tau_c / ratio)  # (6,); the target is in the robot's rows (dof,)
        wrench = None if plan.target is None else -(plan.target[k] + self.robot.rows_of(f_c))
        reply = self.source.request(
            TensionQuery(
                ref.poses[k],
                ref.twists[k],
                ref.accelerations[k],
                controller_force=f_c,
                mass=plan.ff_mass,
                method=self.method,
                nu=self.nu,
                direction=self.direction,
                wrench=wrench,
            )
        )
        tau = ratio * reply.tensions + plan.tau_fc[k]
        return Command(
            tau,
            q_d,
            qd_d,
            e,
            tau_c,
            tau - tau_c,
            feasible=reply.feasible,
            action=reply.action,
            compute_time=reply.compute_time,
            distribution=reply.tensions,
        )

    def _estimate_mass(self, k: int, meas: Measurement) -> float:
        ref = self._reference
        assert ref is not None
        assert self._plan is not None
        est = self._estimator
        if est is None:  # fallback: vertical force balance, low-pass
            fz = float(self._plan.W[k][2] @ meas.tensions)
            m_new = fz / GRAVITY
            a = 1.0 - self.estimator_forgetting
            self._mass_hat = self._mass_hat + a * (m_new - self._mass_hat)
        else:
            value = est.update(ref.poses[k], meas.tensions).mass
            if np.isfinite(value):
                self._mass_hat = float(value)
        return self._mass_hat


def _make_estimator(
    robot: Robot, model: GeometricModel, forgetting: float
) -> RecursivePayloadEstimator | None:
    """PC3's streaming mass estimator, or None (the vertical force balance takes over) when the
    estimator is unavailable or refuses the robot."""
    try:
        from solvers.estimation.payload import RecursivePayloadEstimator  # noqa: PLC0415 - loads casadi on first use
    except ImportError:
        return None
    try:
        return RecursivePayloadEstimator(robot, forgetting=forgetting, model=model)
    except Exception:  # noqa: BLE001 - an incompatible estimator must not stop the simulation
        return None


def make_controller(kind: str, robot_name: str, m: int) -> Controller:
    """PD (Tab. 4.1) or SML (Tab. 4.2) for "romp" / "rowc"."""
    if kind == "PD":
        return PD.thesis(robot_name)
    if kind == "SML":
        return SML(m=m)

    raise UnsupportedError(f"unknown controller '{kind}', expected PD or SML", field="controller")


__all__ = [
    "ARCHITECTURES",
    "Architecture",
    "ArchitectureName",
    "Command",
    "Reference",
    "make_controller",
]
