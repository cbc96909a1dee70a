"""Emergency stops from the current state (thesis ch. 5, §5.2–5.3; design §6.3).

Strategies (``plan_emergency_stop``):
- "time_optimal": ruckig velocity interface, target velocity 0 and acceleration 0, per-axis
  max_jerk / max_acceleration (linear axes; the Euler-rate axes get the angular limits),
  ``Synchronization.Phase`` so a straight-line motion stops along its line. From 0.4 m/s with
  10 m/s³ and 10 m/s² the deceleration peaks at √(v j) = 2 m/s² (the acceleration limit is not
  reached): 0.4 s and 80 mm.
- "window": the same with ruckig ``minimum_duration = window`` (the thesis' 500 ms soft stop:
  jerk phases of 0.1 s around a 1 m/s² plateau, 100 mm). A window shorter than the time-optimal
  stop gives the time-optimal stop with status WINDOW_NOT_MET (INFEASIBLE if its tensions
  also fail), ``window_met`` False and a violation naming it — never plain FEASIBLE.
- "immediate": motors locked (brakes) — no trajectory; the elasto-dynamic model
  (``elastodynamic``) predicts the travel and the transient tension peak, optionally with a
  series drive-train compliance, a brake engagement time (torque ramp: the winch deceleration
  rises linearly and the winch is at rest at brake_time), dead lengths and a force-sensor
  bandwidth (``stop_model="romp_thesis_fit"`` bundles the documented fit).
Controlled stops are fast (≈ 30 µs without the scan): cached per-thread ruckig objects and
InputParameters, a CompactPiecewiseJerk profile (lazy numpy arrays) and list-based metrics.
- "shortest_feasible": the fastest controlled stop of the two-parameter family
  (λ_j, λ_a) ↦ stop(λ_j·max_jerk, λ_a·max_acceleration), λ_j, λ_a ∈ [min_scale, 1] (jerk and
  acceleration limits chosen independently), that stays in the frame box (exact position
  extrema) and wrench-feasible (tension distribution of the rigid dynamic wrench at the control
  samples, every phase boundary and a ≤ 0.5 ms grid — everywhere for stops up to 10 s, near
  zero margin beyond — see ``checks``). Feasibility is not monotone in either scale (near the
  workspace border soft stops run out of the feasible set, hard ones exceed the bounds): the
  scan_points × scan_points log-spaced grid is planned (ruckig only, microseconds each), sorted
  by stop time and checked in that order until the first feasible stop; the transitions to its
  shorter infeasible grid neighbours are then bisected along each axis. None feasible:
  NO_FEASIBLE_STOP with the least-infeasible plan inside the frame box and its ``violations``.
  (Scaling both limits together, the earlier family, missed stops with full jerk and a lower
  acceleration: 82.5 ms instead of ≤ 52 ms mid-workspace.)
- "optimal": the stop as an optimal control problem (:mod:`solvers.trajectory.optimal_stop`:
  CasADi/IPOPT, piecewise-constant jerk, the caller's limits, the frame box and tension
  feasibility as constraints with tensions as decision variables), warm-started from the
  "shortest_feasible" stop, verified by the same dense check, and returned only when verified
  and better than that stop (else the best verified stop, ``message`` says why); objective
  ``stop_objective`` "distance" (default), "time" or "weighted" (``time_weight``).
For fully constrained robots a holding tension set is computed at the stop pose: the minimal
tensions keeping the static equilibrium (LP min Σ t s.t. W t = −w_g, t_min ≤ t ≤ t_max).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from ruckig import ControlInterface, InputParameter, Synchronization

from models import argcheck
from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import (
    GeometricModel,
    cable_geometry,
    check_planar_state,
    wrench_from_geometry,
    wrench_matrix,
)
from models.robot import Robot
from solvers.trajectory.point_to_point import failed_trajectory

if TYPE_CHECKING:
    from solvers.interference.motion import MotionClearance
from solvers.trajectory import _ruckig
from solvers.trajectory._euler import body_to_euler_rates
from solvers.trajectory._physics import distribute_batch, hold_tensions, least_norm
from solvers.trajectory.checks import profile_extrema, sample_times
from solvers.trajectory.elastodynamic import LengthCommand, resolve_stop_model, simulate
from solvers.trajectory.optimal_stop import (
    TIME_EPSILON,
    OptimalStopReport,
    kinematic_ok,
    solve_stop_ocp,
)
from solvers.trajectory.point_to_point import as_state
from solvers.trajectory.sampling import sample
from solvers.trajectory.types import (
    Array,
    CompactPiecewiseJerk,
    ElasticResponse,
    FeasibilityStatus,
    HoldTensions,
    MotionState,
    SampledTrajectory,
    SampleStatus,
    StopModel,
    StopPlan,
    StopStatus,
    StopStrategy,
    Trajectory,
    TrajectoryStatus,
)

_BIG_VELOCITY = 1e3  # velocity limits are irrelevant for the velocity interface
MAX_MASS = 1e9  # [kg] larger loads overflow the dynamics (no cable robot comes near)
_FULL_CHECK_DURATION = 10.0  # [s] stops up to this long get the 0.5 ms grid everywhere


def _positive(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise InvalidInputError("must be finite and > 0", field=name)
    return v


def _stop_input(
    jerk: float, acc: float, ajerk: float, aacc: float, window: float | None
) -> InputParameter:
    """A cached velocity-interface InputParameter (6 dofs) with these limits."""

    def build() -> InputParameter:
        return _ruckig.make_input(
            np.zeros(6),
            np.zeros(6),
            np.zeros(6),
            np.full(6, _BIG_VELOCITY),
            np.array([acc] * 3 + [aacc] * 3),
            np.array([jerk] * 3 + [ajerk] * 3),
            interface=ControlInterface.Velocity,
            synchronization=Synchronization.Phase,
            minimum_duration=window,
        )

    return _ruckig.cached_input(("stop", jerk, acc, ajerk, aacc, window), build)


def plan_controlled_stop(
    state: MotionState,
    max_jerk: float,
    max_acceleration: float,
    *,
    window: float | None = None,
    max_angular_jerk: float | None = None,
    max_angular_acceleration: float | None = None,
) -> Trajectory:
    """ruckig velocity-interface stop to v = 0, a = 0 (kind "stop"); no feasibility scan.

    Fast path (≈ 10–20 µs): the ruckig objects and the InputParameter for these limits are
    cached per thread; the returned profile is a CompactPiecewiseJerk (ruckig's phase lists;
    numpy arrays are built only when the trajectory is sampled). ``state`` is not validated
    here (plan_emergency_stop does it).
    """
    if not (
        type(state.pose) is np.ndarray
        and type(state.twist) is np.ndarray
        and type(state.acceleration) is np.ndarray
    ):
        state = as_state(state, "state")
    pose, twist, accel = state.pose, state.twist, state.acceleration
    vel, acc_now = twist.tolist(), accel.tolist()
    if any(vel[3:]) or any(acc_now[3:]):  # angular motion: ω, ω̇ -> Euler rates
        Xd, Xdd = body_to_euler_rates(pose, twist, accel)
        vel, acc_now = Xd.tolist(), Xdd.tolist()
    aj = max_jerk if max_angular_jerk is None else max_angular_jerk
    aa = max_acceleration if max_angular_acceleration is None else max_angular_acceleration
    inp = _stop_input(
        float(max_jerk),
        float(max_acceleration),
        float(aj),
        float(aa),
        None if window is None else float(window),
    )
    inp.current_position = pose.tolist()
    inp.current_velocity = vel
    inp.current_acceleration = acc_now
    status, profile, duration = _ruckig.calculate(inp)
    if profile is None:
        return failed_trajectory(status, "stop", state.pose, None)
    return Trajectory(status, "stop", duration, profile, None)


def _stop_metrics(traj: Trajectory) -> tuple[float, Array, float]:
    """(stop distance ‖p(T) − p(0)‖ [m], stop pose (6,), peak ‖p̈‖ [m/s²])."""
    prof = traj.profile
    if isinstance(prof, CompactPiecewiseJerk) and prof.common_breakpoints(range(3)):
        # p̈ is piecewise linear with common breakpoints: the norm peaks at a breakpoint
        final = prof.final_state()[0]
        ax, ay, az = (prof.breakpoint_accelerations(k) for k in range(3))
        peak2 = 0.0
        for x, y, z in zip(ax, ay, az):
            q = x * x + y * y + z * z
            if q > peak2:
                peak2 = q
        d2 = 0.0
        for k, r in enumerate(prof.phases[:3]):
            d2 += (final[k] - (r[2][0] if r[5] is None else r[5][2][0])) ** 2
        return math.sqrt(d2), np.array(final), math.sqrt(peak2)
    # p̈ is piecewise linear: its norm peaks at a breakpoint of one of the linear axes
    S = prof.starts[:3]
    if S.shape[1] > 0 and np.array_equal(S, np.broadcast_to(S[:1], S.shape)):
        A = prof.a[:3].T  # common breakpoints: accelerations at the segment starts
    else:
        _, _, A, _ = prof.evaluate(S.ravel())
    final_arr = prof.p[:, -1].copy()  # the hold segment starts at the final state
    peak = float(np.sqrt((A[:, :3] ** 2).sum(axis=1).max()))
    return float(np.sqrt(((final_arr[:3] - prof.p[:3, 0]) ** 2).sum())), final_arr, peak


def _hold(
    robot: Robot, pose: Array, model: GeometricModel, mass: float | None
) -> HoldTensions | None:
    if robot.kind != "fully_constrained":
        return None
    W = wrench_matrix(robot, pose, model)
    b = dynamic_wrench(robot, pose, mass=mass)
    return hold_tensions(W, b, robot.t_min, robot.t_max)


def initial_tensions(
    robot: Robot, state: MotionState, model: GeometricModel, mass: float | None
) -> Array:
    """Tension distribution of the rigid dynamic wrench at the state (m,) [N] (NaN if none)."""
    geom = cable_geometry(robot, state.pose, model)
    W = robot.rows_of(wrench_from_geometry(geom), axis=-2)[None]
    b = dynamic_wrench(robot, state.pose, state.twist, state.acceleration, mass=mass)[None]
    t, status, _, _ = distribute_batch(robot, W, b)
    if status[0] != SampleStatus.FEASIBLE:
        return least_norm(W, b)[0]
    return t[0]


BRAKE_PROFILES = ("torque_ramp", "constant")


def _brake_command(
    robot: Robot, state: MotionState, brake_time: float, profile: str = "torque_ramp"
) -> LengthCommand | None:
    """Winch motion while the brakes engage: from l̇(0) = −Wᵀ v0 to rest at ``brake_time``.

    "torque_ramp": the brake torque, hence the winch deceleration, rises linearly from 0 at the
    request to its maximum at ``brake_time``, when the winch is at rest:
    l̇(t) = l̇(0) (1 − (t/t_b)²), winch travel ⅔ l̇(0) t_b.
    "constant": uniform deceleration, l̇(t) = l̇(0) (1 − t/t_b), winch travel ½ l̇(0) t_b.
    Kinematic (prescribed winch motion): the cable-tension torque on the drum is not fed back.
    """
    if brake_time <= 0.0:
        return None
    rate0 = -(wrench_matrix(robot, state.pose, "I").T @ state.twist)
    tb = brake_time
    zero = np.zeros_like(rate0)
    if profile == "constant":

        def command(t: float) -> tuple[Array, Array]:
            tc = min(t, tb)
            return rate0 * (tc - tc * tc / (2 * tb)), rate0 * (1.0 - tc / tb)
    else:

        def command(t: float) -> tuple[Array, Array]:
            if t >= tb:
                return rate0 * (2.0 * tb / 3.0), zero
            return rate0 * (t - t**3 / (3 * tb * tb)), rate0 * (1.0 - (t / tb) ** 2)

    return command


def _length_command(
    robot: Robot, traj: Trajectory, model: GeometricModel, step: float
) -> LengthCommand:
    """Winch command for the elastic model: (l(X_d(t)) − l(X_d(0)), l̇(X_d(t))), interpolated."""
    h = step / 2.0
    times = sample_times(traj.duration, h)
    L = cable_geometry(robot, traj.pose(times), model).lengths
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


def _simulate_stop(
    robot: Robot,
    state: MotionState,
    mass: float | None,
    stop_model: StopModel,
    step: float,
    duration: float,
    command: LengthCommand | None,
) -> ElasticResponse:
    """The elasto-dynamic prediction of a stop (model I cables): from ``state`` with the tensions
    that hold it, for ``duration`` [s] at ``step`` [s], under the winch ``command`` (None: locked
    at once), with ``stop_model``'s damping, drive stiffness, dead lengths and sensor filter."""
    return simulate(
        robot,
        state.pose,
        state.twist,
        initial_tensions(robot, state, "I", mass),
        duration=duration,
        step=step,
        model="I",
        mass=mass,
        command=command,
        damping_ratio=stop_model.damping_ratio,
        sensor_time_constant=stop_model.sensor_time_constant,
        drive_stiffness=stop_model.drive_stiffness,
        dead_lengths=stop_model.dead_lengths,
    )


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
    model: GeometricModel = "II",
    mass: float | None = None,
    elastic: bool = False,
    elastic_duration: float = 0.6,
    elastic_step: float = 5e-4,
    damping_ratio: float | None = None,
    brake_time: float | None = None,
    min_scale: float = 1e-3,
    scan_points: int = 13,
    drive_stiffness: float | npt.ArrayLike | None = None,
    dead_lengths: float | npt.ArrayLike | None = None,
    brake_profile: str | None = None,
    stop_model: str | StopModel | None = None,
    sensor_time_constant: float | None = None,
    max_velocity: float | None = None,
    stop_objective: str = "distance",
    time_weight: float = 0.5,
    intervals: int = 40,
    interference: bool = False,
    interference_margin: float = 0.0,
) -> StopPlan:
    """Plan an emergency stop from ``state`` (pose, twist [ṗ, ω], acceleration, F_b).

    Args:
        strategy: "time_optimal" | "window" | "immediate" | "shortest_feasible" | "optimal".
        max_jerk [m/s³], max_acceleration [m/s²]: per linear axis (the angular axes use
            max_angular_* [rad/s³, rad/s²], default the same numbers).
        window [s]: stop duration for "window" (ruckig minimum_duration).
        feasibility: sample the stop every ``period`` and check tensions (model, mass).
        elastic: also simulate the controlled stop on elastic cables (always for "immediate").
        stop_model: name ("neutral", "romp_thesis_fit", see ``stop_model``) or StopModel: the
            elastic-model parameters below (damping, drive compliance, dead lengths, brake
            engagement); explicitly passed keywords override its fields. Default "neutral"
            (3 % damping, rigid drives, the robot's dead lengths, brakes locked at once).
        damping_ratio: structural damping of the first elastic mode (elastic model).
        brake_time [s]: "immediate" only: brake engagement time; the winches come to rest
            this long after the request (0 = locked at once).
        brake_profile: "torque_ramp" (brake torque rising linearly over brake_time) or
            "constant" (uniform winch deceleration).
        drive_stiffness [N/m] scalar or (m,): drive train (winch/gearbox/brake torsion + frame)
            stiffness at the cable, in series with each cable (None/inf = rigid).
        dead_lengths [m] scalar or (m,): winch-to-exit-pulley cable lengths (elastic only).
        sensor_time_constant [s]: force-sensor bandwidth for ElasticResponse.sensor_* .
        max_velocity [m/s]: "optimal" only: per-axis speed limit along the stop (None: none).
        stop_objective: "optimal" only: "distance" (‖p(T) − p(0)‖, squared, plus 0.02 T/T_ref),
            "time" (T) or "weighted" ((1 − w) d/d_ref + w T/T_ref, w = ``time_weight`` ∈ [0, 1],
            references from the ruckig warm start).
        intervals: "optimal" only: N, equal jerk intervals of the OCP (8 … 200).
        interference: also check the cables, platform and obstacles along the stop (the
            minimum clearance with a proven bound, ``solvers.interference.motion``): a stop
            whose clearance falls below ``interference_margin`` [m] is not feasible, and
            "shortest_feasible" returns the shortest stop that keeps tensions feasible and
            hits nothing (status INTERFERENCE for a single stop that hits something).
    Returns: StopPlan (status, stop time, distance, pose, peak deceleration, trajectory, ...).
    """
    try:
        strat = StopStrategy(strategy)
    except ValueError as exc:
        raise InvalidInputError(
            f"unknown strategy '{strategy}', expected one of {[s.value for s in StopStrategy]}",
            field="strategy",
        ) from exc
    st = as_state(state, "state")
    check_planar_state(robot, st.pose, st.twist, st.acceleration, "state")  # in its plane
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
    argcheck.geometric_model(model)
    if interference:
        from solvers.interference import check_margin  # noqa: PLC0415 - solvers.interference imports solvers.trajectory: a cycle at load time

        interference_margin = check_margin(interference_margin, "interference_margin")

    if brake_time is not None and not (math.isfinite(brake_time) and brake_time >= 0):
        raise InvalidInputError("must be finite and >= 0", field="brake_time")
    if mass is not None:
        mass = _positive(mass, "mass")
        if mass > MAX_MASS:
            raise InvalidInputError(f"must be ≤ {MAX_MASS:g} kg", field="mass")
    weights = (1.0, 0.0)
    if strat is StopStrategy.OPTIMAL:
        weights = _ocp_weights(stop_objective, time_weight)
        if not 8 <= int(intervals) <= 200:
            raise InvalidInputError("must be in [8, 200]", field="intervals")
        if max_velocity is not None:
            max_velocity = _positive(max_velocity, "max_velocity")
    if strat in (StopStrategy.SHORTEST_FEASIBLE, StopStrategy.OPTIMAL):
        if not (math.isfinite(min_scale) and 0.0 < min_scale <= 1.0):
            raise InvalidInputError("must be in (0, 1]", field="min_scale")
        if not 2 <= int(scan_points) <= 200:
            raise InvalidInputError("must be in [2, 200]", field="scan_points")
    if (strat is StopStrategy.IMMEDIATE or elastic) and robot.dof != 6:
        raise UnsupportedError(
            "the elasto-dynamic stop model (strategy 'immediate', elastic=true) needs a rigid "
            f"6-DoF platform; this robot is a {robot.dof}-DoF {robot.motion}",
            field="elastic" if strat is not StopStrategy.IMMEDIATE else "strategy",
        )
    if strat is StopStrategy.IMMEDIATE or elastic:
        sm = resolve_stop_model(
            stop_model,
            damping_ratio=damping_ratio,
            brake_time=brake_time,
            brake_profile=brake_profile,
            drive_stiffness=drive_stiffness,
            dead_lengths=dead_lengths,
            sensor_time_constant=sensor_time_constant,
        )
    if strat is StopStrategy.IMMEDIATE:
        resp = _simulate_stop(
            robot,
            st,
            mass,
            sm,
            elastic_step,
            elastic_duration,
            _brake_command(robot, st, sm.brake_time, sm.brake_profile),
        )
        stop_pose = st.pose.copy()
        stop_pose[:3] += resp.pose[-1, :3] - st.pose[:3]
        ok = bool(np.all(resp.tensions <= robot.t_max) and np.all(resp.tensions >= robot.t_min))
        acc = np.gradient(resp.twist[:, :3], resp.time, axis=0)
        return StopPlan(
            strategy=strat,
            status=StopStatus.FEASIBLE if ok else StopStatus.INFEASIBLE,
            stop_time=resp.stop_time,
            stop_distance=resp.stop_distance,
            stop_pose=resp.pose[-1].copy(),
            peak_deceleration=float(np.linalg.norm(acc, axis=1).max()),
            max_jerk=float("inf"),
            max_acceleration=float("inf"),
            trajectory=None,
            sampled=None,
            elastic=resp,
            hold=_hold(robot, resp.pose[-1], model, mass),
            message=(
                f"brakes engaged at t = 0 ({sm.brake_profile}, {sm.brake_time} s); "
                f"elasto-dynamic prediction (model I cables, stop model '{sm.name}')"
            ),
        )

    stop_window = window if strat is StopStrategy.WINDOW else None
    search = strat in (StopStrategy.SHORTEST_FEASIBLE, StopStrategy.OPTIMAL)

    def plan(sj: float, sa: float) -> Trajectory:
        aj = None if max_angular_jerk is None else max_angular_jerk * sj
        aa = None if max_angular_acceleration is None else max_angular_acceleration * sa
        return plan_controlled_stop(
            st,
            max_jerk * sj,
            max_acceleration * sa,
            window=stop_window,
            max_angular_jerk=aj,
            max_angular_acceleration=aa,
        )

    def attempt(sj: float, sa: float, traj: Trajectory | None = None) -> _Attempt:
        return _evaluate(
            robot,
            plan(sj, sa) if traj is None else traj,
            sj,
            check=feasibility or search,
            period=period,
            model=model,
            mass=mass,
            skip_outside=search,
            acceleration_scale=sa,
            interference_margin=interference_margin if interference else None,
        )

    message = ""
    if search:
        best, n_tried = shortest_feasible_search(plan, attempt, min_scale, scan_points)
        if not best.feasible and best.traj.ok:
            message = (
                f"no feasible stop among {n_tried} (jerk, acceleration) scales in "
                f"[{min_scale:g}, 1]²: the least-infeasible one is returned"
            )
    else:
        best = attempt(1.0, 1.0)
    report = None
    if strat is StopStrategy.OPTIMAL and best.traj.ok:
        best, report, message = _optimal(
            robot,
            st,
            best,
            max_jerk=max_jerk,
            max_acceleration=max_acceleration,
            max_velocity=max_velocity,
            model=model,
            mass=mass,
            period=period,
            weights=weights,
            intervals=int(intervals),
            search_message=message,
        )
    traj, sampled, scale = best.traj, best.sampled, best.scale
    if not traj.ok:
        return StopPlan(
            strat,
            StopStatus.PLANNING_FAILED,
            0.0,
            0.0,
            st.pose.copy(),
            0.0,
            max_jerk,
            max_acceleration,
            traj,
            None,
            None,
            None,
            message=f"ruckig: {traj.status.value}",
        )
    window_met: bool | None = None
    violations = best.violations
    if strat is StopStrategy.WINDOW and window is not None:
        window_met = traj.duration <= window + 1e-9
        if not window_met:
            message = (
                f"window {window} s shorter than the time-optimal stop "
                f"{traj.duration:.4f} s: time-optimal stop returned"
            )
            violations = (
                *violations,
                f"window {window:g} s not met: the stop takes {traj.duration:.4g} s",
            )
    dist, stop_pose, peak = _stop_metrics(traj)
    if search and not best.feasible:
        status = StopStatus.NO_FEASIBLE_STOP
    elif best.clearance is not None and not best.clearance.clear and best.tension_ok:
        status = StopStatus.INTERFERENCE
    elif not (feasibility or search):
        status = StopStatus.NOT_CHECKED
    else:
        status = StopStatus.FEASIBLE if best.feasible else StopStatus.INFEASIBLE
    if window_met is False and status in (StopStatus.FEASIBLE, StopStatus.NOT_CHECKED):
        status = StopStatus.WINDOW_NOT_MET  # never plain feasible: the request was not met
    soft: ElasticResponse | None = None
    if elastic:
        soft = _simulate_stop(
            robot,
            st,
            mass,
            sm,
            elastic_step,
            max(elastic_duration, traj.duration + 0.1),
            _length_command(robot, traj, "I", elastic_step),
        )
    return StopPlan(
        strategy=strat,
        status=status,
        stop_time=traj.duration,
        stop_distance=dist,
        stop_pose=stop_pose,
        peak_deceleration=peak,
        max_jerk=max_jerk * scale,
        max_acceleration=max_acceleration * best.acceleration_scale,
        trajectory=traj,
        sampled=sampled,
        elastic=soft,
        hold=_hold(robot, stop_pose, model, mass),
        scale=scale,
        message=message,
        violations=violations,
        window_met=window_met,
        acceleration_scale=best.acceleration_scale,
        optimal=report,
        clearance=best.clearance,
    )


