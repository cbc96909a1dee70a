"""Typed FastAPI dependencies: state, settings, robot record, the caller's identity.

Authentication and scopes are enforced for every route by service/security/auth.py's middleware (the
scope of each route: service/security/scopes.py). :data:`AuthDep` stays on the mutating routes as a
second line: it re-checks when the middleware did not run (an app built without it).
"""

from __future__ import annotations

import asyncio
from dataclasses import replace
from typing import Annotated

from fastapi import Depends, Path, Request, Response, params
from starlette.concurrency import run_in_threadpool
from starlette.requests import HTTPConnection

from api_schemas.errors import ErrorCode
from api_schemas.paths import API_PREFIX
from service.errors import ServiceError, not_found
from service.model_state import ActiveModel
from service.registry import RobotRecord
from service.security.auth import authorize_sync, caller_of
from service.security.callers import may_access
from service.security.scopes import route_rule
from service.security.tokens import ANONYMOUS, Identity
from service.state import AppState
from solvers.capabilities import require


async def get_state(conn: HTTPConnection) -> AppState:
    """The app's state (``async``: an attribute read costs no thread-pool hop)."""
    state: AppState = conn.app.state.cdpr
    return state


StateDep = Annotated[AppState, Depends(get_state)]


#: response header naming the model that computed an answer (service/model_state.py)
MODEL_HEADER = "X-CDPR-Model"


RobotIdPath = Annotated[str, Path(max_length=64)]


async def get_record(state: StateDep, robot_id: RobotIdPath, response: Response) -> RobotRecord:
    """The robot's active model (:func:`active_record`), as a dependency."""
    return await active_record(state, robot_id, response)


async def active_record(state: AppState, robot_id: str, response: Response) -> RobotRecord:
    """The robot's active model (:func:`active_model`); the answer names it in the
    ``X-CDPR-Model`` header (``rowc@3+p2``)."""
    rec, tag = await active_model(state, robot_id)
    response.headers[MODEL_HEADER] = tag
    return rec


async def active_model(state: AppState, robot_id: str) -> tuple[RobotRecord, str]:
    """(the robot's active model, its tag): its newest version with the current payload
    folded into the platform. Read from memory when fresh; the database is asked (in the
    thread pool) at most every ``poll_s``."""
    active = state.models.cached(robot_id)
    if active is None:
        active = await _reread(state, robot_id)
    if active.payload is None:
        return active.record, active.tag
    return replace(active.record, robot=active.robot), active.tag


async def _reread(state: AppState, robot_id: str) -> ActiveModel:
    """``state.models.active(robot_id)`` in the thread pool, one re-read per robot at a time:
    the requests that find the model stale while it is re-read wait for that re-read. (Without
    it, concurrent clients each paid a thread-pool hop: with 8 of them, about every second
    request re-read the model, the hop costing more CPU than the solve.)"""
    loop = asyncio.get_running_loop()
    flight = state.rereads.get(robot_id)
    if flight is None or flight.get_loop() is not loop:
        flight = loop.create_task(run_in_threadpool(state.models.active, robot_id))
        state.rereads[robot_id] = flight

        def landed(done: asyncio.Task[ActiveModel]) -> None:
            if state.rereads.get(robot_id) is done:
                del state.rereads[robot_id]
            if not done.cancelled():
                done.exception()  # retrieved: every waiter may have gone (disconnects)

        flight.add_done_callback(landed)
    # shielded: a waiter that is cancelled (its client went away) leaves the re-read running
    return await asyncio.shield(flight)


RobotDep = Annotated[RobotRecord, Depends(get_record)]


def check_token(conn: HTTPConnection, state: AppState, allow_query: bool = False) -> Identity:
    """The caller's identity for this route, or raise 401/403 (service/security/auth.py decides).

    Without any token configured the server only serves loopback: a mutation that arrived on a
    non-loopback address is refused (403)."""

    known = caller_of(conn)
    if known is not None:
        return known
    method = "WEBSOCKET" if conn.scope["type"] == "websocket" else conn.scope["method"]
    path = conn.url.path.removeprefix(API_PREFIX)
    return authorize_sync(conn, state, route_rule(method, path), allow_query)


def require_token(request: Request, state: StateDep) -> None:
    check_token(request, state)


AuthDep = Depends(require_token)


def get_caller(conn: HTTPConnection) -> Identity:
    """Who is calling (:data:`service.security.tokens.ANONYMOUS` without credentials)."""

    return caller_of(conn) or ANONYMOUS


CallerDep = Annotated[Identity, Depends(get_caller)]


def check_job_owner(state: AppState, job_id: str, caller: Identity, *, read: bool = False) -> None:
    """Refuse ``caller`` another caller's job (service/security/callers.py ``may_access``).

    A job submitted with a named token belongs to that token's id: another caller gets 404 for
    a read (``read=True``: status, result, plot) and 403 for a change, unless it holds
    ``admin``. Jobs of unnamed callers stay open; jobs recorded under a bare name before owners
    were keyed by id are readable by all and changeable by ``admin``. Unknown jobs pass (the
    route answers 404)."""

    row = state.jobs.records.row(job_id)
    if row is None:
        return
    owner = row["caller"]
    if read and not (owner or "").startswith("id:"):
        return
    if may_access(owner, caller, shared_unnamed=True):
        return
    if read:
        raise not_found_job(job_id)
    raise ServiceError(
        ErrorCode.INSUFFICIENT_SCOPE,
        f"job '{job_id}' belongs to another caller: other callers' jobs need the 'admin' scope",
        "job_id",
    )


def not_found_job(job_id: str) -> Exception:

    return not_found(f"unknown job '{job_id}'", "job_id")


def requires(capability: str) -> params.Depends:
    """A route dependency: the robot's record, or 422 ``unsupported`` with the reason when the
    capability table (:mod:`solvers.capabilities`) refuses ``capability`` for this robot. It
    runs before the body is read, so a robot that cannot be asked learns it whatever it sent."""

    async def check(rec: RobotDep) -> RobotRecord:
        require(capability, rec.robot)
        return rec

    return Depends(check)
