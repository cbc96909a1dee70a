"""The worker side of a job: what runs in a pool process (or a Dask task) around a job function.

A job function is a module-level callable ``fn(payload, reporter) -> dict`` (JSON-able result).
In a pool worker the :class:`Reporter` sends progress over a queue read by the server and reads
cancellation from a shared-memory table; a worker exits by itself when the server process dies
(:func:`start_parent_watchdog`). Only the compressed result blob crosses back to the server.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from service.jobs.store import encode_result
from service.logs import configure_worker_logging
from service.realtime import leave_realtime, pin_current_thread, set_idle_scheduling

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


class ThreadReporter(Reporter):
    """A Reporter for a job driven in a server thread (service/jobs/fanout.py): progress straight
    into the job record, cancellation from an Event."""

    def __init__(
        self, job_id: str, on_progress: Callable[[float], None], cancel: threading.Event
    ) -> None:
        super().__init__(job_id)
        self._on_progress = on_progress
        self._event = cancel

    def _put(self, fraction: float) -> None:
        self._on_progress(fraction)

    def cancelled(self) -> bool:
        return self._event.is_set()


# Worker-process side (set by the pool initializer, one value per worker process).
_WORKER: dict[str, Any] = {}


def worker_init(
    queue: Any,
    cancels: Any,
    parent_pid: int,
    nice: int = 0,
    cpus: frozenset[int] | None = None,
    idle: bool = False,
) -> None:
    """Pool initializer: the progress queue and cancellation table, then the worker's place on
    the host: ordinary scheduling whatever the server inherited (a real-time policy would hand
    these CPUs to the job), ``cpus`` (``CDPR_JOB_CPUS``), niceness ``nice`` and, with ``idle``,
    SCHED_IDLE; finally the watchdog that ends the worker with the server."""
    _WORKER["queue"] = queue
    _WORKER["cancels"] = cancels

    configure_worker_logging()  # job logs are masked like the server's
    leave_realtime()  # before nice / SCHED_IDLE: neither applies to a real-time task
    if cpus:  # off the stream's cores (CDPR_JOB_CPUS)
        pin_current_thread(cpus, "job worker")
    if nice > 0:
        # below the server's priority: on a loaded host the control stream wins the CPU
        with contextlib.suppress(OSError):
            os.nice(nice)
    if idle:  # CDPR_JOB_SCHED_IDLE: any ordinary task that wakes on these CPUs goes first
        set_idle_scheduling()

    start_parent_watchdog(parent_pid)


def start_parent_watchdog(parent_pid: int, period: float = 0.5) -> None:
    """In a child process: exit as soon as the server process ``parent_pid`` is gone (also
    after a SIGKILL, which runs no clean-up), checked every ``period`` seconds."""

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, daemon=True, name="parent-watchdog").start()


def run_in_worker(fn: JobFunction, payload: dict[str, Any], job_id: str) -> bytes:
    """Run a job function and return its result encoded (service/jobs/store.py): only the
    compressed blob crosses back to the server."""
    reporter = Reporter(job_id, _WORKER.get("queue"), _WORKER.get("cancels"))
    reporter.started()
    reporter.check()
    return encode_result(fn(payload, reporter))


def warm_worker() -> int:

    return 0