STOP_OBJECTIVES = ("distance", "time", "weighted")
#: tension margin of the optimal-control stop, as a fraction of the tightest range t_max − t_min
OCP_TENSION_MARGIN = 1e-3


def _ocp_weights(objective: str, time_weight: float) -> tuple[float, float]:
    """(distance weight, time weight) of the normalised OCP objective (module doc)."""
    if objective == "distance":
        return 1.0, TIME_EPSILON
    if objective == "time":
        return 0.0, 1.0
    if objective == "weighted":
        w = float(time_weight)
        if not (math.isfinite(w) and 0.0 <= w <= 1.0):
            raise InvalidInputError("must be in [0, 1]", field="time_weight")
        return 1.0 - w, w
    raise InvalidInputError(
        f"unknown objective '{objective}', expected one of {list(STOP_OBJECTIVES)}",
        field="stop_objective",
    )


def _optimal(
    robot: Robot,
    st: MotionState,
    best: _Attempt,
    *,
    max_jerk: float,
    max_acceleration: float,
    max_velocity: float | None,
    model: GeometricModel,
    mass: float | None,
    period: float,
    weights: tuple[float, float],
    intervals: int,
    search_message: str,
) -> tuple[_Attempt, OptimalStopReport, str]:
    """The OCP stop warm-started from the best ruckig stop ``best``, verified (module doc of
    ``optimal_stop``); returns (the attempt to report, the report, the message)."""
    r_time, r_dist = best.traj.duration, _stop_metrics(best.traj)[0]
    nan = math.nan

    def report(
        status: str,
        info: dict[str, float],
        backoff: float,
        verified: bool,
        used: bool,
        o_time: float,
        o_dist: float,
    ) -> OptimalStopReport:
        return OptimalStopReport(
            status,
            info.get("solve_time", 0.0),
            info.get("build_time", 0.0),
            int(info.get("iterations", 0)),
            intervals,
            backoff,
            verified,
            used,
            r_time,
            r_dist,
            o_time,
            o_dist,
            (r_time - o_time) / r_time if r_time > 0 else nan,
            (r_dist - o_dist) / r_dist if r_dist > 0 else nan,
            info.get("objective", nan),
        )

    if any(st.twist[3:]) or any(st.acceleration[3:]):
        rep = report("not_solved", {}, 0.0, False, False, nan, nan)
        return (
            best,
            rep,
            (
                "optimal: the optimal-control stop holds the orientation; this state "
                "rotates, so the best ruckig stop is returned"
            ),
        )
    wd, wt = weights

    def cost(d: float, T: float) -> float:
        return wd * (d / max(r_dist, 1e-6)) ** 2 + wt * T / max(r_time, 1e-9)

    solve_time = build_time = 0.0
    iterations = 0
    # the tensions are constrained at the nodes only: a margin of 0.1 % of the tightest
    # tension range keeps them inside between the nodes (a 0.4 mN dip was seen without)
    backoff = OCP_TENSION_MARGIN * float(np.min(robot.t_max - robot.t_min))
    cand: _Attempt | None = None
    status = ""
    last: dict[str, float] = {}
    for attempt_no in range(2):
        traj, info = solve_stop_ocp(
            robot,
            st,
            best.traj,
            max_jerk=max_jerk,
            max_acceleration=max_acceleration,
            max_velocity=max_velocity,
            model=model,
            mass=mass,
            weights=weights,
            intervals=intervals,
            backoff=backoff,
        )
        solve_time += float(info["solve_time"])
        build_time += float(info["build_time"])
        iterations += int(info["iterations"])
        status = str(info["status"])
        last = info
        if traj is None:
            break
        a = _evaluate(
            robot, traj, 1.0, check=True, period=period, model=model, mass=mass, skip_outside=True
        )
        kin = kinematic_ok(traj)
        if a.feasible and not kin:
            cand = a
            break
        cand = _Attempt(a.scale, a.traj, a.sampled, False, a.violations + kin, a.excursion, a.score)
        if attempt_no == 0:
            miss = max(0.0, -a.score) if math.isfinite(a.score) else 0.0
            backoff = miss + 0.01 * float(np.min(robot.t_max - robot.t_min))
    info_all = dict(last, solve_time=solve_time, build_time=build_time, iterations=iterations)
    if cand is None:
        rep = report(status, info_all, backoff, False, False, nan, nan)
        return (
            best,
            rep,
            (
                f"optimal: IPOPT did not solve the stop ({status}); the best ruckig "
                f"stop is returned. {search_message}"
            ).strip(),
        )
    o_dist = _stop_metrics(cand.traj)[0]
    o_time = cand.traj.duration
    if not cand.feasible:
        rep = report(status, info_all, backoff, False, False, o_time, o_dist)
        return (
            best,
            rep,
            (
                "optimal: the optimal-control stop failed the dense check ("
                + "; ".join(cand.violations)
                + "); the best verified ruckig stop is "
                "returned"
            ),
        )
    better = not best.feasible or cost(o_dist, o_time) < cost(r_dist, r_time) * (1 - 1e-9)
    rep = report(status, info_all, backoff, True, better, o_time, o_dist)
    if not better:
        return (
            best,
            rep,
            (
                "optimal: the verified optimal-control stop is not better than the "
                "best ruckig stop, which is returned"
            ),
        )
    return (
        cand,
        rep,
        (
            f"optimal-control stop (N = {intervals}, IPOPT {status}), verified; "
            f"gap to the best ruckig stop: {100 * rep.gap_time:.1f} % in time, "
            f"{100 * rep.gap_distance:.1f} % in distance"
        ),
    )


