"""Tokens, the audit trail (``admin`` scope) and stream tickets (``operate``).

Scopes are enforced by service/security/auth.py from service/security/scopes.py; the routes here
only act.
Token changes take effect at once in this process and within a poll period (0.5 s) in the
stream plane; a revoked or rotated token's open streams are closed (code 4401).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, status

from api_schemas.auth import (
    AuditEntryOut,
    AuditList,
    StreamTicket,
    StreamTicketRequest,
    TokenCreate,
    TokenList,
    TokenOut,
    TokenSecret,
)
from api_schemas.errors import ErrorCode
from service.deps import CallerDep, StateDep
from service.errors import ServiceError
from service.security.auth import security_of
from service.security.tickets import TicketError
from service.security.tokens import TokenInfo

router = APIRouter(tags=["security"])


def _out(info: TokenInfo) -> TokenOut:
    return TokenOut(
        id=info.id,
        name=info.name,
        scopes=list(info.scopes),
        created_at=info.created_at,
        created_by=info.created_by,
        rotated_at=info.rotated_at,
        revoked_at=info.revoked_at,
        active=info.active,
    )


def _secret(info: TokenInfo, token: str) -> TokenSecret:
    return TokenSecret(**_out(info).model_dump(), token=token)


@router.get("/tokens", response_model=TokenList, summary="Named tokens (never their secrets)")
def list_tokens(state: StateDep) -> TokenList:
    return TokenList(tokens=[_out(t) for t in security_of(state).tokens.list()])


@router.post(
    "/tokens",
    response_model=TokenSecret,
    status_code=status.HTTP_201_CREATED,
    summary="Create a named token; its secret is in this answer only",
)
def create_token(body: TokenCreate, state: StateDep, caller: CallerDep) -> TokenSecret:
    info, token = security_of(state).tokens.create(
        body.name, list(body.scopes), created_by=caller.name
    )
    return _secret(info, token)


@router.post(
    "/tokens/{name}/rotate",
    response_model=TokenSecret,
    summary="New secret for a token (the old one stops working, its streams close)",
)
def rotate_token(name: str, state: StateDep) -> TokenSecret:
    info, token = security_of(state).tokens.rotate(name)
    return _secret(info, token)


@router.delete(
    "/tokens/{name}",
    response_model=TokenOut,
    summary="Revoke a token now (its open streams are closed with code 4401)",
)
def revoke_token(name: str, state: StateDep) -> TokenOut:
    return _out(security_of(state).tokens.revoke(name))


@router.get(
    "/audit",
    response_model=AuditList,
    summary="Who acted: mutating requests and stream opens/closes, newest first",
)
def audit(
    state: StateDep,
    actor: str | None = None,
    robot_id: str | None = None,
    action: str | None = None,
    before_id: Annotated[int | None, Query(ge=1)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
) -> AuditList:
    entries = security_of(state).audit.entries(
        actor=actor, robot_id=robot_id, action=action, before_id=before_id, limit=limit
    )
    return AuditList(entries=[AuditEntryOut(**vars(e)) for e in entries])


@router.post(
    "/stream-tickets",
    response_model=StreamTicket,
    status_code=status.HTTP_201_CREATED,
    summary="A single-use ticket to open one robot's stream within seconds "
    "(keeps the token out of the URL)",
)
def stream_ticket(body: StreamTicketRequest, state: StateDep, caller: CallerDep) -> StreamTicket:
    state.registry.get(body.robot_id)  # 404 for an unknown robot
    try:
        ticket, ttl = security_of(state).tickets.issue(caller, body.robot_id)
    except TicketError as exc:
        raise ServiceError(
            ErrorCode.RATE_LIMITED, exc.message, headers={"Retry-After": "5"}
        ) from None
    return StreamTicket(ticket=ticket, robot_id=body.robot_id, expires_in_s=ttl)
