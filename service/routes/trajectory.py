"""Trajectories (point-to-point, path, G-code, reference paths) and emergency-stop plans.

Synchronous trajectories are bounded by ``CDPR_MAX_TRAJECTORY_SAMPLES`` (413, naming the limit
and the job route) and, by their estimated sampling time, by ``CDPR_SYNC_BUDGET_S`` (503 before
the work starts); ``…/jobs`` runs the same request as a background job (``JOB_SAMPLES_FACTOR``
times more samples, queue limits, cost estimate). See service/trajectory_work.py.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from fastapi import APIRouter, Request, status

from api_schemas.jobs import JobInfo
from api_schemas.trajectory import (
    ElasticOut,
    EstopRequest,
    EstopResponse,
    HoldOut,
    OptimalStopOut,
    PathRequest,
    PointToPointRequest,
    TrajectoryResponse,
)
from models.errors import UnsupportedError
from models.robot import Robot
from service.convert import jsonable
from service.deps import AuthDep, RobotDep, StateDep, requires
from service.errors import limit_exceeded
from service.registry import RobotRecord
from service.security.callers import caller_id
from service.state import AppState
from service.sync_budget import budget_exceeded
from service.trajectory_work import (
    JOB_SAMPLES_FACTOR,
    SAMPLE_COST_KIND,
    clearance_out,
    sample_count,
    sampled_response,
    samples_out,
    state_of,
    trajectory_job,
    unsampled,
)
from service.trajectory_work import fin as _fin
from service.trajectory_work import plan as plan_trajectory
from solvers import trajectory as tr
from solvers.trajectory.sampling import MAX_SAG_SAMPLES, MAX_SAG_SYNC_SAMPLES

router = APIRouter(prefix="/robots/{robot_id}", tags=["trajectory"])

# --- catenary cables: the sagging statics per sample (solvers.trajectory.sampling) -----------

SAG_ESTOP_REASON = (
    "cable_model catenary: the stop plans hold and check tensions with straight cables only"
)


def _sag_options(body: PointToPointRequest | PathRequest) -> None:
    """422 naming an option that would compute with straight cables for a catenary robot."""
    if isinstance(body, PathRequest) and body.timing == "time_optimal":
        raise UnsupportedError(
            "cable_model catenary: the time-optimal timing's tension constraints are the "
            "straight cables'; use ruckig timing (the samples' tensions are checked with sag)",
            field="timing",
        )
    if body.sampling.interference:
        raise UnsupportedError(
            "cable_model catenary: the interference check takes straight cables (a sagging "
            "cable's curve is not checked)",
            field="sampling.interference",
        )


def _sag_sync(
    robot: Robot, traj: Any, body: PointToPointRequest | PathRequest, n: int, job_route: str
) -> TrajectoryResponse:
    """The sampled answer of a catenary robot within MAX_SAG_SYNC_SAMPLES samples (413
    naming sampling.period beyond: sample count × a sagging statics per sample)."""
    if n > MAX_SAG_SYNC_SAMPLES:
        raise limit_exceeded(
            f"{n} samples > {MAX_SAG_SYNC_SAMPLES} for a synchronous trajectory with "
            f"catenary cables (a sagging statics per sample, ms each): raise "
            f"sampling.period or submit a job ({job_route}, at most {MAX_SAG_SAMPLES})",
            "sampling.period",
        )
    return sampled_response(robot, traj, body.sampling)


_JOB_ROUTE = {
    "point_to_point": "trajectories/point-to-point/jobs",
    "path": "trajectories/path/jobs",
}


def _sync(
    robot: Robot, kind: str, body: PointToPointRequest | PathRequest, state: AppState
) -> TrajectoryResponse:
    """Plan, size, budget and sample one synchronous trajectory request."""
    job_route = f"POST /api/v1/robots/{{id}}/{_JOB_ROUTE[kind]}"
    if robot.sags:
        _sag_options(body)
    traj = plan_trajectory(robot, kind, body, state.settings.max_sync_path_segments, job_route)
    n = sample_count(traj, body.sampling)
    if n == 0:
        return unsampled(traj)
    if robot.sags and body.sampling.feasibility:
        return _sag_sync(robot, traj, body, n, job_route)
    limit = state.settings.max_trajectory_samples
    if n > limit:
        raise limit_exceeded(
            f"{n} samples > CDPR_MAX_TRAJECTORY_SAMPLES = {limit} for a "
            f"synchronous request: raise sampling.period or submit a job "
            f"({job_route})",
            "sampling.period",
        )
    costs = state.jobs.costs
    budget = state.settings.sync_budget_s
    scale = robot.m / 8.0 if body.sampling.feasibility else 0.2
    if costs.estimate(SAMPLE_COST_KIND, n) * scale > budget:
        raise budget_exceeded(
            budget, f"about {n} samples would take longer; submit a job ({job_route})"
        )
    t0 = time.perf_counter()
    out = sampled_response(robot, traj, body.sampling)
    costs.observe(SAMPLE_COST_KIND, max(1, round(n * scale)), time.perf_counter() - t0)
    return out


def _submit(
    kind: str,
    body: PointToPointRequest | PathRequest,
    rec: RobotRecord,
    state: AppState,
    request: Request,
) -> JobInfo:
    payload = body.model_dump(mode="json")
    max_samples = state.settings.max_trajectory_samples * JOB_SAMPLES_FACTOR
    if rec.robot.sags:
        _sag_options(body)
        if body.sampling.feasibility:
            max_samples = min(max_samples, MAX_SAG_SAMPLES)
    return state.jobs.submit(
        "trajectory",
        rec.id,
        trajectory_job,
        {"robot": rec.robot, "kind": kind, "request": payload, "max_samples": max_samples},
        {"robot_version": rec.version, "trajectory": kind, **payload},
        caller=caller_id(request),
    )


@router.post(
    "/trajectories/point-to-point",
    dependencies=[requires("trajectory")],
    response_model=TrajectoryResponse,
    summary="Jerk-limited point-to-point motion, sampled at the control period",
    responses={
        413: {"description": "too many samples: submit a job"},
        503: {"description": "over CDPR_SYNC_BUDGET_S: submit a job"},
    },
)
def point_to_point(body: PointToPointRequest, rec: RobotDep, state: StateDep) -> TrajectoryResponse:
    return _sync(rec.robot, "point_to_point", body, state)


@router.post(
    "/trajectories/point-to-point/jobs",
    response_model=JobInfo,
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[AuthDep, requires("trajectory")],
    summary="Point-to-point motion as a background job",
    responses={429: {"description": "job queue full (Retry-After)"}},
)
def point_to_point_job(
    body: PointToPointRequest, rec: RobotDep, state: StateDep, request: Request
) -> JobInfo:
    return _submit("point_to_point", body, rec, state, request)


@router.post(
    "/trajectories/path",
    dependencies=[requires("trajectory")],
    response_model=TrajectoryResponse,
    summary="Jerk-limited time scaling along a path (lines, arcs, G-code, references)",
    responses={
        413: {"description": "too many samples: submit a job"},
        503: {"description": "over CDPR_SYNC_BUDGET_S: submit a job"},
    },
)
def path_route(body: PathRequest, rec: RobotDep, state: StateDep) -> TrajectoryResponse:
    return _sync(rec.robot, "path", body, state)


@router.post(
    "/trajectories/path/jobs",
    response_model=JobInfo,
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[AuthDep, requires("trajectory")],
    summary="Path trajectory as a background job",
    responses={429: {"description": "job queue full (Retry-After)"}},
)
def path_job(body: PathRequest, rec: RobotDep, state: StateDep, request: Request) -> JobInfo:
    return _submit("path", body, rec, state, request)


@router.post(
    "/emergency-stop",
    dependencies=[requires("trajectory")],
    response_model=EstopResponse,
    summary="Emergency-stop plan from the current state (immediate / controlled)",
)
def emergency_stop(body: EstopRequest, rec: RobotDep) -> EstopResponse:
    if rec.robot.sags:
        raise UnsupportedError(SAG_ESTOP_REASON, field="robot_id")
    try:
        plan = tr.plan_emergency_stop(
            rec.robot,
            state_of(body.state),
            body.strategy,
            body.max_jerk,
            body.max_acceleration,
            body.window,
            feasibility=body.feasibility,
            period=body.period,
            model=body.model,
            mass=body.mass,
            elastic=body.elastic,
            max_velocity=body.max_velocity,
            stop_objective=body.stop_objective,
            time_weight=body.time_weight,
            intervals=body.intervals,
            interference=body.interference,
            interference_margin=body.interference_margin,
        )
    except ValueError as exc:
        # ruckig can return result codes its Python enum does not know (e.g. -101 for extreme
        # states): that is a planning failure, a status, not a server error
        if "is not a valid Result" not in str(exc):
            raise
        return EstopResponse(
            strategy=body.strategy,
            status="planning_failed",
            stop_time=0.0,
            stop_distance=0.0,
            stop_pose=list(body.state.pose),
            peak_deceleration=0.0,
            max_jerk=body.max_jerk,
            max_acceleration=body.max_acceleration,
            scale=1.0,
            message=f"ruckig could not plan the stop from this state ({exc})",
            feasibility="not_checked",
            min_margin=None,
        )
    s = plan.sampled
    hold = (
        None
        if plan.hold is None
        else HoldOut(
            feasible=bool(plan.hold.feasible),
            tensions=(
                jsonable(plan.hold.tensions)  # the reply rule: no numbers unless feasible
                if plan.hold.feasible and np.all(np.isfinite(plan.hold.tensions))
                else None
            ),
            residual=_fin(plan.hold.residual) or 0.0,
        )
    )
    el = plan.elastic
    elastic = (
        None
        if el is None
        else ElasticOut(
            stop_time=_fin(el.stop_time) or 0.0,
            stop_distance=_fin(el.stop_distance) or 0.0,
            max_displacement=_fin(el.max_displacement) or 0.0,
            peak_increase=_fin(el.peak_increase) or 0.0,
            slack=bool(el.slack),
        )
    )
    rep = plan.optimal
    optimal = (
        None
        if rep is None
        else OptimalStopOut(
            solver_status=rep.solver_status,
            solve_time=float(rep.solve_time),
            iterations=int(rep.iterations),
            intervals=int(rep.intervals),
            verified=rep.verified,
            used=rep.used,
            ruckig_time=float(rep.ruckig_time),
            ruckig_distance=float(rep.ruckig_distance),
            ocp_time=_fin(rep.ocp_time),
            ocp_distance=_fin(rep.ocp_distance),
            gap_time=_fin(rep.gap_time),
            gap_distance=_fin(rep.gap_distance),
        )
    )
    return EstopResponse(
        strategy=plan.strategy.value,
        status=plan.status.value,
        stop_time=_fin(plan.stop_time) or 0.0,
        stop_distance=_fin(plan.stop_distance) or 0.0,
        stop_pose=jsonable(plan.stop_pose),
        peak_deceleration=_fin(plan.peak_deceleration) or 0.0,
        max_jerk=float(plan.max_jerk),
        max_acceleration=float(plan.max_acceleration),
        scale=float(plan.scale),
        acceleration_scale=float(plan.acceleration_scale),
        message=plan.message,
        feasibility="not_checked" if s is None else s.feasibility.value,
        min_margin=None if s is None else _fin(s.min_margin),
        window_met=plan.window_met,
        violations=list(plan.violations),
        worst_time=None if s is None else _fin(s.worst_time),
        worst_cable=None if s is None or s.worst_cable < 0 else s.worst_cable + 1,
        hold=hold,
        elastic=elastic,
        optimal=optimal,
        clearance=clearance_out(plan.clearance),
        samples=samples_out(s, 1) if (s is not None and body.include_samples) else None,
    )
