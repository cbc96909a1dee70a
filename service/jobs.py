"""Background jobs: submit -> id; progress (fraction, ETA); cancel; result.

Jobs run off the event loop in a process pool (``spawn`` context; default) or on a Dask cluster
when ``CDPR_DASK_SCHEDULER`` is set, so no job can stall a stream or ``/health``. A job function
is a module-level callable ``fn(payload, reporter) -> dict`` (JSON-able result). In the pool, the
reporter sends progress over a queue (read by a server thread) and reads cancellation from a
shared-memory table; pool workers exit by themselves when the server process dies. On Dask,
progress is 0 until the result arrives and cancellation cancels the future.
Every state change is persisted (``jobs`` table); jobs left queued or running by a previous
process are marked failed ("interrupted") at start-up.
"""

from __future__ import annotations

import contextlib
import json
import logging
import multiprocessing as mp
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from api_schemas.jobs import TERMINAL_STATES, JobInfo
from service.db import Database, utcnow
from service.metrics import Metrics

log = logging.getLogger("cdpr.jobs")

JobFunction = Callable[[dict[str, Any], "Reporter"], dict[str, Any]]


class JobCancelled(Exception):
    """Raised inside a job function when cancellation was requested."""


CANCEL_SLOTS = 1024


def job_key(job_id: str) -> int:
    """A 60-bit integer key of a job id (uuid4 hex) for the shared cancellation table."""
    return int(job_id[:15], 16) or 1


class Reporter:
    """Handed to a job function: ``progress(fraction)``, ``cancelled()``, ``check()``.

    In a pool worker, progress goes to a queue read by the server and cancellation is read from
    a shared-memory table; with neither (Dask, in-process), both are no-ops."""

    def __init__(self, job_id: str, queue: Any | None = None, cancels: Any | None = None) -> None:
        self.job_id = job_id
        self._queue = queue
        self._cancels = cancels
        self._key = job_key(job_id)
        self._last = 0.0
        self._last_cancel_check = 0.0
        self._cancelled = False
        self.started_at = time.time()

    def _put(self, fraction: float) -> None:
        if self._queue is not None:
            self._queue.put((self.job_id, fraction, self.started_at))

    def started(self) -> None:
        self._put(0.0)

    def progress(self, fraction: float) -> None:
        now = time.monotonic()
        if now - self._last > 0.05 or fraction >= 1.0:
            self._last = now
            self._put(max(0.0, min(1.0, float(fraction))))

    def cancelled(self) -> bool:
        if self._cancelled:
            return True
        now = time.monotonic()
        if self._cancels is not None and now - self._last_cancel_check > 0.01:
            self._last_cancel_check = now
            self._cancelled = self._key in self._cancels[:]
        return self._cancelled

    def is_set(self) -> bool:
        """CancelToken protocol (threading.Event-like) for the solvers."""
        return self.cancelled()

    def check(self) -> None:
        if self.cancelled():
            raise JobCancelled(self.job_id)


# Worker-process side (set by the pool initializer, one value per worker process).
_WORKER: dict[str, Any] = {}


def _worker_init(queue: Any, cancels: Any, parent_pid: int, nice: int = 0,
                 cpus: frozenset[int] | None = None) -> None:
    import os

    _WORKER["queue"] = queue
    _WORKER["cancels"] = cancels
    if cpus:  # off the stream's cores (CDPR_JOB_CPUS)
        from service.realtime import pin_current_thread

        pin_current_thread(cpus, "job worker")
    if nice > 0:
        # below the server's priority: on a loaded host the control stream wins the CPU
        with contextlib.suppress(OSError):
            os.nice(nice)

    start_parent_watchdog(parent_pid)


def start_parent_watchdog(parent_pid: int, period: float = 0.5) -> None:
    """In a child process: exit as soon as the server process ``parent_pid`` is gone (also
    after a SIGKILL, which runs no clean-up), checked every ``period`` seconds."""
    import os

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, daemon=True, name="parent-watchdog").start()


def _run_in_worker(fn: JobFunction, payload: dict[str, Any], job_id: str) -> dict[str, Any]:
    reporter = Reporter(job_id, _WORKER.get("queue"), _WORKER.get("cancels"))
    reporter.started()
    reporter.check()
    return fn(payload, reporter)


def _noop() -> int:
    import models.kinematics  # noqa: F401  (warm the import cache of the worker)

    return 0


