"""Who acted: an append-only audit trail of mutating requests and stream opens/closes.

Each entry names the actor (the token's name: ``cdpr-token`` for the configured token,
``local`` without any token, ``anonymous`` for a refused caller without credentials), the
action (``POST /robots``, ``stream.open``, ``stream.close``, …), the robot, the HTTP status
(or the websocket close code) and a small ``detail`` object. It is listed by the admin route
``GET /api/v1/audit`` and is the "who" of the model-version trail.

Two ways in, by what is at stake:

* :meth:`AuditLog.commit` — an acknowledged change (every audited HTTP route that answered):
  written and committed (``synchronous=FULL``) *before* the answer leaves the server
  (service/security/auth.py holds the response until it returns). A process killed at any point has
  therefore recorded every change a client saw acknowledged; when the write fails the client
  gets a 500 instead of the acknowledgement. Blocking: call it off the event loop.
* :meth:`AuditLog.record` — events that acknowledge no change (refused requests, stream opens,
  closes and refusals): a bounded queue to one writer thread, so the stream never waits on
  SQLite; a full queue drops the entry and counts it in :attr:`AuditLog.dropped`.

:meth:`AuditLog.entries` flushes the queue first, so a listing sees every action recorded before
it. Every text field (the action with its path, the robot id, the detail) is masked with
service/security/redact.py before it is stored, plus any literal credential the caller presented
(``mask=``), so a token that appears in a path (``DELETE /tokens/<a token>``) is never stored.
The table keeps the newest ``max_rows`` entries (bounded resources).
"""

from __future__ import annotations

import json
import logging
import queue
import sqlite3
import threading
from dataclasses import dataclass, field
from typing import Any

from service.db import Database, utcnow
from service.security.redact import MASK, redact
from service.security.tokens import Identity

