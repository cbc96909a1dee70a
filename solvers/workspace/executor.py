"""Where the chunks of a workspace map run: in-process, a local process pool, or Dask.

An executor maps a picklable, module-level function over a list of chunk tasks and hands every
result back to the caller's thread as soon as it is ready (``on_result(index, result)``), so the
caller can report progress and assemble the map. Cancellation is cooperative: the ``cancel``
token (anything with ``is_set() -> bool``, e.g. ``threading.Event``) is polled between chunks;
pending chunks are dropped and ``run`` returns False. Running chunks finish (a chunk is small).

    SerialExecutor()                         in the calling thread (benchmarks, small maps)
    ProcessExecutor(max_workers=None)        concurrent.futures.ProcessPoolExecutor, "forkserver"
                                             start method on POSIX (safe inside a threaded server)
    DaskExecutor(address) / (client=client)  dask.distributed; ``address`` is a scheduler address
                                             such as "tcp://10.0.0.5:8786"

Results do not depend on the executor: every chunk is computed by the same function on the same
data, so maps are bit-identical across executors for the same chunking.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import queue
import sys
from collections.abc import Callable, Sequence
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")


class CancelToken(Protocol):
    """Anything with ``is_set()`` (threading.Event, multiprocessing.Event, ...)."""

    def is_set(self) -> bool: ...


class Executor(Protocol):
    """Runs fn over tasks; on_result(i, fn(tasks[i])) in the caller's thread; False if cancelled."""

    def run(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        on_result: Callable[[int, Any], None],
        cancel: CancelToken | None = None,
    ) -> bool: ...


def _cancelled(cancel: CancelToken | None) -> bool:
    return cancel is not None and bool(cancel.is_set())


class SerialExecutor:
    """Chunks one after another in the calling thread."""

    def run(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        on_result: Callable[[int, Any], None],
        cancel: CancelToken | None = None,
    ) -> bool:
        for i, task in enumerate(tasks):
            if _cancelled(cancel):
                return False
            on_result(i, fn(task))
        return not _cancelled(cancel)


class ProcessExecutor:
    """A local process pool (concurrent.futures). ``pool`` reuses an existing executor.

    Args:
        max_workers: number of processes (default: os.cpu_count()).
        mp_context: multiprocessing start method; default "forkserver" on POSIX, "spawn" elsewhere.
        pool: an existing concurrent.futures.Executor to submit to (not shut down here).
    """

    def __init__(
        self,
        max_workers: int | None = None,
        mp_context: str | None = None,
        pool: cf.Executor | None = None,
    ) -> None:
        self.max_workers = max_workers or os.cpu_count() or 1
        self.mp_context = mp_context or ("forkserver" if sys.platform != "win32" else "spawn")
        self.pool = pool

    def run(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        on_result: Callable[[int, Any], None],
        cancel: CancelToken | None = None,
    ) -> bool:
        if self.pool is not None:
            return _run_futures(self.pool, fn, tasks, on_result, cancel, 2 * self.max_workers)
        ctx = multiprocessing.get_context(self.mp_context)
        with cf.ProcessPoolExecutor(max_workers=self.max_workers, mp_context=ctx) as pool:
            try:
                return _run_futures(pool, fn, tasks, on_result, cancel, 2 * self.max_workers)
            finally:
                pool.shutdown(wait=True, cancel_futures=True)


