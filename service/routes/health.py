"""Health, readiness and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

import service
from api_schemas.common import Health
from service.deps import StateDep
from service.security.auth import auth_mode

router = APIRouter(tags=["operations"])
READY_CLUSTER_TIMEOUT_S = 1.5  # [s] per Dask question: /ready answers within ~3 s regardless


@router.get("/health", response_model=Health, summary="Liveness (cheap, never blocked by jobs)")
async def health() -> Health:
    return Health(status="ok", version=service.__version__)


@router.get(
    "/ready",
    response_model=Health,
    responses={503: {"model": Health}},
    summary="Readiness: database reachable and job runner started",
)
def ready(state: StateDep, response: Response) -> Health:
    try:
        schema = str(state.db.schema_version)
    except Exception:  # database unreachable or closed
        schema = "unavailable"
    detail = {
        "schema_version": schema,
        "auth": auth_mode(state),  # the configured or a named token (security/auth.py)
        "jobs": "dask" if state.settings.dask_scheduler else "process-pool",
    }
    # workers of another version, or a scheduler that does not answer (service/jobs/cluster.py)
    cluster = state.jobs.cluster_problem(timeout=READY_CLUSTER_TIMEOUT_S)
    if state.settings.dask_scheduler:
        detail["dask_workers"] = str(state.jobs.cluster_workers(READY_CLUSTER_TIMEOUT_S))
        detail["cluster"] = cluster or "ok"
    plane_down = False
    if state.tuning.stream_port is not None:  # the dedicated stream plane (service/stream_plane)
        detail["stream_port"] = str(state.tuning.stream_port)
        plane_down = state.stream_plane is not None and not state.stream_plane.alive()
        detail["stream_plane"] = "down" if plane_down else "up"
        if state.stream_plane is not None:
            detail["stream_plane_pid"] = str(state.stream_plane.pid)
            detail["stream_plane_restarts"] = str(state.stream_plane.restarts)
    if state.opcua is not None and state.opcua.url:  # the OPC UA endpoint (service/opcua)
        detail["opcua_url"] = state.opcua.url
    if not state.ready or schema == "unavailable" or plane_down or cluster:
        response.status_code = 503
        return Health(status="not_ready", version=service.__version__, detail=detail)
    return Health(status="ok", version=service.__version__, detail=detail)


#: ``/metrics`` at the root (the path Prometheus scrapes by default): same answer and scope
root_router = APIRouter(include_in_schema=False)


@router.get(
    "/metrics",
    summary="Prometheus metrics (text exposition format)",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}}},
)
@root_router.get("/metrics")
def metrics(state: StateDep) -> Response:
    """The app's registry: requests, stream cycles, jobs, database, process, build info."""
    return Response(generate_latest(state.metrics.registry), media_type=CONTENT_TYPE_LATEST)
