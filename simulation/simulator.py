"""Closed-loop plant: rigid platform on straight elastic cables, driven by winch/motor chains.

Physics (thesis §2.3–2.4, Eq. 2.18, 2.27, 4.17; design §5):

* platform: 6-DoF rigid body, state p, R, v = [ṗ, ω] (F_b);
  𝕀_p v̇ = W t + w_g + w_e − C v with 𝕀_p, C v, w_g exactly as ``models.dynamics``
  (spatial inertia about P, Coriolis/centrifugal, gravity with CoM offset). A 3-DoF robot
  moves in its rows only (``robot.wrench_rows``: a point mass ṗ, a planar platform ẋ, ẏ, θ̇):
  v̇ in those rows solves the rows' block of 𝕀_p, the other twist components stay zero and
  the support (the plane, the point's lack of orientation) takes the rest of the wrench;
  a planar robot's gravity is its own vector (``robot.gravity``);
* cables: straight, massless, elastic in tension only,
  t_i = max(0, E S (l_tot,i − L0_i) / L0_i + c_i (l̇_i − ρ_i q̇_i)), l_tot = l(X) + dead length,
  L0_i = dead_i + ρ_i q_i − e_cal,i the unstrained length paid out by winch i. The encoder
  offset e_cal makes q read the geometric length at the calibration pose under the calibration
  tensions (thesis §3.2: t_Cal measured at a known pose; defaults: home pose, robot pretension);
  c_i = η E S / L0_i is Kelvin–Voigt structural damping (η = 5 ms by default, an assumption
  chosen so that the oscillations after dropping M2 (615 → 366 kg, ≈ 4 Hz vertical mode of the
  platform against the gearmotors' reflected inertia) die out in < 2 s as in Fig. 2.18);
  model I or II geometry (model II: swivel pulleys; the tangent points A'_i and wrap
  lengths are refreshed every control period and held over its sub-steps, which is exact to
  first order because d l_II/dX = −W_IIᵀ: the error is second order in the motion over 2 ms);
* motors: :mod:`simulation.motors` (J q̈ = ρ t − τ − τ_f(q̇)), torque held constant over the
  control period (zero-order hold), optional saturation, brakes (immediate stop: q frozen).

Integration: semi-implicit (symplectic) Euler at ``step`` (default 0.5 ms, 4 sub-steps per 2 ms
control period). It does not inject energy (free oscillations decay through the damping, see
the tests), and it is stable for ω_max·dt < 2: :func:`highest_frequency` estimates ω_max from
the platform stiffness/inertia and the motor chains (ROMP ≈ 110 rad/s, ROWC ≈ 350 rad/s, so
ω_max·dt ≤ 0.2). The spatial inertia in F_b and C v are refreshed each control period (they
change with the orientation only; the platform turns by micro-radians in 2 ms).

Sensors (optional Gaussian noise, seeded): encoders q, q̇; force sensors at the platform (the
cable tensions); motor torque from the current (the applied torque).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from models.dynamics import spatial_inertia
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import GRAVITY, Robot
from models.rotation import euler_xyz_to_matrix, matrix_to_euler_xyz, rotation_vector_to_matrix
from simulation.motors import Drives, default_drives
from simulation.sources import static_tensions
from solvers.capabilities import require

Array = npt.NDArray[np.float64]
WrenchFunction = Callable[[float, Array], Array]  # (time [s], pose (6,)) -> w_e (6,) [N, N·m]


@dataclass(frozen=True)
class PlantParameters:
    """Numerical and structural parameters of the plant.

    step             integration step [s] (divides control_period)
    control_period   zero-order-hold period of the torque input [s] (2 ms, 500 Hz, §4.4)
    model            geometric model of the real cables, "I" or "II" (None: II if pulleys)
    cable_damping    η [s]: Kelvin–Voigt damping c_i = η E S / L0_i
    calibration_pose / calibration_tensions   encoder zeroing (None: home pose, robot pretension)
    """

    step: float = 5e-4
    control_period: float = 2e-3
    model: GeometricModel | None = None
    cable_damping: float = 5e-3
    calibration_pose: Array | None = None
    calibration_tensions: Array | None = None

    @property
    def substeps(self) -> int:
        n = int(round(self.control_period / self.step))
        if n < 1 or abs(n * self.step - self.control_period) > 1e-12:
            raise ValueError("step must divide control_period")
        return n


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the sensor noise (0 = ideal sensors); seeded."""

    position: float = 0.0  # encoders [rad]
    velocity: float = 0.0  # [rad/s]
    tension: float = 0.0  # force sensors [N]
    torque: float = 0.0  # motor-current torque [N·m]
    seed: int = 0