@dataclass
class _Job:
    id: str
    kind: str
    robot_id: str | None
    submitted_at: str
    state: str = "queued"
    started_at: str | None = None
    finished_at: str | None = None
    error: str | None = None
    progress: float = 0.0
    t_started: float | None = None
    on_success: Callable[[dict[str, Any]], None] | None = None
    future: Future[dict[str, Any]] | Any | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)


class JobNotFound(Exception):
    pass


class JobNotFinished(Exception):
    pass


class JobRunner:
    def __init__(self, db: Database, metrics: Metrics, workers: int = 1,
                 dask_scheduler: str | None = None, nice: int = 10,
                 cpus: frozenset[int] | None = None) -> None:
        self.db = db
        self.cpus = cpus
        self.metrics = metrics
        self.workers = workers
        self.dask_scheduler = dask_scheduler
        self.nice = nice
        self._jobs: dict[str, _Job] = {}
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._queue: Any = None
        self._cancels: Any = None
        self._cancel_slot = 0
        self._reader: threading.Thread | None = None
        self._dask: Any = None

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> None:
        rows = self.db.query("SELECT id FROM jobs WHERE state IN ('queued', 'running')")
        for row in rows:
            self.db.update_job(row["id"], state="failed", error="interrupted by a restart",
                               finished_at=utcnow())
        if self.dask_scheduler:
            from distributed import Client

            self._dask = Client(self.dask_scheduler, timeout=10)
            log.info("jobs on dask", extra={"scheduler": self.dask_scheduler})
            return
        import os

        ctx = mp.get_context("spawn")
        self._queue = ctx.Queue()
        self._cancels = ctx.Array("q", CANCEL_SLOTS, lock=False)
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers, mp_context=ctx, initializer=_worker_init,
            initargs=(self._queue, self._cancels, os.getpid(), self.nice, self.cpus))
        for _ in range(self.workers):
            self._pool.submit(_noop)
        self._reader = threading.Thread(target=self._read_progress, daemon=True,
                                        name="job-progress")
        self._reader.start()

    def shutdown(self) -> None:
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            if job.state not in TERMINAL_STATES:
                self.cancel(job.id)
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._queue is not None:
            self._queue.put(None)
            if self._reader is not None:
                self._reader.join(timeout=5)
            self._queue.close()
            self._queue = None
        if self._dask is not None:
            self._dask.close()
            self._dask = None

    # -- API ----------------------------------------------------------------------------
    def submit(self, kind: str, robot_id: str | None, fn: JobFunction, payload: dict[str, Any],
               request: dict[str, Any],
               on_success: Callable[[str, dict[str, Any]], None] | None = None) -> JobInfo:
        """Queue ``fn(payload, reporter)``; ``on_success(job_id, result)`` runs (in a server
        thread) before the job is published as succeeded, e.g. to persist a domain record."""
        job_id = uuid.uuid4().hex
        submitted = self.db.insert_job(job_id, kind, robot_id, request)
        job = _Job(id=job_id, kind=kind, robot_id=robot_id, submitted_at=submitted,
                   on_success=None if on_success is None else
                   (lambda result: on_success(job_id, result)))
        with self._lock:
            self._jobs[job_id] = job
        self.metrics.jobs_running.inc()
        if self._dask is not None:
            fut = self._dask.submit(_run_in_worker, fn, payload, job_id, pure=False)
            job.future = fut
            fut.add_done_callback(lambda f: self._finish(job, f))
            self._mark_running(job)
        else:
            assert self._pool is not None, "job runner not started"
            fut2 = self._pool.submit(_run_in_worker, fn, payload, job_id)
            job.future = fut2
            fut2.add_done_callback(lambda f: self._finish(job, f))
        return self.info(job_id)

    def info(self, job_id: str) -> JobInfo:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            return self._info_from_db(job_id)
        eta: float | None = None
        if job.state == "running" and job.progress > 0 and job.t_started is not None:
            elapsed = time.time() - job.t_started
            eta = elapsed * (1.0 - job.progress) / job.progress
        return JobInfo(
            id=job.id, kind=job.kind, robot_id=job.robot_id, state=job.state,  # type: ignore[arg-type]
            progress=1.0 if job.state == "succeeded" else job.progress, eta_s=eta,
            submitted_at=job.submitted_at, started_at=job.started_at,
            finished_at=job.finished_at, error=job.error,
            result_url=f"/api/v1/jobs/{job.id}/result" if job.state == "succeeded" else None,
        )

    def list(self, robot_id: str | None = None, limit: int = 100) -> list[JobInfo]:
        if robot_id is None:
            rows = self.db.query("SELECT id FROM jobs ORDER BY submitted_at DESC LIMIT ?", (limit,))
        else:
            rows = self.db.query("SELECT id FROM jobs WHERE robot_id = ? "
                                 "ORDER BY submitted_at DESC LIMIT ?", (robot_id, limit))
        return [self.info(r["id"]) for r in rows]

    def result(self, job_id: str) -> tuple[JobInfo, dict[str, Any]]:
        info = self.info(job_id)
        if info.state != "succeeded":
            raise JobNotFinished(info.state)
        row = self.db.get_job(job_id)
        assert row is not None
        return info, json.loads(row["result"])

    def cancel(self, job_id: str) -> JobInfo:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            return self._info_from_db(job_id)
        if job.state in TERMINAL_STATES:
            return self.info(job_id)
        if self._cancels is not None:
            self._cancels[self._cancel_slot % CANCEL_SLOTS] = job_key(job_id)
            self._cancel_slot += 1
        fut = job.future
        if fut is not None and fut.cancel():
            self._set_terminal(job, "cancelled", None, None)
        return self.info(job_id)

    def wait(self, job_id: str, timeout: float | None = None) -> JobInfo:
        """Block until the job is terminal (tests and the in-process CLI)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            info = self.info(job_id)
            if info.state in TERMINAL_STATES:
                return info
            if deadline is not None and time.monotonic() > deadline:
                return info
            time.sleep(0.02)

    # -- internals ----------------------------------------------------------------------
    def _info_from_db(self, job_id: str) -> JobInfo:
        row = self.db.get_job(job_id)
        if row is None:
            raise JobNotFound(job_id)
        state = row["state"]
        return JobInfo(
            id=row["id"], kind=row["kind"], robot_id=row["robot_id"], state=state,
            progress=1.0 if state == "succeeded" else float(row["progress"]), eta_s=None,
            submitted_at=row["submitted_at"], started_at=row["started_at"],
            finished_at=row["finished_at"], error=row["error"],
            result_url=f"/api/v1/jobs/{row['id']}/result" if state == "succeeded" else None,
        )

    def _read_progress(self) -> None:
        while True:
            try:
                item = self._queue.get()
            except (EOFError, OSError, ValueError):
                return
            if item is None:
                return
            job_id, fraction, started = item
            with self._lock:
                job = self._jobs.get(job_id)
            if job is None:
                continue
            if job.state == "queued":
                job.t_started = float(started)
                self._mark_running(job)
            if job.state == "running":
                job.progress = float(fraction)

    def _mark_running(self, job: _Job) -> None:
        with job.lock:
            if job.state != "queued":
                return
            job.state = "running"
            job.started_at = utcnow()
        self.db.update_job(job.id, state="running", started_at=job.started_at)

    def _finish(self, job: _Job, fut: Any) -> None:
        if fut.cancelled():
            self._set_terminal(job, "cancelled", None, None)
            return
        exc = fut.exception()
        if exc is None:
            result = fut.result()
            if job.on_success is not None:
                try:
                    job.on_success(result)
                except Exception as hook_exc:
                    log.exception("job result hook failed", extra={"job_id": job.id})
                    self._set_terminal(job, "failed", None, f"storing the result: {hook_exc}")
                    return
            self._set_terminal(job, "succeeded", result, None)
        elif isinstance(exc, JobCancelled) or type(exc).__name__ == "JobCancelled":
            self._set_terminal(job, "cancelled", None, None)
        else:
            from service.errors import map_exception

            status, _code, message, fld = map_exception(exc)
            text = message if status < 500 else f"{type(exc).__name__}: {exc}"
            if fld:
                text = f"{fld}: {text}"
            log.warning("job failed", extra={"job_id": job.id, "kind": job.kind, "error": text})
            self._set_terminal(job, "failed", None, text)

    def _set_terminal(self, job: _Job, state: str, result: dict[str, Any] | None,
                      error: str | None) -> None:
        with job.lock:
            if job.state in TERMINAL_STATES:
                return
            if job.started_at is None:
                job.started_at = utcnow()
            job.finished_at = utcnow()
            job.error = error
            if state == "succeeded":
                job.progress = 1.0
            # persist first, then publish the terminal state
            self.db.update_job(job.id, state=state, result=result, error=error,
                               finished_at=job.finished_at, started_at=job.started_at,
                               progress=job.progress)
            job.state = state
        self.metrics.jobs.labels(job.kind, state).inc()
        self.metrics.jobs_running.dec()
