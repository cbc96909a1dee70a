"""Background re-reading of the active models of robots with open streams.

A stream follows its robot's active model (service/model_state.py) at a message boundary. Which
model is active can change in another process sharing the database (the HTTP app under the
stream plane, the CLI): finding out costs one indexed SQLite query per robot every ``poll_s``.
Done inline, one message in 25 (at 500 Hz) would pay it; :class:`ModelWatch` does it in a
daemon thread instead, for the robots that have a stream open, and the stream only compares
:attr:`ModelState.generation` (bumped when a re-read finds a new model) per message. Started
from a real-time loop thread (the stream plane's), the thread runs one SCHED_FIFO priority below
it: it holds the interpreter's lock while it re-reads, and must not be preempted there by the
host's ordinary tasks while the loop waits for that lock.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from service.realtime import set_realtime_priority

log = logging.getLogger("cdpr.model_watch")


class ModelWatch:
    """``with watch.watching(robot_id): ...``: while any block is open for a robot, call
    ``refresh(robot_id)`` every ``period_s`` from one daemon thread (started on demand, gone
    when nothing is watched). ``refresh`` is :meth:`ModelState.active`."""

    def __init__(self, refresh: Callable[[str], Any], period_s: float) -> None:
        self._refresh = refresh
        self.period_s = period_s
        self._watched: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    @contextmanager
    def watching(self, robot_id: str) -> Iterator[None]:
        with self._lock:
            self._watched[robot_id] += 1
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._run,
                    args=(_priority_below_caller(),),
                    daemon=True,
                    name="cdpr-model-watch",
                )
                self._thread.start()
        try:
            yield
        finally:
            with self._lock:
                self._watched[robot_id] -= 1
                if self._watched[robot_id] <= 0:
                    del self._watched[robot_id]

    @property
    def watched(self) -> list[str]:
        with self._lock:
            return sorted(self._watched)

    def _run(self, rt_priority: int | None = None) -> None:
        if rt_priority is not None:
            set_realtime_priority(rt_priority)
        while True:
            time.sleep(self.period_s)
            with self._lock:
                robots = list(self._watched)
                if not robots:  # the last stream closed: the next watching() starts a thread
                    self._thread = None
                    return
            for robot_id in robots:
                try:
                    self._refresh(robot_id)
                except Exception as exc:  # a deleted robot: its streams keep their model
                    log.debug(
                        "active model not re-read", extra={"robot": robot_id, "error": str(exc)}
                    )


def _priority_below_caller() -> int | None:
    """The SCHED_FIFO priority for the watch thread: one below the calling thread's (the event
    loop that answers streams) when that one runs at a real-time priority above 1; else None
    (ordinary scheduling). The thread holds the interpreter's lock for each re-read; at an
    ordinary priority, an ordinary task that preempts it there (any process of the host) makes
    the real-time loop wait for the lock until the scheduler gives the thread its CPU back:
    measured with four streams on the stream plane, every stream's reply late at once."""
    getscheduler = getattr(os, "sched_getscheduler", None)
    if getscheduler is None or not hasattr(os, "SCHED_FIFO"):
        return None
    policy = getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
    if policy not in (os.SCHED_FIFO, getattr(os, "SCHED_RR", os.SCHED_FIFO)):
        return None
    priority = int(os.sched_getparam(0).sched_priority)
    return priority - 1 if priority > 1 else None


__all__ = ["ModelWatch"]
