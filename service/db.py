"""SQLite persistence (stdlib ``sqlite3``, WAL mode, explicit transactions).

Tables: robots (versioned definitions with provenance), robot_ids (the last version ever
issued per id: versions, hence ETags, never repeat for an id, also after a DELETE), jobs (state,
cost, caller), job_results (compressed result blobs, service/jobs/store.py), calibrations,
estimation_sessions (with their owner); ``schema_version`` records the applied migrations,
applied in order at open.
Every write is one ``BEGIN IMMEDIATE … COMMIT`` transaction with ``synchronous=FULL``: a process
killed mid-write leaves either the old or the new state, never a torn one.

Disk is given back: the file uses ``auto_vacuum=INCREMENTAL`` (set, with one ``VACUUM``, on a file
created without it) and :meth:`Database.reclaim` returns the free pages and truncates the WAL after
deletes.
"""

from __future__ import annotations

import os
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

MIGRATIONS: tuple[str, ...] = (
    # 1: robots and jobs
    """
    CREATE TABLE robots (
        id TEXT NOT NULL,
        version INTEGER NOT NULL,
        name TEXT NOT NULL,
        definition TEXT NOT NULL,
        sha256 TEXT NOT NULL,
        created_at TEXT NOT NULL,
        provenance TEXT NOT NULL DEFAULT '{}',
        PRIMARY KEY (id, version)
    );
    CREATE TABLE jobs (
        id TEXT PRIMARY KEY,
        kind TEXT NOT NULL,
        robot_id TEXT,
        state TEXT NOT NULL,
        progress REAL NOT NULL DEFAULT 0,
        submitted_at TEXT NOT NULL,
        started_at TEXT,
        finished_at TEXT,
        request TEXT NOT NULL DEFAULT '{}',
        result TEXT,
        error TEXT
    );
    """,
    # 2: calibration results and estimation sessions
    """
    CREATE TABLE calibrations (
        id TEXT PRIMARY KEY,
        robot_id TEXT NOT NULL,
        robot_version INTEGER NOT NULL,
        job_id TEXT,
        created_at TEXT NOT NULL,
        result TEXT NOT NULL
    );
    CREATE TABLE estimation_sessions (
        id TEXT PRIMARY KEY,
        robot_id TEXT NOT NULL,
        robot_version INTEGER NOT NULL,
        created_at TEXT NOT NULL,
        updated_at TEXT NOT NULL,
        samples INTEGER NOT NULL DEFAULT 0,
        config TEXT NOT NULL DEFAULT '{}',
        state TEXT NOT NULL DEFAULT '{}'
    );
    CREATE INDEX jobs_by_robot ON jobs (robot_id);
    CREATE INDEX calibrations_by_robot ON calibrations (robot_id);
    """,
    # 3: the samples of a streaming estimation session (replayed to rebuild its state)
    """
    CREATE TABLE estimation_samples (
        session_id TEXT NOT NULL REFERENCES estimation_sessions (id) ON DELETE CASCADE,
        seq INTEGER NOT NULL,
        sample TEXT NOT NULL,
        PRIMARY KEY (session_id, seq)
    );
    """,
    # 4: bounded resources: compressed job results apart from the job rows (listing jobs never
    # reads a blob), job cost and caller, and the last version per robot id (no version reuse)
    """
    CREATE TABLE job_results (
        job_id TEXT PRIMARY KEY REFERENCES jobs (id) ON DELETE CASCADE,
        encoding TEXT NOT NULL,
        data BLOB NOT NULL
    );
    ALTER TABLE jobs ADD COLUMN result_bytes INTEGER NOT NULL DEFAULT 0;
    ALTER TABLE jobs ADD COLUMN cost TEXT;
    ALTER TABLE jobs ADD COLUMN caller TEXT;
    UPDATE jobs SET result_bytes = COALESCE(LENGTH(result), 0);
    CREATE INDEX jobs_by_state_finished ON jobs (state, finished_at);
    CREATE TABLE robot_ids (
        id TEXT PRIMARY KEY,
        last_version INTEGER NOT NULL
    );
    INSERT INTO robot_ids (id, last_version) SELECT id, MAX(version) FROM robots GROUP BY id;
    """,
    # 5: estimation sessions belong to a caller (an owner key, service/security/callers.py: NULL
    # for the
    # sessions created before, admin's only) and are deleted by age and count (retention)
    """
    ALTER TABLE estimation_sessions ADD COLUMN owner TEXT;
    CREATE INDEX sessions_by_updated ON estimation_sessions (updated_at);
    """,
)


def utcnow() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


class Database:
    """One connection shared by the app's threads behind a lock (SQLite serialises writers)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._conn = sqlite3.connect(
            str(path), check_same_thread=False, isolation_level=None, timeout=10.0
        )
        self._conn.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        if int(self._conn.execute("PRAGMA auto_vacuum").fetchone()[0]) != 2:
            # INCREMENTAL; takes effect on an existing file only after a VACUUM (once)
            self._conn.execute("PRAGMA auto_vacuum=INCREMENTAL")
            self._conn.execute("VACUUM")
        self._conn.execute("PRAGMA journal_mode=WAL")
        self._conn.execute("PRAGMA journal_size_limit=16777216")
        self._conn.execute("PRAGMA synchronous=FULL")
        self._conn.execute("PRAGMA foreign_keys=ON")
        self.migrate()

    # -- schema -------------------------------------------------------------------------
    @property
    def schema_version(self) -> int:
        with self._lock:
            row = self._conn.execute("SELECT MAX(version) AS v FROM schema_version").fetchone()
        return int(row["v"] or 0)

    def migrate(self) -> None:
        """Apply the pending migrations in order, each in its own transaction."""
        with self._lock:
            self._conn.execute(
                "CREATE TABLE IF NOT EXISTS schema_version "
                "(version INTEGER PRIMARY KEY, applied_at TEXT NOT NULL)"
            )
            current = self.schema_version
            for number, script in enumerate(MIGRATIONS, start=1):
                if number <= current:
                    continue
                with self.transaction() as cur:
                    for statement in script.split(";"):
                        if statement.strip():
                            cur.execute(statement)
                    cur.execute(
                        "INSERT INTO schema_version (version, applied_at) VALUES (?, ?)",
                        (number, utcnow()),
                    )

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Cursor]:
        """``BEGIN IMMEDIATE`` … ``COMMIT`` (rollback on error)."""
        with self._lock:
            cur = self._conn.cursor()
            cur.execute("BEGIN IMMEDIATE")
            try:
                yield cur
            except BaseException:
                cur.execute("ROLLBACK")
                raise
            else:
                cur.execute("COMMIT")

    def query(self, sql: str, params: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return list(self._conn.execute(sql, params).fetchall())

    def reclaim(self) -> None:
        """Give freed pages back to the file system (incremental vacuum) and truncate the WAL."""
        with self._lock:
            # executescript steps the pragma to completion (execute frees one page per step)
            self._conn.executescript("PRAGMA incremental_vacuum;")
            self._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()

    def size_bytes(self) -> int:
        """Bytes on disk: the database file plus its WAL (0 for ``:memory:``)."""
        if str(self.path) == ":memory:":
            return 0
        total = 0
        for suffix in ("", "-wal"):
            with suppress(OSError):
                total += os.path.getsize(f"{self.path}{suffix}")
        return total

    def close(self) -> None:
        with self._lock:
            self._conn.close()
