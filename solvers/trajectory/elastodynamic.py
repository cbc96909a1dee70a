"""Elasto-dynamic model of a stop: rigid platform on elastic cables (thesis ch. 5, §5.2–5.3).

Model. The platform is a rigid body (mass, CoM, inertia of ``robot.platform`` or an override)
hanging on m straight, massless, linear-elastic cables. Cable i has stiffness coefficient E S
and an unstretched length l0_i(t) set by its winch; its total length is
L_i(X) = l_i(X) + dead_i (IGM model I or II) and its tension is unilateral,

    t_i = max(0, E S (L_i − l0_i) / l0_i + c_i (L̇_i − l̇0_i)),

with a light *stiffness-proportional* structural damping c_i = β E S / l0_i (Rayleigh, β = 2ζ/ω₁
so the first (lowest) elastic mode of the locked robot has damping ratio ζ, default 3 %, higher
modes more; the thesis only says the oscillations die out within ≈2 s after a load drop, §2.7:
ζ = 3 % at ≈9 Hz gives e^(−ζω₁·2 s) ≈ 3 %). Dynamics (Eq. 2.18): 𝕀_p v̇ + C v = W t + w_g + w_e.

At t = 0 the state is (pose X0, twist v0) and the tensions t0 are a distribution of the rigid
dynamic wrench at the braking instant (so the elastic model starts in equilibrium with the rigid
one); l0_i(0) = L_i(X0) / (1 + t0_i / (E S)).
Drive train (optional): each cable is in series with an equivalent linear drive stiffness
k_d,i [N/m] at the cable (winch/gearbox/brake torsion + frame compliance), so the line
stiffness is k_i = 1/(l0_i/(E S) + 1/k_d,i) and t_i = max(0, k_i (L_i − l0_i) + β k_i (...));
dead lengths may be overridden per call; a first-order sensor model (time constant τ) gives
the tensions a band-limited force sensor would report (``sensor_tensions``). Named parameter
sets: ``STOP_MODELS`` / ``stop_model(name)`` ("neutral" = rigid drives, robot dead lengths,
ideal sensor; "romp_thesis_fit" = the documented fit to §5.3.2, see docs/trajectory.md).
- immediate stop (brakes): l0 is frozen (motors locked at the braking instant, no brake slip),
  or follows the brake engagement command of ``estop`` (brake_time, torque ramp);
- controlled stop: l0_i(t) = l0_i(0) + l_i(X_d(t)) − l_i(X_d(0)) follows the commanded stop
  trajectory X_d (ideal position-controlled motors).
Integration: fixed-step classical RK4 (default 0.5 ms; ROMP's highest locked mode is ≈16 Hz)
on y = [p, φ, ṗ, ω] with φ̇ = E(φ)⁻¹ ω.
ω₁ from the generalised eigenproblem K x = ω² 𝕀_p x with K = W diag(k) Wᵀ (+ the geometric
stiffness −(dW/dX) t0 when models.stiffness is available).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy.signal import lfilter

from models.dynamics import coriolis_wrench, spatial_inertia
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import GRAVITY, Robot
from models.statics import gravity_wrench
from models.stiffness import stiffness_matrix
from solvers.trajectory.types import Array, ElasticResponse, StopModel

LengthCommand = Callable[[float], tuple[Array, Array]]  # t -> (Δl (m,) [m], d/dt Δl [m/s])


#: |position| [m] beyond which the elastic integration is taken to have diverged
DIVERGED_M = 1e4


def _rotation(x: float, y: float, z: float) -> Array:
    """R = Rz·Ry·Rx (scalar fast path of models.rotation.euler_xyz_to_matrix)."""
    cx, sx, cy, sy, cz, sz = (
        math.cos(x),
        math.sin(x),
        math.cos(y),
        math.sin(y),
        math.cos(z),
        math.sin(z),
    )
    return np.array(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


def _omega_to_euler_rates(y: float, z: float, w: Array) -> Array:
    """φ̇ = E(φ)⁻¹ ω for E = [[cz cy, −sz, 0], [sz cy, cz, 0], [−sy, 0, 1]]."""
    cy, sy, cz, sz = math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    a = cz * w[0] + sz * w[1]  # = cy φ̇x
    fx = a / cy
    fy = -sz * w[0] + cz * w[1]
    fz = w[2] + sy * fx
    return np.array([fx, fy, fz])


def first_mode(
    robot: Robot,
    pose: Array,
    tensions: Array,
    model: GeometricModel,
    mass: float | None,
    lengths0: Array,
    stiffness: Array | None = None,
) -> float:
    """ω₁ [rad/s] of the locked robot at ``pose`` with ``tensions``.

    stiffness (m,) [N/m]: the axial stiffness of each cable line (default E S / lengths0);
    K = W diag(k) Wᵀ + K_a (geometric stiffness of models.stiffness, when available).
    """
    geom = cable_geometry(robot, pose, model)
    W = wrench_from_geometry(geom)
    k = robot.stiffness_coefficients / lengths0 if stiffness is None else stiffness
    K = W @ np.diag(k) @ W.T
    with contextlib.suppress(Exception):  # fall back to the elastic part only
        K = K + np.asarray(stiffness_matrix(robot, pose, tensions, model=model).K_a)
    M = spatial_inertia(robot, pose, mass)
    ev = np.linalg.eigvals(np.linalg.solve(M, 0.5 * (K + K.T)))
    ev = np.real(ev)
    ev = ev[ev > 0]
    return float(np.sqrt(ev.min())) if ev.size else float("nan")


_RK4_LIMIT = 2.5  # ω_max · step below RK4's stability bound (≈ 2.78 on the imaginary axis)


def check_resolvable(
    robot: Robot,
    pose: Array,
    model: GeometricModel,
    mass: float | None,
    stiffness: Array,
    step: float,
) -> None:
    """Raise InvalidInputError unless the elastic model can be integrated with ``step`` [s]:
    the spatial inertia must be positive definite (a rigid body with mass and inertia) and the
    fastest locked mode ω_max of K x = ω² 𝕀_p x (K = W diag(k) Wᵀ) must satisfy
    ω_max · step ≤ 2.5 (explicit RK4). A subnormal or tiny mass fails here with the reason,
    instead of a singular solve or a diverging integration."""
    if robot.dof != 6:
        raise UnsupportedError(
            "the elasto-dynamic stop model needs a rigid 6-DoF platform "
            f"(this robot has dof {robot.dof})",
            field="robot",
        )
    M = np.asarray(spatial_inertia(robot, pose, mass), dtype=float)
    mass_value = float(robot.platform.mass if mass is None else mass)
    try:
        if not np.all(np.isfinite(M)):
            raise np.linalg.LinAlgError("non-finite inertia")
        C = np.linalg.cholesky(0.5 * (M + M.T))
        W = wrench_from_geometry(cable_geometry(robot, pose, model))
        K = W @ np.diag(stiffness) @ W.T
        Ci = np.linalg.inv(C)
        ev = np.linalg.eigvalsh(Ci @ (0.5 * (K + K.T)) @ Ci.T)
    except np.linalg.LinAlgError:
        raise InvalidInputError(
            f"mass {mass_value:g} kg: the platform's spatial inertia is "
            "singular, the elastic model cannot be integrated",
            field="mass",
        ) from None
    w_max = math.sqrt(max(float(ev.max()), 0.0)) if np.all(np.isfinite(ev)) else math.inf
    if not w_max * step <= _RK4_LIMIT:
        raise InvalidInputError(
            f"mass {mass_value:g} kg: the fastest elastic mode ({w_max / (2 * math.pi):.3g} Hz) "
            f"is too fast for the elastic model's {step * 1e3:g} ms step (a platform this "
            "light cannot be predicted by it)",
            field="mass",
        )


def per_cable(
    value: float | npt.ArrayLike | None,
    m: int,
    name: str,
    default: Array,
    *,
    allow_inf: bool = False,
    positive: bool = False,
) -> Array:
    """Scalar or (m,) parameter -> (m,) float array (``default`` when None); validated."""
    if value is None:
        return np.asarray(default, dtype=float)
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=float), (m,)).astype(float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"expected a scalar or shape ({m},): {exc}", field=name) from exc
    if np.any(np.isnan(arr)) or (not allow_inf and not np.all(np.isfinite(arr))):
        raise InvalidInputError("must be finite" + (" or inf" if allow_inf else ""), field=name)
    if np.any(arr <= 0) if positive else np.any(arr < 0):
        raise InvalidInputError("must be > 0" if positive else "must be >= 0", field=name)
    return arr


def simulate(
    robot: Robot,
    pose: Array,
    twist: Array,
    initial_tensions: Array,
    *,
    duration: float = 0.5,
    step: float = 5e-4,
    model: GeometricModel = "I",
    mass: float | None = None,
    external: Array | None = None,
    damping_ratio: float = 0.03,
    command: LengthCommand | None = None,
    drive_stiffness: float | npt.ArrayLike | None = None,
    dead_lengths: float | npt.ArrayLike | None = None,
    sensor_time_constant: float = 0.0,
) -> ElasticResponse:
    """Integrate the platform on elastic cables from (pose, twist) for ``duration`` [s].

    initial_tensions (m,) [N]: the tensions at t = 0 (they fix the unstretched lengths).
    command: t -> (change of geometric cable length l(X_d(t)) − l(X_d(0)) (m,) [m], its rate
    [m/s]) the winches impose (None = motors locked: immediate stop). Locking the winches of
    moving cables makes the damping term jump at t = 0⁺ (elongation rate 0 -> L̇).
    drive_stiffness: scalar or (m,) [N/m], equivalent linear stiffness k_d at the cable of the
        drive train behind the cable (winch drum, gearbox and brake torsion, k_θ / r_w² referred
        to the drum, plus frame/pulley compliance), in series with the cable:
        1/k_i = l0_i / (E S)_i + 1/k_d,i. None or inf = rigid drive (the default).
    dead_lengths: scalar or (m,) [m] cable length between the winch and the exit pulley (adds
        to the elastic length, not to the geometry); None = ``robot.dead_lengths``.
    sensor_time_constant [s]: first-order low-pass applied to the tensions to give what a
        force sensor of that bandwidth reports (ElasticResponse.sensor_*; 0 = ideal).
    Returns an ElasticResponse sampled every ``step``.
    """
    if not (math.isfinite(sensor_time_constant) and sensor_time_constant >= 0):
        raise InvalidInputError("must be finite and >= 0", field="sensor_time_constant")
    ES = robot.stiffness_coefficients
    m_rob = robot.m
    dead = per_cable(dead_lengths, m_rob, "dead_lengths", robot.dead_lengths)
    kd = per_cable(
        drive_stiffness,
        m_rob,
        "drive_stiffness",
        np.full(m_rob, np.inf),
        allow_inf=True,
        positive=True,
    )
    cd = 1.0 / kd  # drive compliance [m/N] (0 = rigid)
    t0 = np.asarray(initial_tensions, dtype=float)
    geom0 = cable_geometry(robot, pose, model)
    L0 = geom0.lengths + dead
    # L0 = l0 (1 + t0 / ES) + t0 / k_d: unstretched cable + cable stretch + drive deflection
    l0 = (L0 - t0 * cd) / (1.0 + t0 / ES)
    k_line0 = 1.0 / (l0 / ES + cd)
    check_resolvable(robot, pose, model, mass, k_line0, step)
    w1 = first_mode(robot, pose, t0, model, mass, l0, k_line0)
    beta = 2.0 * damping_ratio / w1 if np.isfinite(w1) and w1 > 0 else 0.0
    mass_value = float(robot.platform.mass if mass is None else mass)
    w_ext = np.zeros(6) if external is None else np.asarray(external, dtype=float)
    lean = model == "I" and bool(np.allclose(robot.platform.com, 0.0)) and robot.dof == 6
    A_pts, b_pts = robot.exit_points, robot.anchor_points
    I_G = np.asarray(robot.platform.inertia, dtype=float) * (mass_value / robot.platform.mass)
    gravity_force = np.array([0.0, 0.0, -mass_value * GRAVITY])

    def tensions_at(y: Array, time: float) -> tuple[Array, Array, Array]:
        X, v = y[:6], y[6:]
        if lean:
            R = _rotation(X[3], X[4], X[5])
            rb = b_pts @ R.T
            vec = A_pts - X[:3] - rb
            length = np.sqrt((vec * vec).sum(axis=1))
            u = vec / length[:, None]
            W = np.empty((6, m_rob))
            W[:3] = u.T
            W[3] = rb[:, 1] * u[:, 2] - rb[:, 2] * u[:, 1]
            W[4] = rb[:, 2] * u[:, 0] - rb[:, 0] * u[:, 2]
            W[5] = rb[:, 0] * u[:, 1] - rb[:, 1] * u[:, 0]
        else:
            R = _rotation(X[3], X[4], X[5])
            geom = cable_geometry(robot, X, model)
            W = wrench_from_geometry(geom)
            length = geom.lengths
        Ldot = -(W.T @ v)
        if command is None:
            rest = l0
        else:
            delta, rate = command(time)
            rest = l0 + delta
            Ldot = Ldot - rate  # damping acts on the elongation rate
        k = 1.0 / (rest / ES + cd)  # cable in series with the drive train
        t = k * (length + dead - rest) + beta * k * Ldot
        return np.maximum(t, 0.0), W, R

    def rhs(y: Array, time: float) -> Array:
        X, v = y[:6], y[6:]
        t, W, R = tensions_at(y, time)
        if lean:
            I_P = R @ I_G @ R.T
            w = v[3:]
            force = W[:3] @ t + gravity_force + w_ext[:3]
            h = I_P @ w
            gyro = np.array(
                [w[1] * h[2] - w[2] * h[1], w[2] * h[0] - w[0] * h[2], w[0] * h[1] - w[1] * h[0]]
            )
            moment = W[3:] @ t + w_ext[3:] - gyro
            vdot = np.concatenate([force / mass_value, np.linalg.solve(I_P, moment)])
        else:
            M = spatial_inertia(robot, X, mass)
            rhs_w = (
                W @ t + gravity_wrench(robot, X, mass) + w_ext - coriolis_wrench(robot, X, v, mass)
            )
            vdot = np.linalg.solve(M, rhs_w)
        phid = _omega_to_euler_rates(X[4], X[5], v[3:])
        return np.concatenate([v[:3], phid, vdot])

    n = int(np.ceil(duration / step))
    y = np.concatenate([pose, twist]).astype(float)
    Y = np.empty((n + 1, 12))
    T = np.empty((n + 1, m_rob))
    Y[0] = y
    T[0] = tensions_at(y, 0.0)[0]
    h = step
    tk = 0.0
    # a state the model cannot carry (e.g. an angular acceleration of 1e5 rad/s²) makes the
    # integration overflow: that is an answer about the state, not a number to report
    try:
        with np.errstate(over="raise", invalid="raise"):
            for k in range(n):
                tk = k * h
                k1 = rhs(y, tk)
                k2 = rhs(y + 0.5 * h * k1, tk + 0.5 * h)
                k3 = rhs(y + 0.5 * h * k2, tk + 0.5 * h)
                k4 = rhs(y + h * k3, tk + h)
                y = y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
                if not (np.all(np.isfinite(y)) and np.abs(y[:3]).max() <= DIVERGED_M):
                    raise FloatingPointError
                Y[k + 1] = y
                T[k + 1] = tensions_at(y, tk + h)[0]
    except (FloatingPointError, np.linalg.LinAlgError):
        raise InvalidInputError(
            f"the elastic simulation diverges from this state (by t = {tk:.3g} s): the "
            "platform leaves any physical range, so no stop can be simulated",
            field="state",
        ) from None
    time = np.arange(n + 1, dtype=float) * h
    return _summarise(time, Y, T, t0, twist, damping_ratio, w1, k_line0, sensor_time_constant)


def _summarise(
    time: Array,
    Y: Array,
    T: Array,
    t0: Array,
    twist0: Array,
    zeta: float,
    w1: float,
    k_line: Array,
    tau: float = 0.0,
) -> ElasticResponse:
    v0 = twist0[:3]
    speed = float(np.linalg.norm(v0))
    disp = Y[:, :3] - Y[0, :3]
    if speed > 1e-12:
        d = v0 / speed
        along = disp @ d
        vel_along = Y[:, 6:9] @ d
        rev = np.nonzero(vel_along <= 0.0)[0]
        k = int(rev[0]) if rev.size else len(time) - 1
        stop_time = float(time[k])
        stop_distance = float(along[: k + 1].max())
    else:
        stop_time, stop_distance = 0.0, 0.0
    peak = T.max(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inc = np.where(t0 > 0, (peak - t0) / t0, np.inf)
    if tau > 0 and len(time) > 1:
        # discretisation of τ ẏ + y = t (ZOH), the sensor reading t0 before the request
        alpha = 1.0 - math.exp(-(time[1] - time[0]) / tau)
        S, _ = lfilter([alpha], [1.0, alpha - 1.0], T, axis=0, zi=((1.0 - alpha) * t0[None, :]))
    else:
        S = T
    with np.errstate(divide="ignore", invalid="ignore"):
        s_inc = np.where(t0 > 0, (S.max(axis=0) - t0) / t0, np.inf)
    return ElasticResponse(
        time=time,
        pose=Y[:, :6],
        twist=Y[:, 6:],
        tensions=T,
        stop_time=stop_time,
        stop_distance=stop_distance,
        max_displacement=float(np.linalg.norm(disp, axis=1).max()),
        initial_tensions=t0,
        peak_tensions=peak,
        peak_increase=float(inc.max()),
        slack=bool(np.any(T[1:] <= 0.0)),
        damping_ratio=zeta,
        first_mode_frequency=float(w1 / (2 * np.pi)),
        line_stiffness=k_line,
        sensor_tensions=S,
        sensor_peak_increase=float(s_inc.max()),
        sensor_time_constant=tau,
    )


STOP_MODELS: dict[str, StopModel] = {
    "neutral": StopModel(
        description="physically neutral defaults: rigid drives, the robot's dead lengths, "
        "brakes locked at the request, 3 % structural damping, ideal sensors"
    ),
    # Fit to the thesis' immediate stop (§5.3.2: ROMP MPNC 266 kg at 0.4 m/s along −y:
    # ≈ 7 mm of travel, tension peaks up to +66 %). See docs/trajectory.md for the sweep.
    "romp_thesis_fit": StopModel(
        name="romp_thesis_fit",
        damping_ratio=0.03,
        drive_stiffness=4.0e5,
        dead_lengths=None,
        brake_time=0.0,
        brake_profile="torque_ramp",
        sensor_time_constant=0.05,
        description="fitted, not measured: drive train 4e5 N/m at each cable in series with "
        "the cable (line ≈ 1.24e5 N/m, first mode 3.4 Hz), brakes locked at "
        "once, force-sensor bandwidth τ = 50 ms (≈ 3.2 Hz). Reproduces 8.3 mm "
        "of travel and a *measured* (sensor) peak of +67 %; the true cable peak "
        "is +133 %: no rigid-platform model stops 0.4 m/s within 10 mm below "
        "≈ +98 % (constant 8–11 m/s² deceleration), so the thesis' +66 % is "
        "read as a band-limited measurement.",
    ),
}


def stop_model(name: str) -> StopModel:
    """A shipped StopModel parameter set by name ("neutral", "romp_thesis_fit")."""
    try:
        return STOP_MODELS[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown stop model '{name}', expected one of {sorted(STOP_MODELS)}",
            field="stop_model",
        ) from None


def resolve_stop_model(
    base: str | StopModel | None = None,
    *,
    damping_ratio: float | None = None,
    brake_time: float | None = None,
    brake_profile: str | None = None,
    drive_stiffness: float | npt.ArrayLike | None = None,
    dead_lengths: float | npt.ArrayLike | None = None,
    sensor_time_constant: float | None = None,
) -> StopModel:
    """``base`` (name or StopModel; None = "neutral") with the given fields overridden;
    validated (InvalidInputError with field)."""
    sm = stop_model(base) if isinstance(base, str) else (base or STOP_MODELS["neutral"])
    if not isinstance(sm, StopModel):
        raise InvalidInputError("expected a StopModel or a name", field="stop_model")
    zeta = sm.damping_ratio if damping_ratio is None else float(damping_ratio)
    if not (math.isfinite(zeta) and zeta >= 0):
        raise InvalidInputError("must be finite and >= 0", field="damping_ratio")
    tb = sm.brake_time if brake_time is None else float(brake_time)
    if not (math.isfinite(tb) and tb >= 0):
        raise InvalidInputError("must be finite and >= 0", field="brake_time")
    prof = sm.brake_profile if brake_profile is None else brake_profile
    if prof not in ("torque_ramp", "constant"):
        raise InvalidInputError(
            f"unknown brake profile '{prof}', expected 'torque_ramp' or 'constant'",
            field="brake_profile",
        )
    kd_arr = np.asarray(
        sm.drive_stiffness if drive_stiffness is None else drive_stiffness, dtype=float
    )
    kd = float(kd_arr) if kd_arr.ndim == 0 else tuple(float(x) for x in kd_arr.ravel())
    dead_in = sm.dead_lengths if dead_lengths is None else dead_lengths
    dead: float | tuple[float, ...] | None = None
    if dead_in is not None:
        d_arr = np.asarray(dead_in, dtype=float)
        dead = float(d_arr) if d_arr.ndim == 0 else tuple(float(x) for x in d_arr.ravel())
    tau = sm.sensor_time_constant if sensor_time_constant is None else float(sensor_time_constant)
    if not (math.isfinite(tau) and tau >= 0):
        raise InvalidInputError("must be finite and >= 0", field="sensor_time_constant")
    return StopModel(sm.name, zeta, kd, dead, tb, prof, tau, sm.description)
