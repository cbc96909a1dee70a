"""Typed FastAPI dependencies: state, settings, robot record, authentication."""

from __future__ import annotations

import hmac
import ipaddress
from typing import Annotated

from fastapi import Depends, Path, Request
from starlette.requests import HTTPConnection

from service.errors import ServiceError
from service.registry import RobotRecord
from service.state import AppState


def get_state(conn: HTTPConnection) -> AppState:
    state: AppState = conn.app.state.cdpr
    return state


StateDep = Annotated[AppState, Depends(get_state)]


def get_record(state: StateDep, robot_id: Annotated[str, Path(max_length=64)]) -> RobotRecord:
    return state.registry.get(robot_id)


RobotDep = Annotated[RobotRecord, Depends(get_record)]


def _server_is_public(conn: HTTPConnection) -> bool:
    server = conn.scope.get("server")
    if not server:
        return False
    try:
        return not ipaddress.ip_address(str(server[0])).is_loopback
    except ValueError:
        return False  # in-process transports ('testserver')


def check_token(conn: HTTPConnection, state: AppState, allow_query: bool = False) -> None:
    """Raise 401 unless the bearer token matches (constant-time compare).

    Without a configured token the server only serves loopback: a request that arrived on a
    non-loopback address is refused (403)."""
    expected = state.token
    if expected is None:
        if _server_is_public(conn):
            raise ServiceError(403, "forbidden",
                               "no token configured: mutations are refused off loopback")
        return
    supplied = ""
    header = conn.headers.get("authorization", "")
    if header[:7].lower() == "bearer ":
        supplied = header[7:].strip()
    elif allow_query:
        supplied = conn.query_params.get("token", "")
    if not supplied or not hmac.compare_digest(supplied.encode(), expected.encode()):
        raise ServiceError(401, "unauthorized", "a valid bearer token is required",
                           headers={"WWW-Authenticate": "Bearer"})


def require_token(request: Request, state: StateDep) -> None:
    check_token(request, state)


AuthDep = Depends(require_token)