@dataclass(frozen=True, eq=False)
class _Attempt:
    """One controlled stop of the family: jerk scale, plan, sampled check, verdict, violations;
    excursion [m] outside the frame box (0 inside); score = worst tension margin [N];
    acceleration_scale."""

    scale: float
    traj: Trajectory
    sampled: SampledTrajectory | None
    feasible: bool
    violations: tuple[str, ...]
    excursion: float
    score: float
    acceleration_scale: float = 1.0
    clearance: MotionClearance | None = None
    tension_ok: bool = True


def frame_excursion(robot: Robot, traj: Trajectory) -> float:
    """How far [m] the platform origin leaves ``robot.frame_box`` along a stop profile (exact:
    the analytic position extrema of the piecewise-cubic profile; 0 inside or no box)."""
    box = robot.frame_box
    if not np.all(box[1] > box[0]):
        return 0.0
    ext = profile_extrema(traj.profile, traj.duration)
    low = box[0] - ext.position_min[:3]
    high = ext.position_max[:3] - box[1]
    return float(max(0.0, low.max(), high.max()))


def _evaluate(
    robot: Robot,
    traj: Trajectory,
    scale: float,
    *,
    check: bool,
    period: float,
    model: GeometricModel,
    mass: float | None,
    skip_outside: bool,
    acceleration_scale: float = 1.0,
    interference_margin: float | None = None,
) -> _Attempt:
    """Plan verdict: ruckig status, frame box (exact), tensions (dense check of ``sample``),
    and with ``interference_margin`` [m] the clearance along the stop (proven bound)."""
    sa = acceleration_scale
    if not traj.ok:
        return _Attempt(
            scale, traj, None, False, (f"ruckig: {traj.status.value}",), math.inf, -math.inf, sa
        )
    violations: list[str] = []
    out = frame_excursion(robot, traj) if check else 0.0
    if out > 1e-9:
        violations.append(f"leaves the frame box by {out:.4g} m")
        if skip_outside:  # a stop into the frame is never a candidate: no tension check
            return _Attempt(scale, traj, None, False, tuple(violations), out, -math.inf, sa)
    if not check:
        return _Attempt(scale, traj, None, True, (), 0.0, math.nan, sa)
    sp = sample(
        robot,
        traj,
        period=period,
        model=model,
        feasibility=True,
        mass=mass,
        check_everywhere=traj.duration <= _FULL_CHECK_DURATION,
    )
    ok = sp.feasibility is FeasibilityStatus.FEASIBLE
    if not ok:
        cable = "" if sp.worst_cable < 0 else f" (cable {sp.worst_cable + 1})"
        violations.append(
            f"tension margin {sp.min_margin:.4g} N at t = {sp.worst_time:.4g} s{cable}"
        )
    clearance = None
    if interference_margin is not None and ok and out <= 1e-9:
        from solvers.interference.motion import motion_clearance  # noqa: PLC0415 - solvers.interference imports solvers.trajectory: a cycle at load time

        clearance = motion_clearance(
            robot, traj, margin=interference_margin, model=model, minimum=False
        )
        if not clearance.clear:
            pair = "" if clearance.pair is None else f" ({clearance.pair.label})"
            violations.append(
                f"interference: clearance {clearance.min_clearance:.4g} m at "
                f"t = {clearance.time:.4g} s{pair}"
                if clearance.status.value == "interference"
                else f"interference not ruled out: clearance bound {clearance.lower_bound:.4g} m"
            )
    clear = clearance is None or clearance.clear
    return _Attempt(
        scale,
        traj,
        sp,
        ok and out <= 1e-9 and clear,
        tuple(violations),
        out,
        float(sp.min_margin),
        sa,
        clearance,
        ok,
    )


