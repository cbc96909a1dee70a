"""Emergency stops from the current state (thesis ch. 5, §5.2–5.3; SPEC §6.3).

Strategies (``plan_emergency_stop``):
- "time_optimal": ruckig velocity interface, target velocity 0 and acceleration 0, per-axis
  max_jerk / max_acceleration (linear axes; the Euler-rate axes get the angular limits),
  ``Synchronization.Phase`` so a straight-line motion stops along its line. From 0.4 m/s with
  10 m/s³ and 10 m/s² the deceleration peaks at √(v j) = 2 m/s² (the acceleration limit is not
  reached): 0.4 s and 80 mm.
- "window": the same with ruckig ``minimum_duration = window`` (the thesis' 500 ms soft stop:
  jerk phases of 0.1 s around a 1 m/s² plateau, 100 mm). A window shorter than the time-optimal
  stop gives the time-optimal stop (``message`` says so).
- "immediate": motors locked (brakes) — no trajectory; the elasto-dynamic model
  (``elastodynamic``) predicts the travel and the transient tension peak.
- "shortest_feasible": the fastest controlled stop whose whole profile stays wrench-feasible
  (tension distribution of the rigid dynamic wrench at every sample): bisection on a factor
  λ ∈ (0, 1] scaling both max_jerk and max_acceleration (λ = 1 first). Feasibility is assumed to
  improve as the stop gets softer (true while the stop stays in the workspace); if even λ = λ_min
  is infeasible the status is NO_FEASIBLE_STOP.
For fully constrained robots a holding tension set is computed at the stop pose: the minimal
tensions keeping the static equilibrium (LP min Σ t s.t. W t = −w_g, t_min ≤ t ≤ t_max).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from ruckig import ControlInterface, Synchronization

from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError
from models.kinematics import cable_geometry, wrench_from_geometry, wrench_matrix
from models.robot import Robot
from solvers.trajectory import _ruckig
from solvers.trajectory._euler import body_to_euler_rates
from solvers.trajectory._physics import distribute_batch, hold_tensions
from solvers.trajectory.elastodynamic import simulate
from solvers.trajectory.point_to_point import as_state
from solvers.trajectory.sampling import sample, sample_times
from solvers.trajectory.types import (
    Array,
    ElasticResponse,
    FeasibilityStatus,
    HoldTensions,
    MotionState,
    SampleStatus,
    StopPlan,
    StopStatus,
    StopStrategy,
    Trajectory,
    TrajectoryStatus,
)

_BIG_VELOCITY = 1e3  # velocity limits are irrelevant for the velocity interface


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise InvalidInputError("must be finite and > 0", field=name)
    return v


def plan_controlled_stop(
    state: MotionState,
    max_jerk: float,
    max_acceleration: float,
    *,
    window: float | None = None,
    max_angular_jerk: float | None = None,
    max_angular_acceleration: float | None = None,
) -> Trajectory:
    """ruckig velocity-interface stop to v = 0, a = 0 (kind "stop"); no feasibility scan."""
    Xd, Xdd = body_to_euler_rates(state.pose, state.twist, state.acceleration)
    aj = max_jerk if max_angular_jerk is None else max_angular_jerk
    aa = max_acceleration if max_angular_acceleration is None else max_angular_acceleration
    jerk = np.array([max_jerk] * 3 + [aj] * 3)
    acc = np.array([max_acceleration] * 3 + [aa] * 3)
    inp = _ruckig.make_input(
        state.pose, Xd, Xdd, np.full(6, _BIG_VELOCITY), acc, jerk,
        interface=ControlInterface.Velocity, synchronization=Synchronization.Phase,
        minimum_duration=window)
    status, profile, duration = _ruckig.calculate(inp)
    if profile is None:
        from solvers.trajectory.point_to_point import failed_trajectory
        return failed_trajectory(status, "stop", state.pose, None)
    return Trajectory(status, "stop", duration, profile, None)


def _stop_metrics(traj: Trajectory) -> tuple[float, Array, float]:
    """(stop distance ‖p(T) − p(0)‖ [m], stop pose (6,), peak ‖p̈‖ [m/s²])."""
    prof = traj.profile
    # p̈ is piecewise linear: its norm peaks at a breakpoint of one of the linear axes
    S = prof.starts[:3]
    if S.shape[1] > 0 and np.array_equal(S, np.broadcast_to(S[:1], S.shape)):
        A = prof.a[:3].T  # common breakpoints: accelerations at the segment starts
    else:
        _, _, A, _ = prof.evaluate(S.ravel())
    final = prof.p[:, -1].copy()  # the hold segment starts at the final state
    peak = float(np.sqrt((A[:, :3] ** 2).sum(axis=1).max()))
    return float(np.sqrt(((final[:3] - prof.p[:3, 0]) ** 2).sum())), final, peak


def _hold(robot: Robot, pose: Array, model: str, mass: float | None) -> HoldTensions | None:
    if robot.kind != "fully_constrained":
        return None
    W = wrench_matrix(robot, pose, model)  # type: ignore[arg-type]
    b = dynamic_wrench(robot, pose, mass=mass)
    return hold_tensions(W, b, robot.t_min, robot.t_max)


def initial_tensions(robot: Robot, state: MotionState, model: str, mass: float | None) -> Array:
    """Tension distribution of the rigid dynamic wrench at the state (m,) [N] (NaN if none)."""
    geom = cable_geometry(robot, state.pose, model)  # type: ignore[arg-type]
    W = wrench_from_geometry(geom)[None]
    b = dynamic_wrench(robot, state.pose, state.twist, state.acceleration, mass=mass)[None]
    t, status, _, _ = distribute_batch(robot, W, b)
    if status[0] != SampleStatus.FEASIBLE:
        from solvers.trajectory._physics import particular_and_null
        return particular_and_null(W, b)[0][0]
    return t[0]


def _brake_command(robot: Robot, state: MotionState, brake_time: float
                   ) -> Callable[[float], tuple[Array, Array]] | None:
    """Winches decelerating uniformly from l̇(0) = −Wᵀ v0 to rest in ``brake_time``."""
    if brake_time <= 0.0:
        return None
    rate0 = -(wrench_matrix(robot, state.pose, "I").T @ state.twist)

    def command(t: float) -> tuple[Array, Array]:
        tc = min(t, brake_time)
        return rate0 * (tc - tc * tc / (2 * brake_time)), rate0 * (1.0 - tc / brake_time)

    return command


def _length_command(robot: Robot, traj: Trajectory, model: str, step: float
                    ) -> Callable[[float], tuple[Array, Array]]:
    """Winch command for the elastic model: (l(X_d(t)) − l(X_d(0)), l̇(X_d(t))), interpolated."""
    h = step / 2.0
    times = sample_times(traj.duration, h)
    L = cable_geometry(robot, traj.pose(times), model).lengths  # type: ignore[arg-type]
    L = L - L[0]
    zero = np.zeros(L.shape[1])

    def command(t: float) -> tuple[Array, Array]:
        if t >= times[-1]:
            return L[-1], zero
        k = t / h
        i = min(int(k), len(L) - 2)
        f = k - i
        return L[i] * (1 - f) + L[i + 1] * f, (L[i + 1] - L[i]) / (times[i + 1] - times[i])

    return command


def plan_emergency_stop(
    robot: Robot,
    state: MotionState | npt.ArrayLike,
    strategy: str | StopStrategy = "time_optimal",
    max_jerk: float = 10.0,
    max_acceleration: float = 10.0,
    window: float | None = None,
    *,
    max_angular_jerk: float | None = None,
    max_angular_acceleration: float | None = None,
    feasibility: bool = True,
    period: float = 0.002,
    model: str = "II",
    mass: float | None = None,
    elastic: bool = False,
    elastic_duration: float = 0.6,
    elastic_step: float = 5e-4,
    damping_ratio: float = 0.03,
    brake_time: float = 0.0,
    min_scale: float = 1e-3,
) -> StopPlan:
    """Plan an emergency stop from ``state`` (pose, twist [ṗ, ω], acceleration, F_b).

    Args:
        strategy: "time_optimal" | "window" | "immediate" | "shortest_feasible".
        max_jerk [m/s³], max_acceleration [m/s²]: per linear axis (the angular axes use
            max_angular_* [rad/s³, rad/s²], default the same numbers).
        window [s]: stop duration for "window" (ruckig minimum_duration).
        feasibility: sample the stop every ``period`` and check tensions (model, mass).
        elastic: also simulate the controlled stop on elastic cables (always for "immediate").
        damping_ratio: structural damping of the first elastic mode (elastic model).
        brake_time [s]: "immediate" only: the winches decelerate uniformly from their current
            speed to rest in this time (0 = locked at once, the default).
    Returns: StopPlan (status, stop time, distance, pose, peak deceleration, trajectory, ...).
    """
    try:
        strat = StopStrategy(strategy)
    except ValueError as exc:
        raise InvalidInputError(f"unknown strategy '{strategy}', expected one of "
                                f"{[s.value for s in StopStrategy]}", field="strategy") from exc
    st = as_state(state, "state")
    max_jerk = _positive(max_jerk, "max_jerk")
    max_acceleration = _positive(max_acceleration, "max_acceleration")
    if max_angular_jerk is not None:
        _positive(max_angular_jerk, "max_angular_jerk")
    if max_angular_acceleration is not None:
        _positive(max_angular_acceleration, "max_angular_acceleration")
    if strat is StopStrategy.WINDOW:
        if window is None:
            raise InvalidInputError("required for strategy 'window'", field="window")
        window = _positive(window, "window")
    elif window is not None:
        window = _positive(window, "window")
    if model not in ("I", "II"):
        raise InvalidInputError(f"unknown geometric model '{model}'", field="model")

    if not (np.isfinite(brake_time) and brake_time >= 0):
        raise InvalidInputError("must be finite and >= 0", field="brake_time")
    if strat is StopStrategy.IMMEDIATE:
        t0 = initial_tensions(robot, st, "I", mass)
        resp = simulate(robot, st.pose, st.twist, t0, duration=elastic_duration,
                        step=elastic_step, model="I", mass=mass, damping_ratio=damping_ratio,
                        command=_brake_command(robot, st, brake_time))
        stop_pose = st.pose.copy()
        stop_pose[:3] += resp.pose[-1, :3] - st.pose[:3]
        ok = bool(np.all(resp.tensions <= robot.t_max) and np.all(resp.tensions >= robot.t_min))
        acc = np.gradient(resp.twist[:, :3], resp.time, axis=0)
        return StopPlan(
            strategy=strat, status=StopStatus.FEASIBLE if ok else StopStatus.INFEASIBLE,
            stop_time=resp.stop_time, stop_distance=resp.stop_distance,
            stop_pose=resp.pose[-1].copy(),
            peak_deceleration=float(np.linalg.norm(acc, axis=1).max()),
            max_jerk=float("inf"), max_acceleration=float("inf"), trajectory=None, sampled=None,
            elastic=resp, hold=_hold(robot, resp.pose[-1], model, mass),
            message="motors locked at t = 0; elasto-dynamic prediction (model I cables)")

    kw = dict(window=window if strat is StopStrategy.WINDOW else None,
              max_angular_jerk=max_angular_jerk,
              max_angular_acceleration=max_angular_acceleration)

    def attempt(scale: float) -> tuple[Trajectory, object]:
        traj = plan_controlled_stop(st, max_jerk * scale, max_acceleration * scale, **kw)  # type: ignore[arg-type]
        if not traj.ok or not (feasibility or strat is StopStrategy.SHORTEST_FEASIBLE):
            return traj, None
        return traj, sample(robot, traj, period=period, model=model, feasibility=True,
                            mass=mass)

    scale = 1.0
    traj, sampled = attempt(1.0)
    message = ""
    if strat is StopStrategy.SHORTEST_FEASIBLE and traj.ok:
        assert sampled is not None
        if sampled.feasibility is not FeasibilityStatus.FEASIBLE:  # type: ignore[attr-defined]
            lo_t, lo_s = attempt(min_scale)
            if lo_s.feasibility is not FeasibilityStatus.FEASIBLE:  # type: ignore[attr-defined]
                traj, sampled, scale = lo_t, lo_s, min_scale
                message = f"even the softest stop (scale {min_scale}) is infeasible"
            else:
                lo, hi = min_scale, 1.0  # lo feasible, hi infeasible
                best = (lo_t, lo_s)
                for _ in range(14):
                    mid = np.sqrt(lo * hi)
                    tr, sp = attempt(mid)
                    if tr.ok and sp.feasibility is FeasibilityStatus.FEASIBLE:  # type: ignore[attr-defined]
                        lo, best = mid, (tr, sp)
                    else:
                        hi = mid
                    if hi / lo < 1.01:
                        break
                traj, sampled = best
                scale = lo
    if not traj.ok:
        return StopPlan(strat, StopStatus.PLANNING_FAILED, 0.0, 0.0, st.pose.copy(), 0.0,
                        max_jerk, max_acceleration, traj, None, None, None,
                        message=f"ruckig: {traj.status.value}")
    if strat is StopStrategy.WINDOW and window is not None and traj.duration > window + 1e-9:
        message = (f"window {window} s shorter than the time-optimal stop "
                   f"{traj.duration:.4f} s: time-optimal stop returned")
    dist, stop_pose, peak = _stop_metrics(traj)
    if sampled is None:
        status = StopStatus.NOT_CHECKED
    elif sampled.feasibility is FeasibilityStatus.FEASIBLE:  # type: ignore[attr-defined]
        status = StopStatus.FEASIBLE
    elif message.startswith("even"):
        status = StopStatus.NO_FEASIBLE_STOP
    else:
        status = StopStatus.INFEASIBLE
    soft: ElasticResponse | None = None
    if elastic:
        t0 = initial_tensions(robot, st, "I", mass)
        soft = simulate(robot, st.pose, st.twist, t0, duration=max(elastic_duration,
                        traj.duration + 0.1), step=elastic_step, model="I", mass=mass,
                        damping_ratio=damping_ratio,
                        command=_length_command(robot, traj, "I", elastic_step))
    return StopPlan(
        strategy=strat, status=status, stop_time=traj.duration, stop_distance=dist,
        stop_pose=stop_pose, peak_deceleration=peak, max_jerk=max_jerk * scale,
        max_acceleration=max_acceleration * scale, trajectory=traj,
        sampled=sampled,  # type: ignore[arg-type]
        elastic=soft, hold=_hold(robot, stop_pose, model, mass), scale=scale, message=message)


__all__ = ["initial_tensions", "plan_controlled_stop", "plan_emergency_stop"]

_ = TrajectoryStatus  # re-exported name used in docs
