"""Wrench-feasible workspace maps: synchronous for small maps, a job for large ones.

A synchronous map is bounded twice: at most ``CDPR_MAX_SYNC_GRID_POINTS`` poses (413 naming the
limit and the job route) — with ``interference``, also at most ``MAX_SYNC_CLEARANCE_VALUES``
pose × pair clearances — and ``CDPR_SYNC_BUDGET_S`` of server time (then cancelled: 503). A job is
bounded by ``CDPR_MAX_GRID_POINTS`` and the queue limits (429 with ``Retry-After``), and its
answer carries a cost estimate.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response, status

from api_schemas.jobs import JobInfo
from api_schemas.workspace import (
    MapOptions,
    OrientationWorkspaceRequest,
    OrientationWorkspaceResponse,
    WorkspaceRequest,
    WorkspaceResponse,
)
from models.robot import Robot
from service.convert import with_own_model
from service.deps import AuthDep, RobotDep, StateDep, requires
from service.errors import limit_exceeded
from service.jobs.functions import (
    compute_orientation_workspace,
    compute_workspace,
    orientation_png,
    orientation_response,
    orientation_spec,
    orientation_workspace_job,
    region_points,
    region_size,
    workspace_job,
    workspace_png,
    workspace_response,
    workspace_spec,
)
from service.jobs.worker import JobCancelled
from service.security.callers import caller_id
from service.state import AppState
from service.sync_budget import Deadline, budget_exceeded
from solvers.interference import pair_table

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