def _run_futures(
    pool: cf.Executor,
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    on_result: Callable[[int, Any], None],
    cancel: CancelToken | None,
    window: int,
) -> bool:
    """Keep at most ``window`` chunks in flight so a cancel drops the rest quickly."""
    pending: dict[cf.Future[Any], int] = {}
    next_task = 0
    try:
        while next_task < len(tasks) or pending:
            if _cancelled(cancel):
                return False
            while next_task < len(tasks) and len(pending) < window:
                pending[pool.submit(fn, tasks[next_task])] = next_task
                next_task += 1
            done, _ = cf.wait(list(pending), timeout=0.1, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                on_result(pending.pop(fut), fut.result())
        return not _cancelled(cancel)
    finally:
        for fut in pending:
            fut.cancel()


class DaskExecutor:
    """dask.distributed: give a scheduler ``address`` (a client is opened and closed per run) or
    an existing ``client`` (left open). ``window`` bounds the chunks in flight (default 4 per
    worker thread), so a map of any size keeps a bounded number of task results in memory.

    ``retries``: times a task is resubmitted after it raised (a worker that dies is handled by
    the scheduler itself: its tasks are rescheduled on the other workers, up to
    ``distributed.scheduler.allowed-failures``). ``task_poses``: the preferred poses per task
    (``compute_map`` groups positions to about that many; None = its ``chunk_size``): larger
    tasks amortise the per-task overhead of the scheduler (~1 ms). A worker process loads the
    compiled margin kernel with its first task (~0.3 s once, from the on-disk cache; or earlier
    by ``client.run(solvers.workspace.warmup)``).
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        client: Any = None,
        window: int | None = None,
        retries: int = 0,
        task_poses: int | None = None,
    ) -> None:
        if (address is None) == (client is None):
            raise ValueError("give exactly one of address or client")
        self.address = address
        self.client = client
        self.window = window
        self.retries = retries
        self.task_poses = task_poses

    def run(
        self,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        on_result: Callable[[int, Any], None],
        cancel: CancelToken | None = None,
    ) -> bool:
        from distributed import Client  # noqa: PLC0415 - optional or heavy, loaded on first use

        if self.client is not None:
            return self._run(self.client, fn, tasks, on_result, cancel)
        with Client(self.address, set_as_default=False) as client:
            return self._run(client, fn, tasks, on_result, cancel)

    def _run(
        self,
        client: Any,
        fn: Callable[[Any], Any],
        tasks: Sequence[Any],
        on_result: Callable[[int, Any], None],
        cancel: CancelToken | None,
    ) -> bool:
        """Submit a window of tasks, hand each result over as it lands, refill the window;
        cancellation is polled every 0.1 s also while no task finishes (a stalled cluster)."""
        window = self.window
        if window is None:
            threads = sum(client.nthreads().values()) or 1
            window = 4 * threads
        pending: dict[str, tuple[int, Any]] = {}  # key -> (task index, future) in flight
        finished: queue.Queue[Any] = queue.Queue()  # filled by the futures' done callbacks
        next_task = 0

        def submit() -> None:
            nonlocal next_task
            fut = client.submit(fn, tasks[next_task], pure=False, retries=self.retries)
            pending[fut.key] = (next_task, fut)
            next_task += 1
            fut.add_done_callback(finished.put)

        try:
            while next_task < len(tasks) and len(pending) < window:
                submit()
            while pending:
                if _cancelled(cancel):
                    return False
                try:
                    fut = finished.get(timeout=0.1)
                except queue.Empty:
                    continue
                i, _ = pending.pop(fut.key)  # dropped: the cluster may release the result
                on_result(i, fut.result())
                del fut
                if next_task < len(tasks):
                    submit()
            return not _cancelled(cancel)
        finally:
            if pending:
                client.cancel([f for _, f in pending.values()])


def resolve_executor(executor: Executor | str | None, work: int) -> Executor:
    """None -> "auto": serial below AUTO_PROCESS_THRESHOLD pose evaluations, else a process pool;
    "serial" | "process" | a scheduler address ("tcp://...", "host:port") | an Executor."""
    if executor is None or executor == "auto":
        return SerialExecutor() if work <= AUTO_PROCESS_THRESHOLD else ProcessExecutor()
    if executor == "serial":
        return SerialExecutor()
    if executor == "process":
        return ProcessExecutor()
    if isinstance(executor, str):
        return DaskExecutor(executor)
    return executor


AUTO_PROCESS_THRESHOLD = 1_000_000  # pose evaluations (~4 s on one core); a pool starts in ~1.5 s

__all__ = [
    "AUTO_PROCESS_THRESHOLD",
    "CancelToken",
    "DaskExecutor",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "resolve_executor",
]
