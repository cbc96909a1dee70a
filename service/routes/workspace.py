"""Wrench-feasible workspace maps: synchronous for small maps, a job for large ones."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from api_schemas.jobs import JobInfo
from api_schemas.workspace import WorkspaceRequest, WorkspaceResponse
from service.deps import AuthDep, RobotDep, StateDep
from service.errors import limit_exceeded
from service.jobfns import (
    compute_workspace,
    region_size,
    run_workspace,
    workspace_job,
    workspace_png,
)

router = APIRouter(prefix="/robots/{robot_id}", tags=["workspace"])


@router.post("/workspace", response_model=WorkspaceResponse,
             summary="Workspace map, synchronous (at most CDPR_MAX_SYNC_GRID_POINTS poses)")
def workspace_sync(body: WorkspaceRequest, rec: RobotDep, state: StateDep) -> WorkspaceResponse:
    n = region_size(body)
    limit = state.settings.max_sync_grid_points
    if n > limit:
        raise limit_exceeded(f"{n} poses > {limit} for a synchronous map: submit a job "
                             "(POST .../workspace/jobs)", "region")
    return run_workspace(rec.robot, body)


@router.post("/workspace/plot", response_class=Response,
             responses={200: {"content": {"image/png": {}}, "description": "PNG map"}},
             summary="Workspace map as a PNG (synchronous size limit)")
def workspace_plot(body: WorkspaceRequest, rec: RobotDep, state: StateDep) -> Response:
    n = region_size(body)
    if n > state.settings.max_sync_grid_points:
        raise limit_exceeded(f"{n} poses > {state.settings.max_sync_grid_points}: submit a job "
                             "with plot=true and GET /jobs/{id}/plot.png", "region")
    png = workspace_png(rec.robot, compute_workspace(rec.robot, body))
    return Response(png, media_type="image/png")


@router.post("/workspace/jobs", response_model=JobInfo, status_code=status.HTTP_202_ACCEPTED,
             dependencies=[AuthDep], summary="Workspace map as a background job (progress, ETA)")
def workspace_job_route(body: WorkspaceRequest, rec: RobotDep, state: StateDep) -> JobInfo:
    n = region_size(body)
    if n > state.settings.max_grid_points:
        raise limit_exceeded(f"{n} poses > CDPR_MAX_GRID_POINTS = "
                             f"{state.settings.max_grid_points}", "region")
    # validate the region now (a bad box fails here with 422, not later in the job)
    from service.jobfns import workspace_spec

    workspace_spec(rec.robot, body)
    request = body.model_dump(mode="json")
    return state.jobs.submit("workspace", rec.id, workspace_job,
                             {"robot": rec.robot, "request": request},
                             {"robot_version": rec.version, **request})
