"""The jobs' records in SQLite: one row per job (``jobs``) and its compact result
(``job_results``), read and written only here.

The scheduler (service/jobs/scheduler.py) keeps queued and running jobs in memory and persists
every state change through :class:`JobRepository`; finished jobs live only in the database.
"""

from __future__ import annotations

import json
import sqlite3
from typing import Any

from api_schemas.jobs import JobCost, JobInfo
from api_schemas.paths import API_PREFIX
from service.db import Database, utcnow
from service.jobs.retention import FinishedJob

FINISHED_STATES = ("succeeded", "failed", "cancelled")


class JobNotFound(Exception):
    """No job with this id (never submitted, or deleted)."""


class JobNotFinished(Exception):
    """The job has no result yet (its state is the message)."""


def result_url(job_id: str) -> str:
    """Where a succeeded job's result is read."""
    return f"{API_PREFIX}/jobs/{job_id}/result"


class JobRepository:
    """Every SQL statement on the ``jobs`` and ``job_results`` tables."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def interrupt_unfinished(self) -> int:
        """Mark the jobs a previous process left queued or running as failed ("interrupted by a
        restart"); the number marked."""
        rows = self.db.query("SELECT id FROM jobs WHERE state IN ('queued', 'running')")
        for row in rows:
            self.finish(
                row["id"],
                None,
                None,
                state="failed",
                error="interrupted by a restart",
                finished_at=utcnow(),
            )
        return len(rows)

    def insert(
        self,
        job_id: str,
        kind: str,
        robot_id: str | None,
        request: dict[str, Any],
        *,
        submitted_at: str | None = None,
        caller: str | None = None,
        cost: str | None = None,
    ) -> str:
        """A new queued job; its submission time (ISO 8601)."""
        now = submitted_at or utcnow()
        with self.db.transaction() as cur:
            cur.execute(
                "INSERT INTO jobs (id, kind, robot_id, state, submitted_at, request, caller, cost) "
                "VALUES (?, ?, ?, 'queued', ?, ?, ?, ?)",
                (job_id, kind, robot_id, now, json.dumps(request), caller, cost),
            )
        return now

    def mark_running(self, job_id: str, started_at: str) -> bool:
        """A queued job's row becomes running; a row already finished stays as it is (its
        terminal state may be stored before the worker's start report is handled). True if the
        row changed."""
        with self.db.transaction() as cur:
            cur.execute(
                "UPDATE jobs SET state = 'running', started_at = ? "
                "WHERE id = ? AND state = 'queued'",
                (started_at, job_id),
            )
            return bool(cur.rowcount)

    def row(self, job_id: str) -> sqlite3.Row | None:
        """The job's row, or None."""
        rows = self.db.query("SELECT * FROM jobs WHERE id = ?", (job_id,))
        return rows[0] if rows else None

    def finish(self, job_id: str, encoding: str | None, data: bytes | None, **fields: Any) -> None:
        """Store a terminal state and (for a success) the encoded result in one transaction."""
        cols = ", ".join(f"{k} = ?" for k in fields)
        with self.db.transaction() as cur:
            if data is not None:
                cur.execute(
                    "INSERT OR REPLACE INTO job_results (job_id, encoding, data) VALUES (?, ?, ?)",
                    (job_id, encoding, data),
                )
            if fields:
                cur.execute(
                    f"UPDATE jobs SET {cols} WHERE id = ?",  # noqa: S608
                    (*fields.values(), job_id),
                )

    def result(self, job_id: str) -> tuple[str, bytes] | None:
        """(encoding, data) of a stored result, or ('json', text) of a row from before results
        had their own table, or None."""
        rows = self.db.query("SELECT encoding, data FROM job_results WHERE job_id = ?", (job_id,))
        if rows:
            return str(rows[0]["encoding"]), bytes(rows[0]["data"])
        legacy = self.db.query(
            "SELECT result FROM jobs WHERE id = ? AND result IS NOT NULL", (job_id,)
        )
        if legacy:
            return "json", str(legacy[0]["result"]).encode()
        return None

    def delete(self, job_ids: list[str]) -> int:
        """Delete jobs and their results (one transaction), give the pages back; the number
        deleted."""
        if not job_ids:
            return 0
        with self.db.transaction() as cur:
            n = 0
            for job_id in job_ids:
                n += cur.execute("DELETE FROM jobs WHERE id = ?", (job_id,)).rowcount
        if n:
            self.db.reclaim()
        return n

    def finished(self) -> list[FinishedJob]:
        """Every finished job with its finish time and result size (what retention weighs)."""
        rows = self.db.query(
            "SELECT id, finished_at, result_bytes FROM jobs WHERE state IN (?, ?, ?)",
            FINISHED_STATES,
        )
        return [
            FinishedJob(r["id"], r["finished_at"] or "", int(r["result_bytes"] or 0)) for r in rows
        ]

    def newest_ids(self, robot_id: str | None, limit: int, viewer: str | None) -> list[str]:
        """Ids of the newest jobs (of ``robot_id``); with ``viewer`` (an owner key,
        service/security/callers.py) without the jobs of other named tokens."""
        where: list[str] = []
        params: list[Any] = []
        if robot_id is not None:
            where.append("robot_id = ?")
            params.append(robot_id)
        if viewer is not None:
            where.append("(caller IS NULL OR substr(caller, 1, 3) != 'id:' OR caller = ?)")
            params.append(viewer)
        sql = "SELECT id FROM jobs" + (" WHERE " + " AND ".join(where) if where else "")
        rows = self.db.query(sql + " ORDER BY submitted_at DESC LIMIT ?", (*params, limit))
        return [str(r["id"]) for r in rows]

    def info(self, job_id: str) -> JobInfo:
        """A finished (or interrupted) job's record; :class:`JobNotFound` if there is none."""
        row = self.row(job_id)
        if row is None:
            raise JobNotFound(job_id)
        state = row["state"]
        cost = JobCost.model_validate_json(row["cost"]) if row["cost"] else None
        return JobInfo(
            id=row["id"],
            kind=row["kind"],
            robot_id=row["robot_id"],
            state=state,
            progress=1.0 if state == "succeeded" else float(row["progress"]),
            eta_s=None,
            submitted_at=row["submitted_at"],
            started_at=row["started_at"],
            finished_at=row["finished_at"],
            error=row["error"],
            cost=cost,
            result_bytes=int(row["result_bytes"] or 0) if state == "succeeded" else None,
            result_url=result_url(row["id"]) if state == "succeeded" else None,
        )
