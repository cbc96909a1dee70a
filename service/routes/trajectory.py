"""Trajectories (point-to-point, path, G-code, reference paths) and emergency-stop plans."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from fastapi import APIRouter

from api_schemas.trajectory import (
    ElasticOut,
    EstopRequest,
    EstopResponse,
    HoldOut,
    LimitsIn,
    MotionStateIn,
    PathRequest,
    PointToPointRequest,
    Samples,
    SamplingOptions,
    TrajectoryResponse,
)
from models.errors import InvalidInputError
from models.robot import Robot
from service.convert import jsonable
from service.deps import RobotDep, StateDep
from service.errors import limit_exceeded
from solvers import trajectory as tr

router = APIRouter(prefix="/robots/{robot_id}", tags=["trajectory"])


def _limits(lim: LimitsIn) -> tr.Limits:
    return tr.Limits.of(lim.max_velocity, lim.max_acceleration, lim.max_jerk)


def _state(s: MotionStateIn) -> tr.MotionState:
    z = np.zeros(6)
    return tr.MotionState(pose=np.asarray(s.pose, dtype=float),
                          twist=z if s.twist is None else np.asarray(s.twist, dtype=float),
                          acceleration=z if s.acceleration is None else
                          np.asarray(s.acceleration, dtype=float))


def _fin(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def samples_out(s: Any, k: int) -> Samples:
    sl = slice(None, None, k)

    def mat(a: Any) -> Any:
        return jsonable(np.asarray(a)[sl])

    return Samples(time=mat(s.time), pose=mat(s.pose), twist=mat(s.twist),
                   acceleration=mat(s.acceleration), cable_lengths=mat(s.cable_lengths),
                   cable_rates=mat(s.cable_rates), motor_positions=mat(s.motor_positions),
                   motor_velocities=mat(s.motor_velocities),
                   feedforward_torques=mat(s.feedforward_torques), tensions=mat(s.tensions),
                   sample_status=[int(v) for v in np.asarray(s.sample_status)[sl]],
                   margins=mat(s.margins))


def _check_samples(duration: float, period: float, limit: int) -> None:
    n = duration / period
    if n > limit:
        raise limit_exceeded(f"{int(n)} samples > CDPR_MAX_TRAJECTORY_SAMPLES = {limit}: "
                             "raise the period", "sampling.period")


def trajectory_response(robot: Robot, traj: Any, opt: SamplingOptions,
                        limit: int) -> TrajectoryResponse:
    if not traj.ok or not math.isfinite(traj.duration):
        return TrajectoryResponse(status=traj.status.value, kind=traj.kind,
                                  duration=_fin(traj.duration) or 0.0, message=traj.message,
                                  n_samples=0, feasibility="not_checked", first_infeasible=-1,
                                  min_margin=None)
    _check_samples(traj.duration, opt.period, limit)
    s = tr.sample(robot, traj, opt.period, opt.model, opt.feasibility, opt.mass,
                  external=opt.external_wrench, friction=opt.friction,
                  tension_method=opt.tension_method)
    return TrajectoryResponse(
        status=traj.status.value, kind=traj.kind, duration=float(traj.duration),
        message=traj.message, n_samples=int(s.n), feasibility=s.feasibility.value,
        first_infeasible=int(s.first_infeasible), min_margin=_fin(s.min_margin),
        samples=samples_out(s, opt.decimate) if opt.include_samples else None,
    )


@router.post("/trajectories/point-to-point", response_model=TrajectoryResponse,
             summary="Jerk-limited point-to-point motion, sampled at the control period")
def point_to_point(body: PointToPointRequest, rec: RobotDep,
                   state: StateDep) -> TrajectoryResponse:
    traj = tr.plan_point_to_point(rec.robot, _state(body.current), np.asarray(body.target),
                                  _limits(body.limits), minimum_duration=body.minimum_duration)
    return trajectory_response(rec.robot, traj, body.sampling,
                               state.settings.max_trajectory_samples)


def build_path(body: PathRequest) -> tuple[Any, tr.Limits | None, float | None]:
    given = [x is not None for x in (body.segments, body.waypoints, body.gcode, body.reference)]
    if sum(given) != 1:
        raise InvalidInputError("give exactly one of segments, waypoints, gcode, reference",
                                field="segments")
    limits = None if body.limits is None else _limits(body.limits)
    duration = body.duration
    if body.reference is not None:
        ref_limits, ref_duration = tr.reference_limits(body.reference)
        return (tr.reference_path(body.reference), limits or ref_limits,
                duration if duration is not None else ref_duration)
    if body.gcode is not None:
        path = tr.parse_gcode(body.gcode, start=body.start)
    elif body.waypoints is not None:
        path = tr.waypoints(np.asarray(body.waypoints), blend_radius=body.blend_radius)
    else:
        assert body.segments is not None
        segs: list[Any] = []
        for seg in body.segments:
            if seg.type == "line":
                segs.append(tr.line(seg.start, seg.end, seg.feed))
            else:
                segs.append(tr.Arc.through(seg.start, seg.via, seg.end))
        path = tr.Path(tuple(segs))
    return path, limits, duration


@router.post("/trajectories/path", response_model=TrajectoryResponse,
             summary="Jerk-limited time scaling along a path (lines, arcs, G-code, references)")
def path_route(body: PathRequest, rec: RobotDep, state: StateDep) -> TrajectoryResponse:
    path, limits, duration = build_path(body)
    if limits is None:
        raise InvalidInputError("required for a path that is not a reference", field="limits")
    traj = tr.plan_path(rec.robot, path, limits, duration=duration)
    return trajectory_response(rec.robot, traj, body.sampling,
                               state.settings.max_trajectory_samples)


@router.post("/emergency-stop", response_model=EstopResponse,
             summary="Emergency-stop plan from the current state (immediate / controlled)")
def emergency_stop(body: EstopRequest, rec: RobotDep) -> EstopResponse:
    try:
        plan = tr.plan_emergency_stop(
            rec.robot, _state(body.state), body.strategy, body.max_jerk, body.max_acceleration,
            body.window, feasibility=body.feasibility, period=body.period, model=body.model,
            mass=body.mass, elastic=body.elastic)
    except ValueError as exc:
        # ruckig can return result codes its Python enum does not know (e.g. -101 for extreme
        # states): that is a planning failure, a status, not a server error
        if "is not a valid Result" not in str(exc):
            raise
        return EstopResponse(
            strategy=body.strategy, status="planning_failed", stop_time=0.0, stop_distance=0.0,
            stop_pose=list(body.state.pose), peak_deceleration=0.0, max_jerk=body.max_jerk,
            max_acceleration=body.max_acceleration, scale=1.0,
            message=f"ruckig could not plan the stop from this state ({exc})",
            feasibility="not_checked", min_margin=None)
    s = plan.sampled
    hold = None if plan.hold is None else HoldOut(
        feasible=bool(plan.hold.feasible),
        tensions=(jsonable(plan.hold.tensions)
                  if np.all(np.isfinite(plan.hold.tensions)) else None),
        residual=_fin(plan.hold.residual) or 0.0)
    el = plan.elastic
    elastic = None if el is None else ElasticOut(
        stop_time=_fin(el.stop_time) or 0.0, stop_distance=_fin(el.stop_distance) or 0.0,
        max_displacement=_fin(el.max_displacement) or 0.0,
        peak_increase=_fin(el.peak_increase) or 0.0, slack=bool(el.slack))
    return EstopResponse(
        strategy=plan.strategy.value, status=plan.status.value,
        stop_time=_fin(plan.stop_time) or 0.0, stop_distance=_fin(plan.stop_distance) or 0.0,
        stop_pose=jsonable(plan.stop_pose), peak_deceleration=_fin(plan.peak_deceleration) or 0.0,
        max_jerk=float(plan.max_jerk), max_acceleration=float(plan.max_acceleration),
        scale=float(plan.scale), message=plan.message,
        feasibility="not_checked" if s is None else s.feasibility.value,
        min_margin=None if s is None else _fin(s.min_margin), hold=hold, elastic=elastic,
        samples=samples_out(s, 1) if (s is not None and body.include_samples) else None,
    )
