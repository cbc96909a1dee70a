"""Persistence of estimation sessions, their samples and calibration results (SQLite, beside
service/db.py): the only module that spells the SQL of these tables.

Tables (service/db.py migrations 2, 3 and 5): ``estimation_sessions`` (one row per session:
robot id and version, JSON config, sample count, owner key), ``estimation_samples`` (one JSON
sample per row, ``seq`` 0.. in arrival order, replayed to rebuild a session after a restart) and
``calibrations`` (one JSON result per finished calibration job).

Retention (:meth:`EstimationStore.expired`): a session not updated for ``max_age_s`` is deleted
with its samples, and past ``max_count`` sessions the least recently updated go first (the
policy type of service/jobs/retention.py, without a byte limit).
"""

from __future__ import annotations

import json
import sqlite3
import uuid
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from service.db import Database, utcnow


@dataclass(frozen=True)
class SessionRetention:
    """Which sessions are kept: at most ``max_count``, none idle longer than ``max_age_s``."""

    max_count: int
    max_age_s: float  # [s] since the last update


@dataclass(frozen=True)
class SessionRow:
    """One estimation session as stored."""

    id: str
    robot_id: str
    robot_version: int
    created_at: str
    updated_at: str
    samples: int
    config: dict[str, Any]
    owner: str | None = None  # owner key (service/security/callers.py); None: created before owners

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> SessionRow:
        return cls(
            id=row["id"],
            robot_id=row["robot_id"],
            robot_version=int(row["robot_version"]),
            created_at=row["created_at"],
            updated_at=row["updated_at"],
            samples=int(row["samples"]),
            config=json.loads(row["config"]),
            owner=row["owner"],
        )


class EstimationStore:
    """Sessions and their samples."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def create(
        self, robot_id: str, robot_version: int, config: dict[str, Any], owner: str | None = None
    ) -> SessionRow:
        sid = uuid.uuid4().hex
        now = utcnow()
        with self.db.transaction() as cur:
            cur.execute(
                "INSERT INTO estimation_sessions (id, robot_id, robot_version, "
                "created_at, updated_at, config, owner) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (sid, robot_id, robot_version, now, now, json.dumps(config), owner),
            )
        return SessionRow(sid, robot_id, robot_version, now, now, 0, config, owner)

    def get(self, session_id: str) -> SessionRow | None:
        rows = self.db.query("SELECT * FROM estimation_sessions WHERE id = ?", (session_id,))
        return SessionRow.from_row(rows[0]) if rows else None

    def samples(self, session_id: str) -> Iterator[tuple[int, str]]:
        """(seq, raw JSON text) of every stored sample, in arrival order."""
        for row in self.db.query(
            "SELECT seq, sample FROM estimation_samples WHERE session_id = ? ORDER BY seq",
            (session_id,),
        ):
            yield int(row["seq"]), str(row["sample"])

    def append(self, session_id: str, samples: Sequence[dict[str, Any]]) -> tuple[int, str]:
        """Store ``samples`` after the existing ones: (new total, update time)."""
        now = utcnow()
        with self.db.transaction() as cur:
            start = int(
                cur.execute(
                    "SELECT samples FROM estimation_sessions WHERE id = ?", (session_id,)
                ).fetchone()[0]
            )
            cur.executemany(
                "INSERT INTO estimation_samples (session_id, seq, sample) VALUES (?, ?, ?)",
                [(session_id, start + k, json.dumps(s)) for k, s in enumerate(samples)],
            )
            total = start + len(samples)
            cur.execute(
                "UPDATE estimation_sessions SET samples = ?, updated_at = ? WHERE id = ?",
                (total, now, session_id),
            )
        return total, now

    def delete(self, session_id: str) -> bool:
        """Delete the session and (cascade) its samples; False when there was none."""
        with self.db.transaction() as cur:
            n = cur.execute("DELETE FROM estimation_sessions WHERE id = ?", (session_id,)).rowcount
        return bool(n)

    def expired(self, policy: SessionRetention, now: datetime | None = None) -> list[str]:
        """Delete the sessions ``policy`` drops (idle too long, or beyond the count, least
        recently updated first); their ids."""
        now = now or datetime.now(UTC)
        cutoff = (
            (now - timedelta(seconds=policy.max_age_s))
            .isoformat(timespec="milliseconds")
            .replace("+00:00", "Z")
        )
        with self.db.transaction() as cur:
            rows = cur.execute(
                "SELECT id FROM estimation_sessions WHERE updated_at < ? "
                "UNION SELECT id FROM (SELECT id FROM estimation_sessions "
                "ORDER BY updated_at DESC LIMIT -1 OFFSET ?)",
                (cutoff, policy.max_count),
            ).fetchall()
            ids = [str(r["id"]) for r in rows]
            cur.executemany("DELETE FROM estimation_sessions WHERE id = ?", [(i,) for i in ids])
        return ids


@dataclass(frozen=True)
class CalibrationRow:
    id: str
    robot_id: str
    robot_version: int
    job_id: str | None
    created_at: str
    result: dict[str, Any]


class CalibrationStore:
    """Results of finished calibration jobs."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def add(self, robot_id: str, robot_version: int, job_id: str, result: dict[str, Any]) -> None:
        with self.db.transaction() as cur:
            cur.execute(
                "INSERT INTO calibrations (id, robot_id, robot_version, job_id, "
                "created_at, result) VALUES (?, ?, ?, ?, ?, ?)",
                (uuid.uuid4().hex, robot_id, robot_version, job_id, utcnow(), json.dumps(result)),
            )

    def of_robot(self, robot_id: str) -> list[CalibrationRow]:
        rows = self.db.query(
            "SELECT * FROM calibrations WHERE robot_id = ? ORDER BY created_at", (robot_id,)
        )
        return [
            CalibrationRow(
                r["id"],
                r["robot_id"],
                int(r["robot_version"]),
                r["job_id"],
                r["created_at"],
                json.loads(r["result"]),
            )
            for r in rows
        ]
