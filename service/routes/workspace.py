"""Wrench-feasible workspace maps: synchronous for small maps, a job for large ones.

A synchronous map is bounded twice: at most ``CDPR_MAX_SYNC_GRID_POINTS`` poses (413 naming the
limit and the job route) — with ``interference``, also at most ``MAX_SYNC_CLEARANCE_VALUES``
pose × pair clearances — and ``CDPR_SYNC_BUDGET_S`` of server time (then cancelled: 503). A job is
bounded by ``CDPR_MAX_GRID_POINTS`` and the queue limits (429 with ``Retry-After``), and its
answer carries a cost estimate.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import APIRouter, Request, Response, status

from api_schemas.jobs import JobInfo
from api_schemas.workspace import (
    MapOptions,
    OrientationWorkspaceRequest,
    OrientationWorkspaceResponse,
    WorkspaceRequest,
    WorkspaceResponse,
)
from models.errors import UnsupportedError
from models.robot import Robot
from service.convert import with_own_model
from service.deps import AuthDep, RobotDep, StateDep, requires
from service.errors import limit_exceeded
from service.jobs.functions import (
    compute_orientation_workspace,
    compute_workspace,
    orientation_png,
    orientation_response,
    orientation_result,
    orientation_spec,
    orientation_workspace_job,
    region_points,
    region_size,
    workspace_job,
    workspace_png,
    workspace_response,
    workspace_result,
    workspace_spec,
)
from service.jobs.worker import JobCancelled
from service.security.callers import caller_id
from service.state import AppState
from service.sync_budget import Deadline, budget_exceeded
from solvers.interference import pair_table
from solvers.workspace.api import MapStatus
from solvers.workspace.sag import (
    MAX_SAG_POSES,
    MAX_SAG_SYNC_POSES,
    sag_map,
    sag_orientation_map,
)

router = APIRouter(prefix="/robots/{robot_id}", tags=["workspace"])
JOB_ROUTE = "POST /api/v1/robots/{id}/workspace/jobs"
ORIENTATION_JOB_ROUTE = "POST /api/v1/robots/{id}/workspace/orientation/jobs"
SYNC_CHUNK = 128  # poses between two budget checks (a 12-cable robot: ~0.5 s at worst)
#: pose × pair clearances of one synchronous map with ``interference`` (≈ 1–4 s of GJK pairs)
MAX_SYNC_CLEARANCE_VALUES = 1_000_000


def _check_clearance_work(robot: Robot, body: MapOptions, poses: int, hint: str) -> None:
    """The clear layer's share of the synchronous size budget: poses × checked pairs (413
    naming ``region``, the limit and the job route)."""
    if not body.interference:
        return
    pairs = len(pair_table(robot))
    if poses * pairs > MAX_SYNC_CLEARANCE_VALUES:
        raise limit_exceeded(
            f"{poses} poses × {pairs} clearance pairs = {poses * pairs} > "
            f"{MAX_SYNC_CLEARANCE_VALUES} clearances for a synchronous map with interference: "
            f"submit a job ({hint})",
            "region",
        )


def _check_sync_size(robot: Robot, body: WorkspaceRequest, state: AppState, hint: str) -> None:
    n = region_size(body)
    limit = state.settings.max_sync_grid_points
    if n > limit:
        raise limit_exceeded(
            f"{n} poses > CDPR_MAX_SYNC_GRID_POINTS = {limit} for a "
            f"synchronous map: submit a job ({hint})",
            "region",
        )
    _check_clearance_work(robot, body, n, hint)


def _within_budget(robot: Robot, body: WorkspaceRequest, state: AppState) -> Any:
    seconds = state.settings.sync_budget_s
    try:
        return compute_workspace(robot, body, cancel=Deadline(seconds), chunk_size=SYNC_CHUNK)
    except JobCancelled:
        raise budget_exceeded(seconds, f"submit a job ({JOB_ROUTE})") from None


@router.post(
    "/workspace",
    dependencies=[requires("workspace")],
    response_model=WorkspaceResponse,
    summary="Workspace map, synchronous (at most CDPR_MAX_SYNC_GRID_POINTS poses)",
    responses={
        413: {"description": "too many poses: submit a job"},
        503: {"description": "past CDPR_SYNC_BUDGET_S: cancelled"},
    },
)
def workspace_sync(body: WorkspaceRequest, rec: RobotDep, state: StateDep) -> WorkspaceResponse:
    if rec.robot.sags:
        wmap = _sag_sync(rec.robot, body, state)
        return workspace_response(wmap, body, workspace_png(rec.robot, wmap) if body.plot else None)
    _check_sync_size(rec.robot, body, state, JOB_ROUTE)
    wmap = _within_budget(rec.robot, body, state)
    png = workspace_png(rec.robot, wmap) if body.plot else None
    return workspace_response(wmap, body, png)


@router.post(
    "/workspace/plot",
    dependencies=[requires("workspace")],
    response_class=Response,
    responses={
        200: {"content": {"image/png": {}}, "description": "PNG map"},
        413: {"description": "too many poses: submit a job"},
        503: {"description": "past CDPR_SYNC_BUDGET_S: cancelled"},
    },
    summary="Workspace map as a PNG (synchronous size limit)",
)
def workspace_plot(body: WorkspaceRequest, rec: RobotDep, state: StateDep) -> Response:
    if rec.robot.sags:
        png = workspace_png(rec.robot, _sag_sync(rec.robot, body, state))
        return Response(png, media_type="image/png")
    _check_sync_size(
        rec.robot, body, state, f"{JOB_ROUTE} with plot=true, then GET /jobs/{{id}}/plot.png"
    )
    png = workspace_png(rec.robot, _within_budget(rec.robot, body, state))
    return Response(png, media_type="image/png")


@router.post(
    "/workspace/jobs",
    response_model=JobInfo,
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[AuthDep, requires("workspace")],
    summary="Workspace map as a background job (progress, ETA)",
    responses={429: {"description": "job queue full (Retry-After)"}},
)
def workspace_job_route(
    body: WorkspaceRequest, rec: RobotDep, state: StateDep, request: Request
) -> JobInfo:
    n = region_size(body)
    if n > state.settings.max_grid_points:
        raise limit_exceeded(
            f"{n} poses > CDPR_MAX_GRID_POINTS = {state.settings.max_grid_points}", "region"
        )
    if rec.robot.sags:
        return _sag_job(rec, body, state, request, "workspace", n)
    # validate the region now (a bad box fails here with 422, not later in the job)

    workspace_spec(rec.robot, body)
    body = with_own_model(body, rec.robot)  # the stored parameters name the model
    payload = body.model_dump(mode="json")
    return state.jobs.submit(
        "workspace",
        rec.id,
        workspace_job,
        {"robot": rec.robot, "request": payload},
        {"robot_version": rec.version, **payload},
        caller=caller_id(request),
        poses=n,
        fanout=True,
    )


def _check_orientation_size(
    robot: Robot, body: OrientationWorkspaceRequest, state: AppState
) -> int:
    """The synchronous size limit of a position map, counted in poses (points × orientations):
    413 naming the limit and the job route."""
    points = region_points(body)
    poses = points * body.n_orientations
    limit = state.settings.max_sync_grid_points
    if poses > limit:
        raise limit_exceeded(
            f"{points} points × {body.n_orientations} orientations = {poses} "
            f"poses > CDPR_MAX_SYNC_GRID_POINTS = {limit} for a synchronous "
            f"map: submit a job ({ORIENTATION_JOB_ROUTE})",
            "region",
        )
    _check_clearance_work(robot, body, poses, ORIENTATION_JOB_ROUTE)
    return poses


@router.post(
    "/workspace/orientation",
    dependencies=[requires("orientation_workspace")],
    response_model=OrientationWorkspaceResponse,
    summary="Constant-, total-orientation or maximum-tilt map, synchronous (at most "
    "CDPR_MAX_SYNC_GRID_POINTS poses = points × orientations)",
    responses={
        413: {"description": "too many poses: submit a job"},
        503: {"description": "past CDPR_SYNC_BUDGET_S: cancelled"},
    },
)
def orientation_sync(
    body: OrientationWorkspaceRequest, rec: RobotDep, state: StateDep
) -> OrientationWorkspaceResponse:
    """The same map as the job, bounded like a synchronous position map: its poses (points ×
    orientations) by ``CDPR_MAX_SYNC_GRID_POINTS`` (413), its time by ``CDPR_SYNC_BUDGET_S``
    (cancelled: 503); both name the job route."""
    if rec.robot.sags:
        omap = _sag_orientation_sync(rec.robot, body, state)
        png = None
        if body.plot:
            png = orientation_png(rec.robot, omap)
        return orientation_response(omap, body, png)
    _check_orientation_size(rec.robot, body, state)
    seconds = state.settings.sync_budget_s
    try:
        omap = compute_orientation_workspace(
            rec.robot, body, cancel=Deadline(seconds), chunk_size=SYNC_CHUNK
        )
    except JobCancelled:
        raise budget_exceeded(seconds, f"submit a job ({ORIENTATION_JOB_ROUTE})") from None
    png = orientation_png(rec.robot, omap) if body.plot else None
    return orientation_response(omap, body, png)


@router.post(
    "/workspace/orientation/jobs",
    response_model=JobInfo,
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[AuthDep, requires("orientation_workspace")],
    summary="Constant-, total-orientation or maximum-tilt map as a job (fans out on "
    "Dask); result: OrientationWorkspaceResponse",
    responses={
        429: {"description": "job queue full (Retry-After)"},
        413: {"description": "too many points or poses"},
        200: {
            "model": OrientationWorkspaceResponse,
            "description": "(the job result, GET /jobs/{id}/result)",
        },
    },
)
def orientation_job_route(
    body: OrientationWorkspaceRequest, rec: RobotDep, state: StateDep, request: Request
) -> JobInfo:
    points = region_points(body)
    poses = points * body.n_orientations
    limits = state.settings
    if points > limits.max_grid_points:
        raise limit_exceeded(
            f"{points} points > CDPR_MAX_GRID_POINTS = {limits.max_grid_points}", "region"
        )
    if poses > limits.max_job_poses:
        raise limit_exceeded(
            f"{points} points × {body.n_orientations} orientations = {poses} "
            f"poses > CDPR_MAX_JOB_POSES = {limits.max_job_poses}",
            "region",
        )
    orientation_spec(rec.robot, body)  # a bad region fails here with 422, not in the job
    if rec.robot.sags:
        return _sag_job(rec, body, state, request, "orientation_workspace", poses)
    body = with_own_model(body, rec.robot)  # the stored parameters name the model
    payload = body.model_dump(mode="json")
    return state.jobs.submit(
        "orientation_workspace",
        rec.id,
        orientation_workspace_job,
        {"robot": rec.robot, "request": payload},
        {"robot_version": rec.version, **payload},
        caller=caller_id(request),
        poses=poses,
        fanout=True,
    )


# --- catenary cables (solvers.workspace.sag): one sagging statics per pose ------------------

SAG_UNSUPPORTED = (
    "external_wrench_box",
    "acceleration_box",
    "remove_cable",
    "wrench_closure",
    "interference",
)


def _sag_checks(robot: Robot, body: MapOptions, poses: int, limit: int, where: str) -> None:
    """422 naming an option the sagging map does not model; 413 naming ``region`` past
    ``limit`` poses (a sagging statics costs ms per pose)."""
    for name in SAG_UNSUPPORTED:
        value = getattr(body, name)
        if value is not None and value is not False:
            raise UnsupportedError(
                "with catenary cables a map checks the gravity wrench only (no wrench or "
                "acceleration boxes, cable failure or closure; no clearance layer: the "
                "clearances are those of straight cables)",
                field=name,
            )
    if poses > limit:
        raise limit_exceeded(
            f"{poses} poses > {limit} for a {where} map with catenary cables (a sagging "
            f"statics per pose, ms each)",
            "region",
        )


def _sag_sync(robot: Robot, body: WorkspaceRequest, state: AppState) -> Any:
    """A position map of a catenary robot within MAX_SAG_SYNC_POSES poses and the budget."""
    _sag_checks(robot, body, region_size(body), MAX_SAG_SYNC_POSES, "synchronous")
    seconds = state.settings.sync_budget_s
    wmap = sag_map(
        robot,
        workspace_spec(robot, body),
        orientations=None if body.orientations is None else np.array(body.orientations),
        orientation_mode=body.orientation_mode,
        model=body.model or robot.own_model,
        cancel=Deadline(seconds),
    )
    if wmap.status is MapStatus.CANCELLED:
        raise budget_exceeded(seconds, f"submit a job ({JOB_ROUTE})")
    return wmap


def _sag_orientation_sync(robot: Robot, body: OrientationWorkspaceRequest, state: AppState) -> Any:
    """An orientation map of a catenary robot within MAX_SAG_SYNC_POSES poses and the budget."""
    poses = region_points(body) * body.n_orientations
    _sag_checks(robot, body, poses, MAX_SAG_SYNC_POSES, "synchronous")
    spec, tilts = orientation_spec(robot, body)
    seconds = state.settings.sync_budget_s
    omap = sag_orientation_map(
        robot, spec, tilts, body.kind, model=body.model or robot.own_model, cancel=Deadline(seconds)
    )
    if omap.wmap.status is MapStatus.CANCELLED:
        raise budget_exceeded(seconds, f"submit a job ({ORIENTATION_JOB_ROUTE})")
    return omap


def _sag_job(
    rec: Any, body: MapOptions, state: AppState, request: Request, kind: str, poses: int
) -> JobInfo:
    """A map of a catenary robot as a job (serial: within MAX_SAG_POSES poses)."""
    _sag_checks(rec.robot, body, poses, MAX_SAG_POSES, "job")
    workspace_spec(rec.robot, body)  # a bad region fails here with 422, not in the job
    body = with_own_model(body, rec.robot)
    payload = body.model_dump(mode="json")
    fn = sag_workspace_job if kind == "workspace" else sag_orientation_job
    return state.jobs.submit(
        kind,
        rec.id,
        fn,
        {"robot": rec.robot, "request": payload},
        {"robot_version": rec.version, "cable_model": "catenary", **payload},
        caller=caller_id(request),
        poses=poses,
    )


def sag_workspace_job(payload: dict[str, Any], reporter: Any) -> dict[str, Any]:
    """The job function of a catenary robot's position map (progress per point)."""
    req = WorkspaceRequest.model_validate(payload["request"])
    robot = payload["robot"]
    wmap = sag_map(
        robot,
        workspace_spec(robot, req),
        orientations=None if req.orientations is None else np.array(req.orientations),
        orientation_mode=req.orientation_mode,
        model=req.model or robot.own_model,
        progress=reporter.progress,
        cancel=reporter,
    )
    if wmap.status is MapStatus.CANCELLED:
        raise JobCancelled("workspace")
    return workspace_result(wmap, req, workspace_png(robot, wmap) if req.plot else None)


def sag_orientation_job(payload: dict[str, Any], reporter: Any) -> dict[str, Any]:
    """The job function of a catenary robot's orientation map (progress per point)."""
    req = OrientationWorkspaceRequest.model_validate(payload["request"])
    robot = payload["robot"]
    spec, tilts = orientation_spec(robot, req)
    omap = sag_orientation_map(
        robot,
        spec,
        tilts,
        req.kind,
        model=req.model or robot.own_model,
        progress=reporter.progress,
        cancel=reporter,
    )
    if omap.wmap.status is MapStatus.CANCELLED:
        raise JobCancelled("orientation workspace")
    png = None
    if req.plot:
        png = orientation_png(robot, omap)
    return orientation_result(omap, req, png)