@dataclass(frozen=True, eq=False)
class Measurement:
    """What the controller sees at one control instant (all (m,))."""

    time: float
    q: Array  # [rad]
    qd: Array  # [rad/s]
    tensions: Array  # force sensors [N]
    torque: Array  # motor torque from the current [N·m]


@dataclass(frozen=True, eq=False)
class PlantState:
    """Ground truth at one instant."""

    time: float
    pose: Array  # (6,) [m, rad] (XYZ Euler)
    twist: Array  # (6,) [m/s, rad/s]
    q: Array
    qd: Array
    tensions: Array  # (m,) true cable tensions [N]
    braked: bool


@dataclass
class _Payload:
    mass: float
    com: Array
    inertia: Array  # about the CoM, in F_p


@dataclass
class _Fast:
    """Quantities refreshed once per control period."""

    exits: Array = field(default_factory=lambda: np.zeros((0, 3)))
    wrap: Array = field(default_factory=lambda: np.zeros(0))
    Minv: Array = field(default_factory=lambda: np.eye(6))
    bias: Array = field(default_factory=lambda: np.zeros(6))
    gravity: Array = field(default_factory=lambda: np.zeros(6))
    external: Array = field(default_factory=lambda: np.zeros(6))
    const: Array = field(default_factory=lambda: np.zeros(6))


def _skew(w: Array) -> Array:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


_MOMENT_INDEX = np.array([5, 6, 1])  # (G − Gᵀ)[1,2], [2,0], [0,1] of G = Σ b_i f_iᵀ


def _cross(a: Array, b: Array) -> Array:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


