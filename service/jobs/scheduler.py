"""The job scheduler: submit -> id; progress (fraction, ETA); cancel; result.

Jobs run off the event loop in a process pool (``spawn`` context; default) or on a Dask cluster
when ``CDPR_DASK_SCHEDULER`` is set, so no job can stall a stream or ``/health``. A job function
is a module-level callable ``fn(payload, reporter) -> dict`` (JSON-able result; the worker side
is service/jobs/worker.py). In the pool, the reporter sends progress over a queue (read by a
server thread) and reads cancellation from a shared-memory table; pool workers exit by
themselves when the server process dies. On Dask, a job submitted with ``fanout=True``
(workspace maps) is driven from a server thread and its chunks run as separate Dask tasks
(service/jobs/fanout.py: progress from completed chunks, cancel drops the pending ones,
retries); any other job is one Dask task (progress 0 until it ends; cancel cancels the future).
Before a job goes to Dask, the workers' package version and source fingerprint must equal the
server's (service/jobs/cluster.py), else the job fails with a message saying so. Every state
change is persisted (service/jobs/repository.py); jobs left queued or running by a previous
process are marked failed ("interrupted") at start-up.

Bounded resources:

- memory: the runner holds only queued and running jobs; the worker encodes its result
  (service/jobs/store.py, compressed arrays) and the server stores the blob and forgets the job;
  ``GET …/result`` streams the JSON back from the blob;
- disk: finished jobs are deleted by the retention policy (service/jobs/retention.py: count, age,
  bytes; oldest finished first), checked after every job and every ``retention_sweep_s``;
  ``delete(job_id)`` of a finished job deletes it at once; freed pages go back to the file;
- queue: at most ``max_active`` queued + running jobs, ``max_active_per_caller`` per caller
  (service/security/callers.py); past either, :class:`QueueFull` (429 with ``Retry-After``);
- cost: every submission gets an estimate (poses, seconds; service/jobs/cost.py);
- a pool worker that dies (SIGKILL, OOM) fails its job ("job worker died") and the pool is rebuilt;
- shutdown: active jobs are cancelled, given ``shutdown_grace_s``, then marked cancelled
  ("interrupted by a server shutdown") and their workers terminated.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing as mp
import os
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from api_schemas.errors import ErrorCode
from api_schemas.jobs import TERMINAL_STATES, JobCost, JobInfo
from service.db import Database, utcnow
from service.errors import ServiceError, map_exception
from service.jobs.cluster import cluster_problem, worker_count
from service.jobs.cost import CostModel
from service.jobs.fanout import start_driven_job
from service.jobs.repository import JobNotFinished, JobNotFound, JobRepository, result_url
from service.jobs.retention import RetentionPolicy, expired
from service.jobs.store import ENCODING, decode_result, iter_result_json, result_field
from service.jobs.worker import (
    CANCEL_SLOTS,
    JobCancelled,
    JobFunction,
    ThreadReporter,
    job_key,
    run_in_worker,
    warm_worker,
    worker_init,
)
from service.metrics import Metrics

log = logging.getLogger("cdpr.jobs")


@dataclass
class _Job:
    id: str
    kind: str
    robot_id: str | None
    submitted_at: str
    caller: str = "-"
    cost: JobCost | None = None
    state: str = "queued"
    started_at: str | None = None
    finished_at: str | None = None
    error: str | None = None
    progress: float = 0.0
    t_started: float | None = None
    on_success: Callable[[dict[str, Any]], None] | None = None
    future: Future[bytes] | Any | None = None
    cancel_event: threading.Event | None = None  # set for jobs driven in a server thread
    lock: threading.Lock = field(default_factory=threading.Lock)


class QueueFull(ServiceError):
    """429: too many queued or running jobs (in total or for this caller)."""

    def __init__(self, message: str, retry_after_s: int) -> None:
        super().__init__(
            ErrorCode.QUEUE_FULL, message, "job", headers={"Retry-After": str(retry_after_s)}
        )
        self.retry_after_s = retry_after_s


@dataclass(frozen=True)
class JobLimits:
    max_active: int = 16  # queued + running jobs
    max_active_per_caller: int = 4
    shutdown_grace_s: float = 3.0  # [s] for cancelled jobs to stop at shutdown
    retention_sweep_s: float = 60.0  # [s] between retention checks (also after every job)


DEFAULT_POLICY = RetentionPolicy(max_count=200, max_age_s=7 * 86400.0, max_bytes=512 << 20)


class JobRunner:
    def __init__(
        self,
        db: Database,
        metrics: Metrics,
        workers: int = 1,
        dask_scheduler: str | None = None,
        nice: int = 10,
        cpus: frozenset[int] | None = None,
        *,
        limits: JobLimits | None = None,
        retention: RetentionPolicy | None = None,
        dask_task_poses: int = 262_144,
        dask_retries: int = 2,
        sched_idle: bool = False,
    ) -> None:
        self.db = db
        self.sched_idle = sched_idle
        self.records = JobRepository(db)
        self.cpus = cpus
        self.metrics = metrics
        self.workers = workers
        self.dask_scheduler = dask_scheduler
        self.nice = nice
        self.limits = limits or JobLimits()
        self.retention = retention or DEFAULT_POLICY
        self.costs = CostModel()
        self._jobs: dict[str, _Job] = {}  # queued and running only
        self._lock = threading.Lock()
        self._pool_lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._queue: Any = None
        self._cancels: Any = None
        self._cancel_slot = 0
        self._reader: threading.Thread | None = None
        self._sweeper: threading.Thread | None = None
        self._stop = threading.Event()
        self._dask: Any = None
        self.dask_task_poses = dask_task_poses
        self.dask_retries = dask_retries
        self._retention_lock = threading.Lock()
        #: more retention checks run by the same sweeper thread (estimation sessions)
        self.sweepers: list[Callable[[], object]] = []
        metrics.jobs_queued.set_function(lambda: self._count("queued"))
        metrics.jobs_running.set_function(lambda: self._count("running"))
        metrics.db_bytes.set_function(lambda: float(self.db.size_bytes()))

    @classmethod
    def from_settings(
        cls, db: Database, metrics: Metrics, settings: Any, cpus: frozenset[int] | None = None
    ) -> JobRunner:
        """A runner configured by :class:`service.settings.Settings` (workers, limits,
        retention)."""
        return cls(
            db,
            metrics,
            settings.job_workers,
            settings.dask_scheduler,
            settings.job_nice,
            cpus,
            limits=JobLimits(
                max_active=settings.max_active_jobs,
                max_active_per_caller=settings.max_active_jobs_per_caller,
                shutdown_grace_s=settings.job_shutdown_grace_s,
                retention_sweep_s=settings.job_retention_sweep_s,
            ),
            retention=RetentionPolicy(
                max_count=settings.job_retention_max_count,
                max_age_s=settings.job_retention_max_age_s,
                max_bytes=settings.job_retention_max_bytes,
            ),
            dask_task_poses=settings.dask_task_poses,
            dask_retries=settings.dask_retries,
            sched_idle=settings.job_sched_idle,
        )

    def _count(self, state: str) -> float:
        with self._lock:
            return float(sum(1 for j in self._jobs.values() if j.state == state))

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> None:
        self.records.interrupt_unfinished()
        self.enforce_retention()
        self._sweeper = threading.Thread(target=self._sweep, daemon=True, name="job-retention")
        self._sweeper.start()
        if self.dask_scheduler:
            from distributed import Client  # noqa: PLC0415 - optional or heavy, loaded on first use

            self._dask = Client(self.dask_scheduler, timeout=10, set_as_default=False)
            problem = self.cluster_problem()
            log.info(
                "jobs on dask", extra={"scheduler": self.dask_scheduler, "cluster": problem or "ok"}
            )
            if problem:
                log.error(problem)
            return
        ctx = mp.get_context("spawn")
        self._queue = ctx.Queue()
        self._cancels = ctx.Array("q", CANCEL_SLOTS, lock=False)
        self._new_pool()
        self._reader = threading.Thread(
            target=self._read_progress, daemon=True, name="job-progress"
        )
        self._reader.start()

    def _new_pool(self) -> None:
        ctx = mp.get_context("spawn")
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=ctx,
            initializer=worker_init,
            initargs=(
                self._queue,
                self._cancels,
                os.getpid(),
                self.nice,
                self.cpus,
                self.sched_idle,
            ),
        )
        for _ in range(self.workers):
            self._pool.submit(warm_worker)

    def _replace_broken_pool(self, broken: ProcessPoolExecutor | None) -> None:
        """Rebuild the pool after a worker died (a broken pool refuses every submission)."""
        with self._pool_lock:
            if self._pool is not broken or self._stop.is_set():
                return
            log.warning("a job worker died: rebuilding the process pool")
            if broken is not None:
                broken.shutdown(wait=False, cancel_futures=True)
            self._new_pool()

    def shutdown(self) -> None:
        """Cancel every active job, give them ``shutdown_grace_s``, mark what is left cancelled
        ("interrupted by a server shutdown") and stop the workers."""
        self._stop.set()
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            self.cancel(job.id)
        deadline = time.monotonic() + self.limits.shutdown_grace_s
        while time.monotonic() < deadline:
            with self._lock:
                if not self._jobs:
                    break
            time.sleep(0.02)
        with self._lock:
            left = list(self._jobs.values())
        for job in left:
            self._set_terminal(job, "cancelled", None, "interrupted by a server shutdown")
        if self._pool is not None:
            pool, self._pool = self._pool, None
            if left:  # a job that ignores its cancel flag must not hold the shutdown
                for proc in list(getattr(pool, "_processes", {}).values()):
                    with contextlib.suppress(Exception):
                        proc.terminate()
            with contextlib.suppress(Exception):
                pool.shutdown(wait=not left, cancel_futures=True)
        if self._queue is not None:
            self._queue.put(None)
            if self._reader is not None:
                self._reader.join(timeout=5)
            self._queue.close()
            self._queue = None
        if self._dask is not None:
            self._dask.close()
            self._dask = None

    def cluster_problem(self, timeout: float = 10.0) -> str | None:
        """Why the Dask cluster cannot take jobs (workers of another version, no answer within
        ``timeout`` [s]), or None (also None without Dask)."""
        if self._dask is None:
            return None

        return cluster_problem(self._dask, timeout)

    def cluster_workers(self, timeout: float = 10.0) -> int | None:
        """Workers of the Dask cluster (None without Dask; 0 without an answer in time)."""
        if self._dask is None:
            return None

        return worker_count(self._dask, timeout)

    # -- API ----------------------------------------------------------------------------
    def submit(
        self,
        kind: str,
        robot_id: str | None,
        fn: JobFunction,
        payload: dict[str, Any],
        request: dict[str, Any],
        on_success: Callable[[str, dict[str, Any]], None] | None = None,
        *,
        caller: str = "-",
        poses: int | None = None,
        fanout: bool = False,
    ) -> JobInfo:
        """Queue ``fn(payload, reporter)``; ``on_success(job_id, result)`` runs (in a server
        thread) before the job is published as succeeded, e.g. to persist a domain record.

        ``caller`` (service/security/callers.py) is who the per-caller queue limit counts; ``poses``
        sizes the cost estimate. ``fanout``: on Dask, ``fn`` runs in a server thread with
        ``payload["executor"]`` a DaskExecutor, so its chunks fan out over the cluster
        (service/jobs/fanout.py). Raises :class:`QueueFull` (429) past the queue limits."""
        job_id = uuid.uuid4().hex
        with self._lock:
            active = list(self._jobs.values())
            mine = sum(1 for j in active if j.caller == caller)
            if len(active) >= self.limits.max_active:
                raise QueueFull(
                    f"the job queue is full ({len(active)} queued or running jobs, "
                    f"limit {self.limits.max_active}): retry later",
                    self._retry_after(active),
                )
            if mine >= self.limits.max_active_per_caller:
                raise QueueFull(
                    f"this caller has {mine} queued or running jobs (limit "
                    f"{self.limits.max_active_per_caller}): retry later",
                    self._retry_after([j for j in active if j.caller == caller]),
                )
            cost = self._estimate(kind, poses, active)
            job = _Job(
                id=job_id,
                kind=kind,
                robot_id=robot_id,
                submitted_at=utcnow(),
                caller=caller,
                cost=cost,
                on_success=None
                if on_success is None
                else (lambda result: on_success(job_id, result)),
            )
            self._jobs[job_id] = job  # reserved under the lock: the limits are exact
        try:
            self.records.insert(
                job_id,
                kind,
                robot_id,
                request,
                submitted_at=job.submitted_at,
                caller=caller,
                cost=cost.model_dump_json(),
            )
            self._dispatch(job, fn, payload, fanout)
        except BaseException:
            with self._lock:
                self._jobs.pop(job_id, None)
            raise
        return self.info(job_id)

    def _dispatch(
        self, job: _Job, fn: JobFunction, payload: dict[str, Any], fanout: bool = False
    ) -> None:
        if self._dask is not None:
            problem = self.cluster_problem()
            if problem:
                self._set_terminal(job, "failed", None, problem)
                return
            if fanout:
                self._drive(job, fn, payload)
                return
            fut = self._dask.submit(run_in_worker, fn, payload, job.id, pure=False)
            job.future = fut
            fut.add_done_callback(lambda f: self._finish(job, f))
            self._mark_running(job)
            return
        for attempt in (0, 1):
            pool = self._pool
            assert pool is not None, "job runner not started"
            try:
                fut2 = pool.submit(run_in_worker, fn, payload, job.id)
            except BrokenProcessPool:
                if attempt:
                    raise
                self._replace_broken_pool(pool)
                continue
            job.future = fut2
            fut2.add_done_callback(lambda f: self._finish(job, f))
            return

    def _drive(self, job: _Job, fn: JobFunction, payload: dict[str, Any]) -> None:
        """A fanned-out job: ``fn`` in a server thread, its chunks on the cluster."""
        from solvers.workspace import DaskExecutor  # noqa: PLC0415 - loads scipy on first use

        def on_start(t: float) -> None:
            job.t_started = t
            self._mark_running(job)

        def on_progress(fraction: float) -> None:
            if job.state == "running":
                job.progress = fraction

        job.cancel_event = threading.Event()
        executor = DaskExecutor(
            client=self._dask, retries=self.dask_retries, task_poses=self.dask_task_poses
        )
        reporter = ThreadReporter(job.id, on_progress, job.cancel_event)
        fut = start_driven_job(job.id, fn, payload, executor, reporter, on_start)
        job.future = fut
        fut.add_done_callback(lambda f: self._finish(job, f))

    def _estimate(self, kind: str, poses: int | None, active: list[_Job]) -> JobCost:
        seconds = self.costs.estimate(kind, poses)
        ahead = sum(self._remaining_s(j) for j in active) / max(1, self.workers)
        return JobCost(
            poses=poses, estimated_s=seconds, queued_ahead=len(active), estimated_start_s=ahead
        )

    def _remaining_s(self, job: _Job) -> float:
        est = job.cost.estimated_s if job.cost is not None else 1.0
        if job.state == "running" and job.t_started is not None:
            elapsed = time.time() - job.t_started
            if job.progress > 0:
                return elapsed * (1.0 - job.progress) / job.progress
            return max(0.0, est - elapsed)
        return est

    def _retry_after(self, jobs: list[_Job]) -> int:
        """Seconds until the first of ``jobs`` should be done (at least 1, at most 600)."""
        soonest = min((self._remaining_s(j) for j in jobs), default=1.0)
        return int(max(1, min(600, math.ceil(soonest))))

    def info(self, job_id: str) -> JobInfo:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            return self.records.info(job_id)
        eta: float | None = None
        if job.state == "running" and job.progress > 0 and job.t_started is not None:
            elapsed = time.time() - job.t_started
            eta = elapsed * (1.0 - job.progress) / job.progress
        return JobInfo(
            id=job.id,
            kind=job.kind,
            robot_id=job.robot_id,
            state=job.state,  # type: ignore[arg-type]
            progress=1.0 if job.state == "succeeded" else job.progress,
            eta_s=eta,
            submitted_at=job.submitted_at,
            started_at=job.started_at,
            finished_at=job.finished_at,
            error=job.error,
            cost=job.cost,
            result_url=result_url(job.id) if job.state == "succeeded" else None,
        )

    def list(
        self, robot_id: str | None = None, limit: int = 100, viewer: str | None = None
    ) -> list[JobInfo]:
        """The newest jobs (of ``robot_id``); with ``viewer`` (an owner key,
        service/security/callers.py) without the jobs of other named tokens."""
        out: list[JobInfo] = []
        for job_id in self.records.newest_ids(robot_id, limit, viewer):
            with contextlib.suppress(JobNotFound):  # deleted meanwhile
                out.append(self.info(job_id))
        return out

    def _stored(self, job_id: str) -> tuple[JobInfo, tuple[str, bytes]]:
        info = self.info(job_id)
        if info.state != "succeeded":
            raise JobNotFinished(info.state)
        stored = self.records.result(job_id)
        if stored is None:
            raise JobNotFound(job_id)
        return info, stored

    def result(self, job_id: str) -> tuple[JobInfo, dict[str, Any]]:
        """The whole result dict (small results; the REST route streams instead)."""
        info, (encoding, data) = self._stored(job_id)
        return info, decode_result(encoding, data)

    def result_stream(self, job_id: str) -> tuple[JobInfo, Iterator[bytes]]:
        """``JobResult`` JSON (id, kind, state, result) in pieces, from the compressed blob."""
        info, (encoding, data) = self._stored(job_id)
        envelope = {"id": info.id, "kind": info.kind, "state": info.state}
        return info, iter_result_json(encoding, data, envelope)

    def result_field(self, job_id: str, key: str) -> Any:
        """One top-level value of a finished job's result (e.g. its plot)."""
        _info, (encoding, data) = self._stored(job_id)
        return result_field(encoding, data, key)

    def cancel(self, job_id: str) -> JobInfo:
        with self._lock:
            job = self._jobs.get(job_id)
        if job is None:
            return self.records.info(job_id)
        if job.state in TERMINAL_STATES:
            return self.info(job_id)
        if self._cancels is not None:
            with self._lock:  # one slot per cancel, also under concurrent DELETEs
                slot = self._cancel_slot % CANCEL_SLOTS
                self._cancel_slot += 1
            self._cancels[slot] = job_key(job_id)
        if job.cancel_event is not None:
            job.cancel_event.set()
        fut = job.future
        if fut is not None and fut.cancel():
            self._set_terminal(job, "cancelled", None, None)
        return self.info(job_id)

    def delete(self, job_id: str) -> JobInfo:
        """A queued or running job is cancelled (its record stays, state ``cancelled``); a
        finished one is deleted with its result, memory and disk given back."""
        with self._lock:
            active = job_id in self._jobs
        if active:
            return self.cancel(job_id)
        info = self.records.info(job_id)
        self.records.delete([job_id])
        return info.model_copy(update={"deleted": True})

    def enforce_retention(self) -> int:
        """Delete the finished jobs the retention policy drops; the number deleted."""
        with self._retention_lock:
            finished = self.records.finished()
            with self._lock:
                active = set(self._jobs)
            drop = [
                i for i in expired(finished, self.retention, datetime.now(UTC)) if i not in active
            ]
            n = self.records.delete(drop)
            if n:
                log.info("job retention", extra={"deleted": n})
            return n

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
    def _sweep(self) -> None:
        while not self._stop.wait(self.limits.retention_sweep_s):
            for sweep in (self.enforce_retention, *self.sweepers):
                try:
                    sweep()
                except Exception:  # a locked/closed database at shutdown: try again later
                    log.exception("retention sweep failed")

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
        # Stored under the job's lock, as _set_terminal stores a terminal state: a start report
        # handled while the job ends never writes "running" over "cancelled" or "succeeded".
        with job.lock:
            if job.state != "queued":
                return
            job.state = "running"
            job.started_at = utcnow()
            self.records.mark_running(job.id, job.started_at)

    def _finish(self, job: _Job, fut: Any) -> None:
        try:
            self._finish_inner(job, fut)
        except Exception as exc:  # never leave a job active because a callback failed
            log.exception("finishing a job failed", extra={"job_id": job.id})
            with contextlib.suppress(Exception):
                self._set_terminal(job, "failed", None, f"storing the result: {exc}")
        finally:
            job.future = None  # the result blob is stored: drop every reference to it

    def _finish_inner(self, job: _Job, fut: Any) -> None:
        if fut.cancelled():
            self._set_terminal(job, "cancelled", None, None)
            return
        exc = fut.exception()
        if exc is None:
            data: bytes = fut.result()
            if job.on_success is not None:
                try:
                    job.on_success(decode_result(ENCODING, data))
                except Exception as hook_exc:
                    log.exception("job result hook failed", extra={"job_id": job.id})
                    self._set_terminal(job, "failed", None, f"storing the result: {hook_exc}")
                    return
            self._set_terminal(job, "succeeded", data, None)
        elif isinstance(exc, JobCancelled) or type(exc).__name__ == "JobCancelled":
            self._set_terminal(job, "cancelled", None, None)
        elif isinstance(exc, BrokenProcessPool):
            self._set_terminal(
                job,
                "failed",
                None,
                "the job worker died (killed or out of memory); resubmit the job",
            )
            self._replace_broken_pool(
                self._pool
                if self._pool is not None and getattr(self._pool, "_broken", False)
                else None
            )
        else:
            status, _code, message, fld = map_exception(exc)
            text = message if status < 500 else f"{type(exc).__name__}: {exc}"
            if fld:
                text = f"{fld}: {text}"
            log.warning("job failed", extra={"job_id": job.id, "kind": job.kind, "error": text})
            self._set_terminal(job, "failed", None, text)

    def _set_terminal(self, job: _Job, state: str, data: bytes | None, error: str | None) -> None:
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
            self.records.finish(
                job.id,
                ENCODING if data is not None else None,
                data,
                state=state,
                error=error,
                finished_at=job.finished_at,
                started_at=job.started_at,
                progress=job.progress,
                result_bytes=0 if data is None else len(data),
            )
            job.state = state
        with self._lock:
            self._jobs.pop(job.id, None)
        elapsed = None if job.t_started is None else max(0.0, time.time() - job.t_started)
        self.metrics.jobs.labels(job.kind, state).inc()
        if elapsed is not None:
            self.metrics.job_duration.labels(job.kind, state).observe(elapsed)
        if data is not None:
            self.metrics.job_result_bytes.labels(job.kind).observe(len(data))
        if state == "succeeded" and elapsed is not None and job.cost is not None:
            self.costs.observe(job.kind, job.cost.poses, elapsed)
        if not self._stop.is_set():
            try:
                self.enforce_retention()
            except Exception:
                log.exception("job retention failed")