def shortest_feasible_search(
    plan: Callable[[float, float], Trajectory],
    attempt: Callable[..., _Attempt],
    min_scale: float,
    scan_points: int,
) -> tuple[_Attempt, int]:
    """Shortest feasible stop of the family (λ_j, λ_a) ↦ stop(λ_j·max_jerk, λ_a·max_acc).

    ``plan(λ_j, λ_a)`` is the ruckig stop (no check), ``attempt(λ_j, λ_a, traj)`` its verdict.
    The scan_points² log-spaced grid over [min_scale, 1]² is planned, plans with the same
    motion (the acceleration limit not reached) are checked once, and the rest are checked in
    order of stop time, shortest first; the first feasible one is the shortest of the grid.
    Between it and each shorter (infeasible) grid neighbour along λ_j and along λ_a, the
    transition is bisected geometrically (to a ratio of 1.005) toward shorter stops, twice.
    None feasible: the least-infeasible plan inside the frame box (largest worst margin), else
    the one leaving it least. Returns (attempt, number of stops checked).
    """
    scales = (
        np.geomspace(1.0, min_scale, max(2, scan_points)) if min_scale < 1.0 else np.array([1.0])
    )
    grid: list[tuple[float, float, float, Trajectory]] = []
    seen: set[tuple[float, float]] = set()
    for sj in scales.tolist():
        for sa in scales.tolist():
            traj = plan(sj, sa)
            dur = traj.duration if traj.ok else math.inf
            key = (round(dur, 12), round(_stop_metrics(traj)[2], 9) if traj.ok else 0.0)
            if key in seen:  # the same motion (acceleration limit not reached)
                continue
            seen.add(key)
            grid.append((dur, sj, sa, traj))
    grid.sort(key=lambda g: (g[0], -g[1], -g[2]))
    tried: list[_Attempt] = []
    best: _Attempt | None = None
    for _, sj, sa, traj in grid:
        a = attempt(sj, sa, traj)
        tried.append(a)
        if a.feasible:
            best = a
            break
    if best is None:
        inside = [a for a in tried if a.traj.ok and a.excursion <= 1e-9]
        if inside:
            return max(inside, key=lambda a: a.score), len(tried)
        planned = [a for a in tried if a.traj.ok]
        if planned:
            return min(planned, key=lambda a: a.excursion), len(tried)
        return tried[0], len(tried)
    step = float(scales[0] / scales[1]) if scales.size > 1 else 1.0
    for _ in range(2):
        for axis in (0, 1):
            lo = best.scale if axis == 0 else best.acceleration_scale
            hi = min(1.0, lo * step)
            while hi / lo > 1.005:
                mid = math.sqrt(lo * hi)
                b = attempt(mid, best.acceleration_scale) if axis == 0 else attempt(best.scale, mid)
                tried.append(b)
                if b.feasible and b.traj.duration <= best.traj.duration:
                    lo, best = mid, b
                else:
                    hi = mid
    return best, len(tried)


__all__ = ["initial_tensions", "plan_controlled_stop", "plan_emergency_stop"]

_ = TrajectoryStatus  # re-exported name used in docs
