"""Fanned-out jobs: a server thread drives one job whose chunks run as Dask tasks.

On a Dask cluster, a job submitted with ``fanout=True`` does not become one Dask task: its job
function runs in a server thread with ``payload["executor"]`` set to a
:class:`solvers.workspace.DaskExecutor` on the runner's client, so the solver submits the map's
blocks of positions as separate tasks — a bounded window of them in flight (4 per worker thread),
retried on error (``CDPR_DASK_RETRIES``) and rescheduled by the scheduler when a worker dies. The
thread assembles each block result into the map as it arrives (progress = positions done), so the
server holds one copy of the per-position arrays (orientations are folded in the workers), then
encodes the result (service/jobs/store.py, from the arrays) and hands the blob to the runner like
a pool worker would. Cancellation sets an event the solver polls between blocks; the pending
futures are cancelled on the cluster.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from service.jobs.store import encode_result

JobFunction = Callable[[dict[str, Any], Any], dict[str, Any]]


def start_driven_job(
    job_id: str,
    fn: JobFunction,
    payload: dict[str, Any],
    executor: Any,
    reporter: Any,
    on_start: Callable[[float], None],
) -> Future[bytes]:
    """Run ``fn({**payload, "executor": executor}, reporter)`` in a daemon thread; the returned
    future (already running, so ``cancel()`` on it is a no-op: the reporter's event cancels) gets
    the encoded result or the exception. ``on_start(t)`` runs first in the thread (t: epoch s).
    """
    future: Future[bytes] = Future()
    future.set_running_or_notify_cancel()

    def drive() -> None:
        try:
            on_start(time.time())
            reporter.check()
            future.set_result(encode_result(fn({**payload, "executor": executor}, reporter)))
        except BaseException as exc:  # every outcome reaches the runner through the future
            future.set_exception(exc)

    threading.Thread(target=drive, daemon=True, name=f"job-{job_id[:8]}").start()
    return future


__all__ = ["start_driven_job"]
