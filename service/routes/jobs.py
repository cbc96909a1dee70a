"""Job status, result, cancellation and deletion (jobs are submitted by the domain routes).

``GET /jobs/{id}/result`` streams the JSON from the stored compressed result (a 10⁶-pose map is
never one string in the server). ``DELETE /jobs/{id}`` cancels a queued or running job (its record
stays, ``cancelled``) and deletes a finished one with its result (``deleted: true``).

A job submitted with a named token is its token's (by id, service/security/callers.py): other
callers
neither list nor read it (404) nor change it (403), unless they hold ``admin``.
"""

from __future__ import annotations

import base64
from typing import Annotated

from fastapi import APIRouter, Query, Response
from fastapi.responses import StreamingResponse

from api_schemas.errors import ErrorCode
from api_schemas.jobs import JobInfo, JobList, JobResult
from service.deps import AuthDep, CallerDep, StateDep, check_job_owner
from service.errors import ServiceError, not_found
from service.jobs.repository import JobNotFinished, JobNotFound
from service.security.callers import is_admin, owner_key
from service.security.tokens import Identity

router = APIRouter(prefix="/jobs", tags=["jobs"])


def job_info(state: StateDep, job_id: str, caller: Identity | None = None) -> JobInfo:
    """The job's info; 404 also when ``caller`` may not see it (another token's job)."""
    if caller is not None:
        check_job_owner(state, job_id, caller, read=True)
    try:
        return state.jobs.info(job_id)
    except JobNotFound:
        raise not_found(f"unknown job '{job_id}'", "job_id") from None


@router.get("", response_model=JobList, summary="Recent jobs")
def list_jobs(
    state: StateDep,
    caller: CallerDep,
    robot_id: str | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> JobList:
    viewer = None if is_admin(caller) else owner_key(caller)
    return JobList(jobs=state.jobs.list(robot_id, limit, viewer=viewer))


@router.get("/{job_id}", response_model=JobInfo, summary="Job state, progress and ETA")
def get_job(job_id: str, state: StateDep, caller: CallerDep) -> JobInfo:
    return job_info(state, job_id, caller)


@router.get(
    "/{job_id}/result",
    response_class=StreamingResponse,
    summary="Result of a finished job (streamed JSON)",
    responses={
        200: {"model": JobResult, "content": {"application/json": {}}},
        409: {"description": "job not finished (or failed/cancelled)"},
    },
)
def get_result(job_id: str, state: StateDep, caller: CallerDep) -> StreamingResponse:
    job_info(state, job_id, caller)
    try:
        _info, body = state.jobs.result_stream(job_id)
    except JobNotFinished as exc:
        raise ServiceError(ErrorCode.NOT_FINISHED, f"job is {exc.args[0]}", "job_id") from None
    except JobNotFound:
        raise not_found(f"unknown job '{job_id}'", "job_id") from None
    return StreamingResponse(body, media_type="application/json")


@router.get(
    "/{job_id}/plot.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}}, 404: {"description": "no plot"}},
    summary="PNG of a finished workspace job submitted with plot=true",
)
def get_plot(job_id: str, state: StateDep, caller: CallerDep) -> Response:

    job_info(state, job_id, caller)
    try:
        png = state.jobs.result_field(job_id, "plot_png_base64")
    except JobNotFinished as exc:
        raise ServiceError(ErrorCode.NOT_FINISHED, f"job is {exc.args[0]}", "job_id") from None
    except JobNotFound:
        raise not_found(f"unknown job '{job_id}'", "job_id") from None
    if not png:
        raise not_found("this job has no plot (submit it with plot=true)", "job_id")
    return Response(base64.b64decode(png), media_type="image/png")


@router.delete(
    "/{job_id}",
    response_model=JobInfo,
    dependencies=[AuthDep],
    summary="Cancel a queued/running job; delete a finished one and its result",
)
def cancel_job(job_id: str, state: StateDep, caller: CallerDep) -> JobInfo:
    check_job_owner(state, job_id, caller)  # other callers' jobs: admin scope
    try:
        return state.jobs.delete(job_id)
    except JobNotFound:
        raise not_found(f"unknown job '{job_id}'", "job_id") from None