log = logging.getLogger("cdpr.audit")

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS audit_log (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        ts TEXT NOT NULL,
        actor TEXT NOT NULL,
        token_id TEXT,
        action TEXT NOT NULL,
        robot_id TEXT,
        status INTEGER,
        detail TEXT NOT NULL DEFAULT '{}'
    )""",
    "CREATE INDEX IF NOT EXISTS audit_by_actor ON audit_log (actor, id)",
    "CREATE INDEX IF NOT EXISTS audit_by_robot ON audit_log (robot_id, id)",
)
_QUEUE_MAX = 10_000
_PRUNE_EVERY = 500


@dataclass(frozen=True)
class AuditEntry:
    id: int
    ts: str
    actor: str
    token_id: str | None
    action: str
    robot_id: str | None
    status: int | None
    detail: dict[str, Any] = field(default_factory=dict)


class AuditLog:
    """The audit table of one database, written by a background thread."""

    def __init__(self, db: Database, max_rows: int = 100_000) -> None:
        self.db = db
        self.max_rows = max_rows
        self.dropped = 0
        self._queue: queue.Queue[tuple[Any, ...] | threading.Event] = queue.Queue(_QUEUE_MAX)
        self._writer: threading.Thread | None = None
        self._start_lock = threading.Lock()
        self._written = 0
        with db.transaction() as cur:
            for statement in SCHEMA:
                cur.execute(statement)

    @staticmethod
    def _row(
        identity: Identity,
        action: str,
        robot_id: str | None,
        status: int | None,
        detail: dict[str, Any],
        mask: tuple[str, ...],
    ) -> tuple[Any, ...]:
        """The stored row, every text field masked (the module docstring)."""

        def clean(text: str) -> str:
            for secret in mask:
                if len(secret) >= 4:
                    text = text.replace(secret, MASK)
            return redact(text)

        return (
            utcnow(),
            identity.name,
            identity.token_id,
            clean(action),
            None if robot_id is None else clean(robot_id),
            status,
            clean(json.dumps(detail, default=str)),
        )

    def record(
        self,
        identity: Identity,
        action: str,
        *,
        robot_id: str | None = None,
        status: int | None = None,
        mask: tuple[str, ...] = (),
        **detail: Any,
    ) -> None:
        """Queue one entry that acknowledges no change (never blocks, never raises)."""
        self._ensure_writer()
        row = self._row(identity, action, robot_id, status, detail, mask)
        try:
            self._queue.put_nowait(row)
        except queue.Full:
            self.dropped += 1
            log.warning(
                "audit queue full: entry dropped", extra={"action": action, "actor": identity.name}
            )

    def commit(
        self,
        identity: Identity,
        action: str,
        *,
        robot_id: str | None = None,
        status: int | None = None,
        mask: tuple[str, ...] = (),
        **detail: Any,
    ) -> None:
        """Write one entry of an acknowledged change now, in its own committed transaction
        (blocking: a few ms with the fsync; call it off the event loop).

        Raises:
            sqlite3.Error: the entry is not stored (the caller must not acknowledge).
        """
        self._insert([self._row(identity, action, robot_id, status, detail, mask)])

    def flush(self, timeout: float = 10.0) -> None:
        """Wait until every entry queued so far is in the table."""
        if self._writer is None:
            return
        done = threading.Event()
        self._queue.put(done, timeout=timeout)
        done.wait(timeout)

    def entries(
        self,
        *,
        actor: str | None = None,
        robot_id: str | None = None,
        action: str | None = None,
        before_id: int | None = None,
        limit: int = 100,
    ) -> list[AuditEntry]:
        """Newest first, filtered; ``before_id`` pages backwards."""
        self.flush()
        where: list[str] = []
        params: list[Any] = []
        for column, value in (("actor", actor), ("robot_id", robot_id)):
            if value is not None:
                where.append(f"{column} = ?")
                params.append(value)
        if action is not None:
            where.append("substr(action, 1, ?) = ?")
            params.extend([len(action), action])
        if before_id is not None:
            where.append("id < ?")
            params.append(before_id)
        sql = "SELECT * FROM audit_log"
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY id DESC LIMIT ?"
        rows = self.db.query(sql, (*params, limit))
        return [
            AuditEntry(
                id=int(r["id"]),
                ts=r["ts"],
                actor=r["actor"],
                token_id=r["token_id"],
                action=r["action"],
                robot_id=r["robot_id"],
                status=r["status"],
                detail=json.loads(r["detail"]),
            )
            for r in rows
        ]

    # -- writer ---------------------------------------------------------------------------------
    def _ensure_writer(self) -> None:
        if self._writer is not None:
            return
        with self._start_lock:
            if self._writer is None:
                self._writer = threading.Thread(
                    target=self._write_loop, daemon=True, name="cdpr-audit-writer"
                )
                self._writer.start()

    def _write_loop(self) -> None:
        while True:
            item = self._queue.get()
            batch: list[tuple[Any, ...]] = []
            events: list[threading.Event] = []
            while True:
                if isinstance(item, threading.Event):
                    events.append(item)
                else:
                    batch.append(item)
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
            try:
                if batch:
                    self._insert(batch)
            except sqlite3.ProgrammingError:  # the database was closed: the app stopped
                for e in events:
                    e.set()
                return
            except sqlite3.Error as exc:
                log.error("audit write failed", extra={"error": str(exc), "entries": len(batch)})
            for e in events:
                e.set()

    def _insert(self, batch: list[tuple[Any, ...]]) -> None:
        with self.db.transaction() as cur:
            cur.executemany(
                "INSERT INTO audit_log (ts, actor, token_id, action, robot_id, "
                "status, detail) VALUES (?, ?, ?, ?, ?, ?, ?)",
                batch,
            )
            with self._start_lock:  # the writer thread and committing requests
                self._written += len(batch)
                prune = self._written >= _PRUNE_EVERY
                if prune:
                    self._written = 0
            if prune:
                cur.execute(
                    "DELETE FROM audit_log WHERE id <= (SELECT MAX(id) FROM audit_log) - ?",
                    (self.max_rows,),
                )


__all__ = ["AuditEntry", "AuditLog"]
