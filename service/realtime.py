"""Host tuning for the control stream: CPU pinning, real-time priority, a CPU wake-up latency
request, the GIL switch interval, GC freeze.

All optional and off by default (the service runs anywhere); deploy/cdpr.env shows a real-time
configuration. Linux-only calls degrade to a logged warning elsewhere or without permission.

* ``CDPR_STREAM_CPUS`` pins the event-loop thread that answers streams (the HTTP loop, or the
  stream plane's when ``CDPR_STREAM_PORT`` is set) and the threads it starts later;
  ``CDPR_HTTP_CPUS`` pins the HTTP loop when the plane is on; ``CDPR_JOB_CPUS`` pins the job pool
  workers. On a small host, giving jobs their own cores keeps a 50,000-pose workspace map from
  delaying a control reply.
* ``CDPR_STREAM_RT_PRIORITY`` gives that thread SCHED_FIFO (threads and processes it starts are
  reset to ordinary scheduling); ``CDPR_GIL_SWITCH_INTERVAL_US`` bounds how long it waits for
  the GIL behind a busy thread of the same process.
* ``CDPR_CPU_DMA_LATENCY_US`` holds ``/dev/cpu_dma_latency`` open with that value (the Linux PM
  QoS request cyclictest makes): idle CPUs stay out of deep idle states, so a message arriving
  after the 2 ms idle gap of a control cycle meets a CPU that wakes at once with warm caches
  (measured here: the paced kernel solve drops from ≈ 50 µs to ≈ 20 µs, see docs/service.md).
  It costs power, not CPU time available to other processes.
* :func:`freeze_gc` moves everything allocated at start-up (solvers, kernels, presets) out of the
  collector's generations, so the rare full collections no longer walk it.
* :class:`StreamSelector` (the stream plane's event loop, :func:`stream_loop_factory`): timers
  to the microsecond instead of epoll's millisecond (``CDPR_STREAM_PREWARM_US`` schedules the
  rehearsal of a message a few hundred µs before it is due, service/stream/endpoint.py), and with
  ``CDPR_STREAM_BUSY_POLL_US`` a spin-then-sleep wait: the loop polls its sockets without
  sleeping for that long before it blocks, so a frame that arrives meets a CPU that never halted
  (it burns that CPU: for a dedicated stream CPU only). The spin is bounded to
  ``CDPR_STREAM_BUSY_POLL_SHARE`` of every second: see :class:`StreamSelector`.
* :func:`rt_bandwidth`: the share of each period the kernel leaves a CPU's real-time tasks
  (``sched_rt_runtime_us`` / ``sched_rt_period_us``, 95 % by default). Once the SCHED_FIFO
  tasks of a CPU (the stream loop, a real-time controller beside it) have run that long within
  a period, the kernel stops them all until the period ends (up to 50 ms by default): every
  stream of that loop is late at once. Reported with the tuning, so that an operator can hold
  the stream CPU's real-time load below it.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import math
import os
import select
import selectors
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

log = logging.getLogger("cdpr.realtime")

DMA_LATENCY_DEVICE = "/dev/cpu_dma_latency"


def parse_cpus(text: str) -> frozenset[int]:
    """CPU list in the kernel's notation (``"0"``, ``"0-3"``, ``"0,2-3"``) → set of CPU ids.

    Raises:
        ValueError: malformed list, negative id, or a reversed range.
    """
    cpus: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        if not part:
            raise ValueError(f"empty entry in CPU list {text!r}")
        lo_s, sep, hi_s = part.partition("-")
        try:
            lo = int(lo_s)
            hi = int(hi_s) if sep else lo
        except ValueError:
            raise ValueError(f"not a CPU list: {text!r} (e.g. '0', '0-3', '0,2-3')") from None
        if lo < 0 or hi < lo:
            raise ValueError(f"bad CPU range {part!r} in {text!r}")
        cpus.update(range(lo, hi + 1))
    return frozenset(cpus)


def pin_current_thread(cpus: frozenset[int], what: str) -> bool:
    """Restrict the calling thread (and the threads/processes it creates afterwards) to
    ``cpus``; False (logged) where unsupported or refused."""
    setaffinity = getattr(os, "sched_setaffinity", None)
    if setaffinity is None:
        log.warning("CPU pinning unsupported on this platform", extra={"what": what})
        return False
    try:
        setaffinity(0, cpus)
    except OSError as exc:
        log.warning(
            "CPU pinning refused", extra={"what": what, "cpus": sorted(cpus), "error": str(exc)}
        )
        return False
    return True


def hold_dma_latency(latency_us: int, device: str = DMA_LATENCY_DEVICE) -> IO[bytes] | None:
    """Open the PM QoS device and write ``latency_us`` (int32); the request holds while the
    returned file stays open. None (logged) where unavailable or not permitted."""
    try:
        f = open(device, "wb", buffering=0)  # noqa: SIM115 (held open on purpose)
    except OSError as exc:
        log.warning(
            "cannot request a CPU wake-up latency", extra={"device": device, "error": str(exc)}
        )
        return None
    try:
        f.write(struct.pack("i", latency_us))
    except OSError as exc:
        f.close()
        log.warning("CPU wake-up latency request refused", extra={"error": str(exc)})
        return None
    return f


def set_realtime_priority(priority: int) -> bool:
    """SCHED_FIFO at ``priority`` (1–99) for the calling thread, with SCHED_RESET_ON_FORK so
    threads and processes it starts later (thread pools, job workers) are ordinary again;
    False (logged) where unsupported or not permitted (needs CAP_SYS_NICE)."""
    setscheduler = getattr(os, "sched_setscheduler", None)
    if setscheduler is None or not hasattr(os, "SCHED_FIFO"):
        log.warning("real-time scheduling unsupported on this platform")
        return False
    policy = os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0)
    try:
        setscheduler(0, policy, os.sched_param(priority))
    except OSError as exc:
        log.warning("real-time priority refused", extra={"priority": priority, "error": str(exc)})
        return False
    return True


def set_idle_scheduling() -> bool:
    """SCHED_IDLE for the calling thread (Linux): it runs only when no ordinary task on its CPU
    wants to, and a waking ordinary task preempts it at once (niceness alone leaves it its time
    slice); False (logged) where unsupported or refused."""
    setscheduler = getattr(os, "sched_setscheduler", None)
    if setscheduler is None or not hasattr(os, "SCHED_IDLE"):
        log.warning("SCHED_IDLE unsupported on this platform")
        return False
    try:
        setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except OSError as exc:
        log.warning("SCHED_IDLE refused", extra={"error": str(exc)})
        return False
    return True


def leave_realtime() -> bool:
    """Back to ordinary scheduling (SCHED_OTHER) if the calling thread runs under a real-time
    policy (SCHED_FIFO / SCHED_RR), e.g. inherited from a server started with ``chrt -f`` or a
    systemd ``CPUSchedulingPolicy=fifo``: a job worker at a real-time priority would keep its
    CPUs from every ordinary task (the kernel's soft-interrupt threads among them) for as long
    as it computes, and niceness means nothing to it. True when the policy was changed; False
    when it was ordinary already, or unsupported / refused (logged)."""
    getscheduler = getattr(os, "sched_getscheduler", None)
    if getscheduler is None or not hasattr(os, "SCHED_FIFO"):
        return False
    policy = getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0)
    if policy not in (os.SCHED_FIFO, getattr(os, "SCHED_RR", os.SCHED_FIFO)):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError as exc:
        log.warning("cannot leave real-time scheduling", extra={"error": str(exc)})
        return False
    return True


def freeze_gc() -> int:
    """Collect once, then move every surviving object to the permanent generation; returns the
    number of frozen objects."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


#: the window of the busy poll's budget [s]: the kernel's default real-time period
SPIN_WINDOW_S = 1.0


class StreamSelector(selectors.EpollSelector):
    """An epoll selector with microsecond timeouts and an optional spin-then-sleep wait.

    ``select(timeout)`` first polls without sleeping for up to ``spin_s`` [s] (bounded by the
    timeout; 0: no spin), then blocks for what is left of the timeout. A finite wait blocks in
    ``select(2)`` on the epoll descriptor (microsecond resolution) rather than in
    ``epoll_wait`` (milliseconds, rounded up), so an asyncio timer fires when it is due, not up
    to a millisecond later. Linux only (epoll).

    The spin is bounded to ``spin_share`` of every :data:`SPIN_WINDOW_S` window: once the waits
    of a window have spun that long, the next ones block at once until the window ends
    (``spin_skips`` counts them). A loop at SCHED_FIFO that spun through every idle gap would
    keep its CPU busy beyond the kernel's real-time budget (:func:`rt_bandwidth`), and the
    kernel would then stop every real-time task of that CPU, the loop included, for the rest of
    the period (measured: 52–55 ms stalls with a 3 ms spin at 500 Hz)."""

    def __init__(
        self, spin_s: float = 0.0, spin_share: float = 0.5, window_s: float = SPIN_WINDOW_S
    ) -> None:
        super().__init__()
        self.spin_s = max(0.0, float(spin_s))
        self.spin_budget_s = max(0.0, min(1.0, float(spin_share))) * window_s
        self.window_s = window_s
        self.spins = 0  # waits that ended during the spin (a frame came while polling)
        self.spin_skips = 0  # waits that blocked at once: the window's spin budget was spent
        self.spun_s = 0.0  # spun in the current window [s]
        self._window_end = 0.0

    def _spin_allowance(self, start: float) -> float:
        """How long the wait starting at ``start`` [s] may spin: ``spin_s``, bounded by what
        the current window's budget has left."""
        if start >= self._window_end:
            self._window_end = start + self.window_s
            self.spun_s = 0.0
        return min(self.spin_s, self.spin_budget_s - self.spun_s)

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        poll = super().select
        if timeout is not None and timeout <= 0:
            return poll(0)
        if self.spin_s > 0.0:
            start = time.perf_counter()
            allowed = self._spin_allowance(start)
            if allowed <= 0.0:
                self.spin_skips += 1
            else:
                end = start + (allowed if timeout is None else min(allowed, timeout))
                while True:
                    ready = poll(0)
                    now = time.perf_counter()
                    if ready:
                        self.spun_s += now - start
                        self.spins += 1
                        return ready
                    if now >= end:
                        break
                self.spun_s += now - start
                if timeout is not None:
                    timeout = max(0.0, timeout - (now - start))
                    if timeout == 0.0:
                        return poll(0)
        if timeout is None or math.isinf(timeout):
            return poll(None)
        select.select([self.fileno()], [], [], timeout)  # retried on EINTR (PEP 475)
        return poll(0)


def stream_loop_factory(
    spin_us: float | None, spin_share: float = 0.5
) -> Callable[[], asyncio.AbstractEventLoop]:
    """A factory of asyncio event loops on a :class:`StreamSelector` spinning ``spin_us`` [µs]
    (None: no spin, microsecond timers only) for at most ``spin_share`` of every second; the
    default loop where epoll is missing."""
    if not hasattr(selectors, "EpollSelector"):
        return asyncio.new_event_loop

    def factory() -> asyncio.AbstractEventLoop:
        return asyncio.SelectorEventLoop(StreamSelector((spin_us or 0.0) * 1e-6, spin_share))

    return factory


def rt_bandwidth(proc_dir: str = "/proc/sys/kernel") -> float | None:
    """The share of every real-time period the kernel lets a CPU's real-time tasks run
    (``sched_rt_runtime_us`` / ``sched_rt_period_us``; 0.95 by default); None where it does not
    limit them (runtime -1) or the files cannot be read (not Linux)."""
    try:
        runtime = int(Path(proc_dir, "sched_rt_runtime_us").read_text())
        period = int(Path(proc_dir, "sched_rt_period_us").read_text())
    except (OSError, ValueError):
        return None
    if runtime < 0 or period <= 0:
        return None
    return runtime / period


@dataclass
class HostTuning:
    """What was applied at start-up (reported by the start-up log), and the kernel's real-time
    budget the stream loop runs under when it got a real-time priority."""

    stream_cpus: list[int] | None = None
    http_cpus: list[int] | None = None
    job_cpus: list[int] | None = None
    stream_port: int | None = None
    dma_latency_us: int | None = None
    switch_interval_us: float | None = None
    rt_priority: int | None = None
    prewarm_us: float | None = None
    busy_poll_us: float | None = None
    rt_bandwidth: float | None = None
    gc_frozen: int = 0
    _dma: IO[bytes] | None = field(default=None, repr=False)

    def as_dict(self) -> dict[str, object]:
        return {
            "stream_cpus": self.stream_cpus,
            "http_cpus": self.http_cpus,
            "job_cpus": self.job_cpus,
            "stream_port": self.stream_port,
            "cpu_dma_latency_us": self.dma_latency_us,
            "gil_switch_interval_us": self.switch_interval_us,
            "stream_rt_priority": self.rt_priority,
            "stream_prewarm_us": self.prewarm_us,
            "stream_busy_poll_us": self.busy_poll_us,
            "kernel_rt_bandwidth": self.rt_bandwidth,
            "gc_frozen_objects": self.gc_frozen,
        }

    def release(self) -> None:
        """Drop the wake-up latency request (closing the device restores the default)."""
        if self._dma is not None:
            self._dma.close()
            self._dma = None
            self.dma_latency_us = None


def apply_host_tuning(
    dma_latency_us: int | None, switch_interval_us: float | None = None
) -> HostTuning:
    """Process-wide settings: hold the wake-up latency request, set the GIL switch interval."""
    tuning = HostTuning()
    if switch_interval_us is not None:
        sys.setswitchinterval(switch_interval_us * 1e-6)
        tuning.switch_interval_us = switch_interval_us
    if dma_latency_us is not None:
        tuning._dma = hold_dma_latency(dma_latency_us)
        if tuning._dma is not None:
            tuning.dma_latency_us = dma_latency_us
    return tuning


def pin_configured(cpus: str | None, what: str) -> list[int] | None:
    """Pin the calling thread to the CPU list ``cpus`` (None/empty: leave it); the CPUs it now
    runs on, or None where nothing was configured or pinning was refused."""
    if not cpus:
        return None
    cpu_set = parse_cpus(cpus)
    return sorted(cpu_set) if pin_current_thread(cpu_set, what) else None


def tune_stream_thread(tuning: HostTuning, cpus: str | None, rt_priority: int | None) -> None:
    """Pin the calling thread (the one whose event loop answers streams) and give it its
    real-time priority, as configured; recorded in ``tuning``."""
    tuning.stream_cpus = pin_configured(cpus, "stream")
    if rt_priority is not None and set_realtime_priority(rt_priority):
        tuning.rt_priority = rt_priority
        tuning.rt_bandwidth = rt_bandwidth()


def realtime_profile(http_port: int) -> dict[str, object]:
    """Settings of the real-time profile (``cdpr serve --realtime``): the stream plane on
    ``http_port + 1``, on the first CPU this process may use, at SCHED_FIFO 50, with HTTP and
    jobs on the other CPUs, no deep CPU idle states, a 250 µs GIL switch interval and each
    stream's last message rehearsed 300 µs before the next is due (no busy poll: it would burn
    the stream CPU)."""
    profile: dict[str, object] = {
        "stream_port": http_port + 1,
        "stream_rt_priority": 50,
        "cpu_dma_latency_us": 0,
        "gil_switch_interval_us": 250.0,
        "stream_prewarm_us": 300.0,
    }
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(allowed) >= 2:
        rest = ",".join(str(c) for c in allowed[1:])
        profile.update(stream_cpus=str(allowed[0]), http_cpus=rest, job_cpus=rest)
    return profile


__all__ = [
    "HostTuning",
    "StreamSelector",
    "apply_host_tuning",
    "freeze_gc",
    "hold_dma_latency",
    "leave_realtime",
    "parse_cpus",
    "pin_configured",
    "pin_current_thread",
    "realtime_profile",
    "rt_bandwidth",
    "set_idle_scheduling",
    "set_realtime_priority",
    "stream_loop_factory",
    "tune_stream_thread",
]
