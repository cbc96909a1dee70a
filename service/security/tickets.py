"""Short-lived, single-use stream tickets: the browser's way to open a stream without putting
its token in a URL.

``POST /api/v1/stream-tickets {"robot_id": "rowc"}`` (``operate`` scope, token in the
``Authorization`` header) answers ``{"ticket": "cdprst_…", "expires_in_s": 10}``; the browser
then opens ``/api/v1/robots/rowc/stream?ticket=cdprst_…``. A ticket is good for one robot, one
stream open, within ``CDPR_STREAM_TICKET_TTL_S`` seconds; the stream runs as the identity that
asked for it (so revoking that token closes the stream too). A ticket in a log line or a
proxy's URL log is therefore worthless a few seconds later, and it is masked anyway.

Tickets live in SQLite (table ``stream_tickets``, only their SHA-256 is stored: a 256-bit random
secret needs no slow hash), so a ticket issued by the HTTP app is redeemed by the stream plane
process as well. Redemption is one ``UPDATE … WHERE used_at IS NULL`` in a write transaction:
two racing opens cannot both win.
"""

from __future__ import annotations

import hashlib
import secrets
import time

from service.db import Database
from service.security.scopes import Scope
from service.security.tokens import Identity

PREFIX = "cdprst_"
MAX_OUTSTANDING = 10_000  # unexpired tickets in the table (bounded resources)

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS stream_tickets (
        hash TEXT PRIMARY KEY,
        robot_id TEXT NOT NULL,
        actor TEXT NOT NULL,
        kind TEXT NOT NULL,
        token_id TEXT,
        secret_version INTEGER NOT NULL DEFAULT 0,
        scopes TEXT NOT NULL,
        expires_at REAL NOT NULL,
        used_at REAL
    )""",
)


class TicketError(Exception):
    """No ticket can be issued ('limit') or the ticket cannot be redeemed ('invalid')."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def _now() -> float:
    """Wall-clock time [s] (shared by processes; one place for tests to move)."""
    return time.time()


def _digest(ticket: str) -> str:
    return hashlib.sha256(ticket.encode()).hexdigest()


class TicketBook:
    """Issue and redeem stream tickets in ``db`` (TTL ``ttl_s`` seconds)."""

    def __init__(self, db: Database, ttl_s: float = 10.0) -> None:
        self.db = db
        self.ttl_s = ttl_s
        with db.transaction() as cur:
            for statement in SCHEMA:
                cur.execute(statement)

    def issue(self, identity: Identity, robot_id: str) -> tuple[str, float]:
        """(ticket, expires_in_s) for one stream on ``robot_id`` as ``identity``."""
        ticket = PREFIX + secrets.token_urlsafe(32)
        now = _now()
        with self.db.transaction() as cur:
            cur.execute("DELETE FROM stream_tickets WHERE expires_at < ?", (now - 60.0,))
            (outstanding,) = cur.execute(
                "SELECT COUNT(*) FROM stream_tickets WHERE used_at IS NULL AND expires_at >= ?",
                (now,),
            ).fetchone()
            if outstanding >= MAX_OUTSTANDING:
                raise TicketError(
                    "limit",
                    f"{outstanding} unused stream tickets outstanding; try again in a few seconds",
                )
            cur.execute(
                "INSERT INTO stream_tickets (hash, robot_id, actor, kind, token_id, "
                "secret_version, scopes, expires_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    _digest(ticket),
                    robot_id,
                    identity.name,
                    identity.kind,
                    identity.token_id,
                    identity.secret_version,
                    ",".join(identity.scope_names),
                    now + self.ttl_s,
                ),
            )
        return ticket, self.ttl_s

    def redeem(self, ticket: str, robot_id: str) -> Identity:
        """The identity behind ``ticket``, which is used up by this call.

        Raises:
            TicketError('invalid'): unknown, already used, expired, or for another robot
                (one message for all four: a prober learns nothing).
        """
        now = _now()
        with self.db.transaction() as cur:
            row = cur.execute(
                "SELECT * FROM stream_tickets WHERE hash = ?", (_digest(ticket),)
            ).fetchone()
            ok = (
                row is not None
                and row["used_at"] is None
                and row["expires_at"] >= now
                and row["robot_id"] == robot_id
            )
            if row is not None:
                cur.execute(
                    "UPDATE stream_tickets SET used_at = ? WHERE hash = ? AND used_at IS NULL",
                    (now, row["hash"]),
                )
                ok = ok and cur.rowcount == 1
        if not ok or row is None:
            raise TicketError("invalid", "the stream ticket is invalid, used or expired")
        scopes = frozenset(Scope(s) for s in str(row["scopes"]).split(",") if s)
        return Identity(
            str(row["actor"]),
            scopes,
            kind=row["kind"],
            token_id=row["token_id"],
            secret_version=int(row["secret_version"]),
        )


__all__ = ["PREFIX", "TicketBook", "TicketError"]