class Simulator:
    """The plant. Create it at rest, then call :meth:`step` once per control period.

    Args:
        robot: the robot (its platform mass/CoM is the initial load unless ``mass``/``com``).
        pose: initial pose (6,) [m, rad] (default home pose).
        tensions: initial tensions (m,) [N] with W t + w_g + w_e = 0 at ``pose`` (default: the
            feasible-polygon barycenter, or the closest feasible tensions for other redundancies).
            The motors are wound so that the platform is exactly in equilibrium there; the
            holding torques are :attr:`hold_torques`.
        drives: :class:`simulation.motors.Drives` (default :func:`default_drives`).
        params: :class:`PlantParameters`; noise: :class:`SensorNoise`.
        mass, com: initial total load [kg], CoM in F_p (3,) [m] (inertia scaled with mass).
        external_wrench: constant w_e (6,) or a function (time, pose) -> w_e, sampled once per
            control period.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        pose: npt.ArrayLike | None = None,
        tensions: npt.ArrayLike | None = None,
        drives: Drives | None = None,
        params: PlantParameters | None = None,
        noise: SensorNoise | None = None,
        mass: float | None = None,
        com: npt.ArrayLike | None = None,
        external_wrench: npt.ArrayLike | WrenchFunction | None = None,
        motor_positions: npt.ArrayLike | None = None,
    ) -> None:
        require("simulation", robot, field="robot")  # the capability table decides
        self.robot = robot
        #: the twist rows the platform moves in (point mass: ṗ; planar: ẋ, ẏ, θ̇); the others
        #: stay zero, their wrench taken by the support (module doc)
        self._rows = np.asarray(robot.wrench_rows, dtype=np.intp)
        #: gravity [m/s²] (F_b): a planar robot's own vector, else along −z_b
        self._g = (
            np.asarray(robot.gravity, dtype=float)
            if robot.planar
            else np.array([0.0, 0.0, -GRAVITY])
        )
        self.params = params or PlantParameters()
        self.model: GeometricModel = self.params.model or ("II" if robot.has_pulleys else "I")
        self.drives = drives or default_drives(robot)
        self.noise = noise or SensorNoise()
        self._rng = np.random.default_rng(self.noise.seed)
        self._ES = robot.stiffness_coefficients.astype(float)
        self._dead = robot.dead_lengths.astype(float)
        self._anchors = robot.anchor_points.astype(float)
        self._exit_points = robot.exit_points.astype(float)
        self._axis = robot.pulley_axis.astype(float)
        self._radius = robot.pulley_radius.astype(float)
        self._zero_wrap = np.zeros(robot.m)
        self._pulleys = self.model == "II" and robot.has_pulleys
        self._ratio = self.drives.ratio
        self._eta = float(self.params.cable_damping)
        self._inv_eps = 1.0 / self.drives.friction_smoothing
        self._fc_over_eps = self.drives.coulomb_friction / self.drives.friction_smoothing
        self._payload = _Payload(0.0, np.zeros(3), np.zeros((3, 3)))
        self.set_payload(robot.platform.mass if mass is None else mass, com)
        self.set_external_wrench(external_wrench)
        X0 = np.asarray(robot.home_pose if pose is None else pose, dtype=float)
        self.time = 0.0
        self.p = X0[:3].copy()
        self.R = euler_xyz_to_matrix(X0[3:])
        self.vw = np.zeros(6)  # twist [ṗ, ω] in F_b
        self._steps = 0
        self.braked = False
        self._fast = _Fast()
        self._torque = np.zeros(robot.m)
        self._e_cal = self._calibration_offsets()
        self._L0_offset = self._dead - self._e_cal  # L0 = dead + ρ q − e_cal
        if motor_positions is None:
            t0 = self._initial_tensions(X0, tensions)
            self._set_winding(X0, t0)
            self._refresh()
        else:
            self.q = np.asarray(motor_positions, dtype=float).copy()
            self.qd = np.zeros(robot.m)
            self.settle()
        self._tensions = self._cable_tensions()[0]
        self.hold_torques = self.drives.ratio * self._tensions

    # ---------------------------------------------------------------- configuration
    def set_payload(self, mass: float, com: npt.ArrayLike | None = None) -> None:
        """Change the carried load (pick or drop): total mass [kg], CoM in F_p (3,) [m]."""
        plat = self.robot.platform
        scale = float(mass) / plat.mass
        self._payload = _Payload(
            float(mass),
            np.asarray(plat.com if com is None else com, dtype=float).copy(),
            np.asarray(plat.inertia, dtype=float) * scale,
        )
        if hasattr(self, "_fast"):
            self._refresh()

    @property
    def mass(self) -> float:
        return self._payload.mass

    def set_external_wrench(self, wrench: npt.ArrayLike | WrenchFunction | None) -> None:
        """Constant w_e (6,) [N, N·m], a function (time, pose) -> (6,), or None."""
        if wrench is None:
            self._wrench_fn: WrenchFunction | None = None
            self._wrench_const = np.zeros(6)
        elif callable(wrench):
            self._wrench_fn = wrench
            self._wrench_const = np.zeros(6)
        else:
            self._wrench_fn = None
            self._wrench_const = np.asarray(wrench, dtype=float).reshape(6).copy()

    def brake(self, engaged: bool = True) -> None:
        """Immediate stop (STO + brakes): the motors are locked where they are."""
        self.braked = engaged
        if engaged:
            self.qd = np.zeros_like(self.qd)

    # ---------------------------------------------------------------- state
    @property
    def pose(self) -> Array:
        return np.concatenate([self.p, matrix_to_euler_xyz(self.R)])

    @property
    def twist(self) -> Array:
        return self.vw.copy()

    @property
    def tensions(self) -> Array:
        """True cable tensions at the last instant (m,) [N]."""
        return self._tensions.copy()

    def state(self) -> PlantState:
        return PlantState(
            self.time,
            self.pose,
            self.twist,
            self.q.copy(),
            self.qd.copy(),
            self.tensions,
            self.braked,
        )

    def measure(self) -> Measurement:
        """Sensor readings now (noisy if configured)."""
        n, rng, m = self.noise, self._rng, self.robot.m

        def noisy(x: Array, s: float) -> Array:
            return x + rng.normal(0.0, s, m) if s > 0 else x.copy()

        return Measurement(
            self.time,
            noisy(self.q, n.position),
            noisy(self.qd, n.velocity),
            noisy(self._tensions, n.tension),
            noisy(self._torque, n.torque),
        )

    # ---------------------------------------------------------------- stepping
    def step(self, torque: npt.ArrayLike, duration: float | None = None) -> Measurement:
        """Apply motor torques (m,) [N·m] (zero-order hold) for one control period (or
        ``duration``, a multiple of the step) and return the measurement at its end."""
        tau = self.drives.saturate(np.asarray(torque, dtype=float))
        self._torque = tau
        n = self.params.substeps if duration is None else int(round(duration / self.params.step))
        self._refresh()
        for _ in range(n):
            self._substep(tau)
        self._steps += 1
        if self._steps % 16 == 0:  # re-orthonormalise R (polar factor)
            U, _, Vt = np.linalg.svd(self.R)
            self.R = U @ Vt
        self._tensions = self._cable_tensions()[0]
        return self.measure()

    def _substep(self, tau: Array) -> None:
        """One semi-implicit Euler step (velocities first, positions with the new velocities)."""
        f = self._fast
        dt = self.params.step
        R, p, vw = self.R, self.p, self.vw
        Om = np.array([[0.0, -vw[5], vw[4]], [vw[5], 0.0, -vw[3]], [-vw[4], vw[3], 0.0]])
        rb = self._anchors @ R.T
        vec = f.exits - p - rb
        lc = np.sqrt((vec * vec).sum(axis=1))
        u = vec / lc[:, None]
        ldot = -(u * (vw[:3] + rb @ Om.T)).sum(axis=1)
        ratio = self._ratio
        L0 = self._L0_offset + ratio * self.q
        stretch = lc + f.wrap - L0
        t = (self._ES / L0) * (stretch + self._eta * (ldot - ratio * self.qd))
        t = np.maximum(t, 0.0) * (stretch > 0.0)
        fc = t[:, None] * u
        G = rb.T @ fc
        G = G - G.T
        wrench = np.concatenate((fc.sum(axis=0), G.ravel()[_MOMENT_INDEX])) + f.const
        vw = vw + dt * (f.Minv @ wrench)
        self.vw = vw
        self.p = p + dt * vw[:3]
        Om = np.array([[0.0, -vw[5], vw[4]], [vw[5], 0.0, -vw[3]], [-vw[4], vw[3], 0.0]])
        self.R = R + dt * (Om @ R)
        if not self.braked:
            d = self.drives
            qd = self.qd
            th = np.tanh(qd * self._inv_eps)
            force = ratio * t - tau - d.coulomb_friction * th - d.viscous_friction * qd
            slope = self._fc_over_eps * (1.0 - th * th) + d.viscous_friction
            qd = qd + dt * force / (d.inertia + dt * slope)
            self.qd = qd
            self.q = self.q + dt * qd
        self.time += dt

    def _cable_tensions(self) -> tuple[Array, Array, Array]:
        """True tensions (m,), unit vectors (m, 3), anchors R b_i (m, 3) at the current state."""
        f = self._fast
        vw = self.vw
        rb = self._anchors @ self.R.T
        vec = f.exits - self.p - rb
        lc = np.sqrt((vec * vec).sum(axis=1))
        u = vec / lc[:, None]
        ldot = -(u * (vw[:3] + rb @ _skew(vw[3:]).T)).sum(axis=1)
        L0 = self._L0_offset + self._ratio * self.q
        stretch = lc + f.wrap - L0
        t = (self._ES / L0) * (stretch + self._eta * (ldot - self._ratio * self.qd))
        t = np.maximum(t, 0.0) * (stretch > 0.0)
        return t, u, rb

    def _refresh(self) -> None:
        """Per-control-period quantities: pulley tangent points, 𝕀_p⁻¹, C v, w_g, w_e."""
        f = self._fast
        R = self.R
        if self._pulleys:
            f.exits, wrap = self._pulley_exits(self.p + self._anchors @ R.T)
            f.wrap = wrap + self._dead  # everything of l_tot but the straight part
        else:
            f.exits = self._exit_points
            f.wrap = self._dead
        pl = self._payload
        m = pl.mass
        MS = m * (R @ pl.com)
        S = _skew(MS)
        I_P = R @ pl.inertia @ R.T - S @ S / m
        M = np.empty((6, 6))
        M[:3, :3] = m * np.eye(3)
        M[:3, 3:] = -S
        M[3:, :3] = S
        M[3:, 3:] = I_P
        rows = self._rows
        if rows.size == 6:
            f.Minv = np.asarray(np.linalg.inv(M), dtype=np.float64)
        else:  # the plane / the point: v̇ only in the robot's rows, the support takes the rest
            block = np.ix_(rows, rows)
            Minv = np.zeros((6, 6))
            Minv[block] = np.linalg.inv(M[block])
            f.Minv = Minv
        w = self.vw[3:]
        bias = np.empty(6)
        bias[:3] = _cross(w, _cross(w, MS))
        bias[3:] = _cross(w, I_P @ w)
        f.bias = bias
        gravity = np.empty(6)
        gravity[:3] = m * self._g
        gravity[3:] = _cross(MS, self._g)  # MS × g
        f.gravity = gravity
        if self._wrench_fn is None:
            f.external = self._wrench_const
        else:
            f.external = np.asarray(self._wrench_fn(self.time, self.pose), dtype=float).reshape(6)
        f.const = f.gravity + f.external - f.bias

    def _pulley_exits(self, B: Array) -> tuple[Array, Array]:
        """Model II tangent points A'_i (m, 3) and wrap lengths (m,) for anchors B (m, 3).

        Same construction as ``models.kinematics`` (swivel plane through B_i; tangent from B_i
        to the sheave), written for one pose without the batch machinery (tested equal).
        """
        A, w, r = self._exit_points, self._axis, self._radius
        d = B - A
        d_w = np.einsum("ij,ij->i", d, w)
        d_perp = d - d_w[:, None] * w
        h = np.sqrt(np.einsum("ij,ij->i", d_perp, d_perp))
        x_p = d_perp / np.maximum(h, 1e-12)[:, None]
        d_u = h - r
        D = np.sqrt(d_u * d_u + d_w * d_w)
        phi = np.arctan2(d_w, d_u) + np.arccos(np.clip(r / D, -1.0, 1.0))
        c, s = np.cos(phi), np.sin(phi)
        exits = A + (r * (1.0 + c))[:, None] * x_p + (r * s)[:, None] * w
        wrap = r * np.mod(np.pi - phi, 2.0 * np.pi)
        return exits, wrap

    def static_residual(self) -> Array:
        """Net wrench on the platform at rest (6,) [N, N·m]: W t + w_g + w_e (0 at equilibrium)."""
        self._refresh()
        t, u, rb = self._cable_tensions()
        fc = t[:, None] * u
        G = rb.T @ fc
        G = G - G.T
        return (
            np.concatenate((fc.sum(axis=0), G.ravel()[_MOMENT_INDEX]))
            + self._fast.gravity
            + self._fast.external
        )

    def settle(self, tol: float = 1e-7, max_iter: int = 50) -> int:
        """Move the platform (at rest) to its elasto-static equilibrium for the current motor
        positions: Newton on W t(X) + w_g + w_e = 0 with a finite-difference Jacobian (twist
        δX = [δp, δθ], δθ in F_b). Returns the number of iterations."""

        self.vw = np.zeros(6)
        self.qd = np.zeros(self.robot.m)
        h = 1e-7
        scale = max(self.mass * GRAVITY, 1.0)
        rows = self._rows
        for it in range(max_iter):
            r = self.static_residual()[rows]
            if np.abs(r).max() < tol * scale:
                return it
            J = np.zeros((rows.size, 6))
            p0, R0 = self.p.copy(), self.R.copy()
            for j in rows:
                if j < 3:
                    self.p = p0.copy()
                    self.p[j] += h
                else:
                    e = np.zeros(3)
                    e[j - 3] = h
                    self.R = rotation_vector_to_matrix(e) @ R0
                J[:, j] = (self.static_residual()[rows] - r) / h
                self.p, self.R = p0.copy(), R0.copy()
            dx = np.zeros(6)
            dx[rows] = np.linalg.solve(J[:, rows], -r)
            step = min(1.0, 0.05 / max(np.abs(dx).max(), 1e-300))  # ≤ 5 cm / 0.05 rad per step
            self.p = p0 + step * dx[:3]
            self.R = rotation_vector_to_matrix(step * dx[3:]) @ R0
        self._refresh()
        return max_iter

    # ---------------------------------------------------------------- initialisation
    def _total_lengths(self, pose: Array) -> tuple[Array, Array]:
        geom = cable_geometry(self.robot, pose, self.model)
        return np.asarray(geom.lengths) + self._dead, wrench_from_geometry(geom)

    def _calibration_offsets(self) -> Array:
        X_c = self.params.calibration_pose
        t_c = self.params.calibration_tensions
        X_c = np.asarray(self.robot.home_pose if X_c is None else X_c, dtype=float)
        t_c = np.asarray(self.robot.pretension if t_c is None else t_c, dtype=float)
        l_tot, _ = self._total_lengths(X_c)
        return l_tot * t_c / (self._ES + t_c)

    def _initial_tensions(self, pose: Array, tensions: npt.ArrayLike | None) -> Array:
        if tensions is not None:
            return np.asarray(tensions, dtype=float).copy()
        g = self._g
        MS = self._payload.mass * (self.R @ self._payload.com)
        w = np.concatenate([self._payload.mass * g, np.cross(MS, g)])
        w = w + (self._wrench_const if self._wrench_fn is None else self._wrench_fn(0.0, pose))
        return static_tensions(self.robot, pose, w, model=self.model)

    def _set_winding(self, pose: Array, t0: Array) -> None:
        """Wind the motors so that the cables carry t0 at ``pose`` (platform at rest)."""
        l_tot, _ = self._total_lengths(pose)
        L0 = l_tot * self._ES / (self._ES + t0)  # ES (l_tot − L0)/L0 = t0
        self.q = (L0 - self._dead + self._e_cal) / self.drives.ratio
        self.qd = np.zeros(self.robot.m)


def highest_frequency(
    robot: Robot,
    pose: npt.ArrayLike | None = None,
    drives: Drives | None = None,
    mass: float | None = None,
) -> float:
    """Estimate of the highest natural frequency ω_max [rad/s] of the plant (stiff cables).

    max of (i) the platform modes sqrt(eig(𝕀_p⁻¹ K_p)) with K_p = W diag(E S / l_tot) Wᵀ and
    (ii) the motor modes sqrt(k_i ρ_i² / J_i) on a clamped platform. Use ω_max · step < 2
    (semi-implicit Euler) — the default step gives ≤ 0.2 on both reference robots.
    """

    X = np.asarray(robot.home_pose if pose is None else pose, dtype=float)
    drives = drives or default_drives(robot)
    geom = cable_geometry(robot, X, "I")
    W = wrench_from_geometry(geom)
    k = robot.stiffness_coefficients / (np.asarray(geom.lengths) + robot.dead_lengths)
    K = (W * k) @ W.T
    M = spatial_inertia(robot, X, mass=mass)
    lam = np.linalg.eigvals(np.linalg.solve(M, K)).real
    omega_p = float(np.sqrt(max(lam.max(), 0.0)))
    omega_m = float(np.sqrt((k * drives.ratio**2 / drives.inertia).max()))
    return max(omega_p, omega_m)


__all__ = [
    "Measurement",
    "PlantParameters",
    "PlantState",
    "SensorNoise",
    "Simulator",
    "WrenchFunction",
    "highest_frequency",
]
