"""Wire types of authentication: named tokens, stream tickets, the audit trail.

A token's secret appears on the wire exactly once, in :class:`TokenSecret` (the answer to
create and rotate); listings carry only :class:`TokenOut`.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

ScopeName = Literal["read", "operate", "configure", "admin"]


class TokenCreate(BaseModel):
    name: str = Field(
        pattern=r"^[a-z0-9][a-z0-9._-]{0,63}$",
        description="unique name, recorded in the audit trail",
    )
    scopes: list[ScopeName] = Field(min_length=1, max_length=4)


class TokenOut(BaseModel):
    id: str = Field(description="public id: the part of the token before the '.'")
    name: str
    scopes: list[str]
    created_at: str
    created_by: str | None = None
    rotated_at: str | None = None
    revoked_at: str | None = None
    active: bool


class TokenSecret(TokenOut):
    token: str = Field(description="the bearer token: shown once, store it now")


class TokenList(BaseModel):
    tokens: list[TokenOut]


class StreamTicketRequest(BaseModel):
    robot_id: str = Field(min_length=1, max_length=64)


class StreamTicket(BaseModel):
    ticket: str = Field(description="use once, as ?ticket=… on this robot's stream")
    robot_id: str
    expires_in_s: float


class AuditEntryOut(BaseModel):
    id: int
    ts: str
    actor: str = Field(description="the token's name (cdpr-token: the configured token)")
    token_id: str | None = None
    action: str = Field(description="'POST /robots', 'stream.open', 'stream.close', …")
    robot_id: str | None = None
    status: int | None = Field(default=None, description="HTTP status or websocket close code")
    detail: dict[str, Any] = Field(default_factory=dict)


class AuditList(BaseModel):
    entries: list[AuditEntryOut]


__all__ = [
    "AuditEntryOut",
    "AuditList",
    "ScopeName",
    "StreamTicket",
    "StreamTicketRequest",
    "TokenCreate",
    "TokenList",
    "TokenOut",
    "TokenSecret",
]
