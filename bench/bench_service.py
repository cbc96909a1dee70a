"""Service benchmark against a real uvicorn on 127.0.0.1 (started here as a subprocess).

    .venv/bin/python bench/bench_service.py               # 60 s per stream phase (30,000 cycles)
    .venv/bin/python bench/bench_service.py --seconds 10  # shorter

Phases (ROWC, method ``intermediate`` = SOTDA corners + ν = 0.5, water-jet wrench 30 N along y;
``--rate`` 500 Hz by default, 1000 for a 1 kHz loop; "late" is a round trip beyond one period):
  1. one stream against a bare websocket echo (``CDPR_STREAM_ECHO=true``: the stream's open
     checks and reader loop on the same port, answering each frame with itself), the same
     frames on the same client transport, the two alternating in ten blocks; then the stream
     back to back. Goal: late ≤ 0.1 %, stream p99 ≤ 1.5 × the echo's p99, the server's compute
     per message paced ≤ 2 × back to back (the ``compute_us`` of the replies);
  2. four such clients at once (one process each), the same goal per stream and for all; the
     four pass a barrier before every block, so their echo blocks run at the same time and so
     do their stream blocks (the echo is measured beside three other echoes, the stream
     beside three streams), and they send on a common tick grid, a quarter period apart
     (``--phase2-ticks aligned``: all at once; ``free``: unsynchronised, each on its own
     clock), all four on the CPUs the stream plane does not use (``--phase2-pinning``; see
     "The real-time budget" below);
  3. one such client while 50,000-pose workspace jobs run back to back in the job pool (two
     submitted at a time by a client in its own process; the share of the stream's and of
     the echo's blocks during which a job ran is printed);
  4. REST ``POST /distribute`` and ``GET /health``, 8 client processes each, alternating
     rounds: requests/s, p50 / p99, the server's and the clients' CPU per request, the ratio
     of the server's CPU per request /distribute ÷ /health (goal: /distribute ≥ 75 % of
     /health's requests/s, p99 ≤ 3 × p50).
Reference measured in the same run: the in-process ``solvers.tension.distribute`` time for the
same states, and
  0. the server compute per message in-process (``StreamSession.handle``: decode, solve, encode),
     back to back, against the compiled kernel's cost per distribution in batch
     (``solvers.tension.distribute_batch`` on the same states; target ≤ 2.5 ×).
Every stream phase prints a platform meter (a SCHED_FIFO-99 sleeper per CPU) and how many late
replies were in flight during one of its stalls.

Host tuning (``--tuning``, default ``realtime``): the server is started as deploy/cdpr.env's
real-time profile configures it: ``CDPR_CPU_DMA_LATENCY_US=0`` (no deep CPU idle states while it
runs), ``CDPR_GIL_SWITCH_INTERVAL_US=250``, ``CDPR_STREAM_RT_PRIORITY=50`` (SCHED_FIFO stream
loop) and, with ≥ 2 CPUs, the stream plane (``CDPR_STREAM_PORT=0``: a child process serving only
the stream) on ``CDPR_STREAM_CPUS`` = the first CPU, the HTTP loop and the job workers on the
others (``CDPR_HTTP_CPUS``, ``CDPR_JOB_CPUS``), ``CDPR_STREAM_PREWARM_US=300``. The controller
client of phases 1 and 3 runs on the stream CPU too (``--client-cpus``; it alternates with the
server: it waits while the server answers), at SCHED_FIFO 40 (``--client-rt``) as a real-time
controller would, with its cyclic GC off while it measures; the four clients of phase 2 too,
on the other CPUs. A client runs at SCHED_FIFO only in its paced blocks (its warm-up and its
back-to-back block at its ordinary priority); the one client of phases 1 and 3 spins the last
150 µs before each tick, the four of phase 2 sleep to their ticks (no spin).
``--server-env CDPR_X=V`` adds or (``CDPR_X=``) removes a server setting, for A/B runs of one
option. ``--tuning none`` starts the server with the defaults (no pinning, no latency request)
for comparison.

The real-time budget: the kernel lets the SCHED_FIFO tasks of a CPU run
``sched_rt_runtime_us`` of every ``sched_rt_period_us`` (950 ms of each second by default);
beyond, it stops them all, the stream plane included, until the period ends (the platform
meter then stalls for up to 50 ms, and every stream is late at once). Measured with
``perf sched`` on 2 vCPUs, four streams at 1 kHz: the plane alone takes 55 % of its CPU in the
echo blocks and 75 % in the stream blocks; two controller clients beside it at SCHED_FIFO 40,
each spinning the last 150 µs before its tick, brought the CPU's real-time share to 96–99 %
and it was throttled every other second (5–50 ms stalls); a back-to-back block at SCHED_FIFO
keeps it at 100 %. A cell whose controllers run at a real-time priority keeps them off the
stream CPU once its streams use most of it, and a controller that sleeps most of every
period does not spin or run bursts at that priority; the bench does likewise. ``spread``
(``--phase2-pinning``: one client per CPU, round robin) shows the throttled case.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import math
import multiprocessing as mp
import os
import queue
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cdpr_client import Client, SansIOTransport  # noqa: E402
from cdpr_client.benchmark import (  # noqa: E402
    frame_round_trips,
    rest_distribute,
    rest_health,
    stream_round_trips,
    summarize,
)
from cdpr_client.benchmark import sweep_pose as _pose  # noqa: E402
from cdpr_devtools import LiveServer  # noqa: E402
from service.realtime import parse_cpus, realtime_profile  # noqa: E402

TOKEN = "bench-token"
WRENCH = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]


def shared_late(
    results: list[tuple[list[float], list[float], list[float]]],
    late_s: float = 2e-3,
    window_s: float = 3e-3,
) -> tuple[int, int]:
    """(late replies that start within ``window_s`` of a late reply on another stream, all
    late replies): one stall seen by several streams (server or platform) vs. one stream's."""
    events = [
        (t, k)
        for k, (rtt, _, st) in enumerate(results)
        for r, t in zip(rtt, st, strict=True)
        if r > late_s
    ]
    shared = sum(
        1 for t, k in events if any(k2 != k and abs(t - t2) < window_s for t2, k2 in events)
    )
    return shared, len(events)


def in_process_reference(cycles: int, rate_hz: float = 0.0) -> list[float]:
    """solvers.tension.distribute directly, same states, warm context [s per call]; paced at
    ``rate_hz`` (sleeping between calls like the server does between cycles) or back to back."""
    from models.presets import preset
    from solvers.tension import DistributionContext, distribute

    robot = preset("rowc")
    ctx = DistributionContext(robot)
    out = []
    for i in range(cycles):
        if rate_hz > 0:
            time.sleep(1.0 / rate_hz)
        t0 = time.perf_counter()
        distribute(
            robot,
            np.array(_pose(i)),
            external_wrench=WRENCH,
            method="intermediate",
            nu=0.5,
            context=ctx,
        )
        out.append(time.perf_counter() - t0)
    return out


def encoded_frames(encoding: str, cycles: int) -> list[str | bytes]:
    """The stream messages of the benchmark (seq, pose along :func:`_pose`, the water-jet
    wrench), encoded as the client encodes them."""
    import msgpack
    import orjson

    msgs = [{"seq": i + 1, "pose": _pose(i), "external_wrench": WRENCH} for i in range(cycles)]
    if encoding == "msgpack":
        return [msgpack.packb(m, use_bin_type=True) for m in msgs]
    return [orjson.dumps(m).decode() for m in msgs]


def in_process_compute(
    encoding: str, cycles: int, method: str = "intermediate", nu: float = 0.5
) -> tuple[float, float]:
    """(p50 [µs] of ``StreamSession.handle`` on encoded frames, back to back: decode → solve →
    encode; the kernel's cost per distribution [µs]: ``distribute_batch`` on the same poses,
    the median of 200-pose batches)."""
    from models.presets import preset
    from service.db import Database
    from service.jobs.scheduler import JobRunner
    from service.metrics import Metrics
    from service.registry import Registry
    from service.settings import Settings
    from service.state import AppState
    from service.stream.endpoint import StreamSession
    from solvers.tension import distribute_batch

    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(db_path=Path(tmp) / "in-process.sqlite3")
        db = Database(settings.db_path)
        metrics = Metrics.create()
        state = AppState(
            settings=settings,
            db=db,
            registry=Registry(db),
            metrics=metrics,
            jobs=JobRunner(db, metrics, 1, None, settings.job_nice),
            token=None,
        )
        session = StreamSession(state, "rowc", encoding, method, nu, "I")
        frames = encoded_frames(encoding, cycles)
        for frame in frames[:500]:
            session.handle(frame)
        times = []
        for frame in frames:
            t0 = time.perf_counter()
            session.handle(frame)
            times.append(time.perf_counter() - t0)
        db.close()
    poses = np.array([_pose(i) for i in range(cycles)])
    robot = preset("rowc")
    chunk = 200  # the median over chunks, like the p50 above: robust to preemption
    distribute_batch(robot, poses[:chunk], external_wrench=WRENCH, method=method, nu=nu)
    per_chunk = []
    for k in range(0, cycles - chunk + 1, chunk):
        t0 = time.perf_counter()
        distribute_batch(robot, poses[k : k + chunk], external_wrench=WRENCH, method=method, nu=nu)
        per_chunk.append(time.perf_counter() - t0)
    return float(np.percentile(times, 50)) * 1e6, float(np.median(per_chunk)) / chunk * 1e6


def _ws_host(base: str, plane: int | None) -> str:
    """The websocket base URL of the stream (the plane's port, if any)."""
    host = base.replace("http://", "ws://")
    return host if plane is None else host.rsplit(":", 1)[0] + f":{plane}"


def _compute_us(encoding: str, answers: list[str | bytes]) -> list[float]:
    """The server's ``compute_us`` of each stream reply [µs]."""
    import msgpack
    import orjson

    def load(a: str | bytes) -> Any:
        return msgpack.unpackb(a, raw=False) if encoding == "msgpack" else orjson.loads(a)

    return [float(load(a).get("compute_us") or 0.0) for a in answers]


#: per client process of phase 2 (the pool's initializer): the barrier the four clients pass
#: before every block, so that their echo blocks run at the same time and so do their stream
#: blocks (the echo then meets four echo streams, the stream four streams)
_SYNC: dict[str, Any] = {}


def _client_init(barrier: Any) -> None:
    _SYNC["barrier"] = barrier
    _SYNC["shared"] = True  # one of four clients sharing the CPUs: no spin before a tick


def _align(period_s: float, offset_s: float) -> None:
    """Wait for the next tick of the common grid ``k · period_s + offset_s`` (CLOCK_MONOTONIC,
    the same in every process): the clients of phase 2 then send with fixed phases relative to
    each other (all at once, or staggered), in their echo and their stream blocks alike."""
    now = time.perf_counter()
    start = (math.floor((now - offset_s) / period_s) + 2) * period_s + offset_s
    if start - now > 2e-4:
        time.sleep(start - now - 2e-4)
    while time.perf_counter() < start:
        pass


def paired_round_trips(
    args: tuple[str, str, int, float, int, int | None, frozenset[int] | None, float | None],
) -> dict[str, list[float]]:
    """The same frames on the stream and on the bare echo, with the same transport
    (cdpr_client's SansIOTransport) and port, the two alternating in ``blocks`` blocks so that
    both see the same host load; then one block on the stream back to back (no idle gap).
    ``args``: (ws base URL, encoding, cycles, rate [Hz], blocks, rt, cpus, offset): ``rt`` runs
    its paced blocks at SCHED_FIFO ``rt`` (None: ordinary scheduling; the warm-ups and the
    back-to-back block always run at the process's own priority), ``cpus`` pins it (None: as
    it is); in a phase-2 client process (a barrier set by :func:`_client_init`) every block
    starts after the barrier, on the common tick grid shifted by ``offset`` [s] (None: no
    grid). The cyclic GC is off while the blocks run, as in a control loop. Keys of the answer:
    ``stream`` / ``echo`` round trips [s], ``stream_starts`` send times [s] (CLOCK_MONOTONIC),
    ``compute`` / ``compute_b2b`` the server's compute per message paced / back to back [µs],
    ``stream_blocks`` / ``echo_blocks`` the blocks' (start, end) [s], flattened."""
    host, encoding, cycles, rate, blocks, rt, cpus, offset = args
    affinity = os.sched_getaffinity(0)
    if cpus is not None:
        os.sched_setaffinity(0, cpus)
    # the four clients of phase 2 (a barrier) share CPUs and their real-time budget: no spin
    # phase 2's clients sleep to their ticks: at SCHED_FIFO a spin takes its CPU from every
    # task of that priority or below (the other clients of the CPU, whose replies then wait
    # for it) and counts against the CPU's real-time budget (four clients on one CPU at
    # 1 kHz: 4 × 150 µs of every 1,000 µs for the spins alone); without the spin the
    # wake-up's lateness shifts a send, not its round trip, timed from the send. The one
    # client of phases 1 and 3 spins the last 150 µs (frame_round_trips' default)
    spin_s = 0.0 if _SYNC.get("shared") else 150e-6
    try:
        return _paired(host, encoding, cycles, rate, blocks, offset, rt, spin_s)
    finally:
        os.sched_setaffinity(0, affinity)


@contextlib.contextmanager
def realtime(priority: int | None):  # type: ignore[no-untyped-def]
    """Run the calling process at SCHED_FIFO ``priority`` for the block (None: as it is), then
    restore its policy. Only the paced blocks run so: a real-time controller sleeps most of
    every period, while a warm-up or a back-to-back block at SCHED_FIFO keeps its CPU busy with
    no idle gap, and a CPU whose real-time tasks exceed the kernel's real-time budget
    (``sched_rt_runtime_us`` of every ``sched_rt_period_us``: 95 % by default) stops them all
    for the rest of the period (up to 50 ms), the stream plane included."""
    if priority is None:
        yield
        return
    policy = os.sched_getscheduler(0), os.sched_getparam(0)
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    try:
        yield
    finally:
        os.sched_setscheduler(0, *policy)


def _paired(
    host: str,
    encoding: str,
    cycles: int,
    rate: float,
    blocks: int,
    offset: float | None,
    rt: int | None = None,
    spin_s: float = 150e-6,
) -> dict[str, list[float]]:
    frames = encoded_frames(encoding, cycles)
    barrier = _SYNC.get("barrier")
    out: dict[str, list[float]] = {
        "stream": [],
        "echo": [],
        "stream_starts": [],
        "compute": [],
        "compute_b2b": [],
        "stream_blocks": [],
        "echo_blocks": [],
    }
    with contextlib.ExitStack() as stack:
        transports = {}
        for name, path in (
            ("echo", "stream-echo"),
            ("stream", "stream?method=intermediate&nu=0.5"),
        ):
            t = SansIOTransport(f"{host}/api/v1/robots/rowc/{path}", encoding=encoding, token=TOKEN)  # type: ignore[arg-type]
            stack.callback(t.close)
            frame_round_trips(t, frames[:200], rate_hz=rate, warmup=200)
            transports[name] = t
        size = max(1, cycles // blocks)
        gc.collect()
        gc.disable()
        stack.callback(gc.enable)
        for k in range(0, cycles, size):
            for name, t in transports.items():
                if barrier is not None:
                    barrier.wait(timeout=120)
                starts: list[float] = []
                with realtime(rt):
                    if offset is not None:
                        _align(1.0 / rate, offset)
                    b0 = time.perf_counter()
                    times, answers = frame_round_trips(
                        t,
                        frames[k : k + size],
                        rate_hz=rate,
                        warmup=0,
                        starts=starts,
                        spin_us=spin_s * 1e6,
                    )
                out[f"{name}_blocks"] += [b0, time.perf_counter()]
                if name == "echo":
                    assert answers == frames[k : k + size], "the echo changed a frame"
                else:
                    out["compute"] += _compute_us(encoding, answers)
                    out["stream_starts"] += starts
                out[name] += times
        if barrier is not None:  # no client's back-to-back block beside another's paced one
            barrier.wait(timeout=120)
        _, answers = frame_round_trips(
            transports["stream"], frames[: min(cycles, 2000)], rate_hz=0.0, warmup=0
        )
        out["compute_b2b"] = _compute_us(encoding, answers)
    return out


def covered(blocks: list[float], busy: list[tuple[float, float]]) -> float:
    """Fraction of the blocks' time (flattened (start, end) pairs [s]) during which one of the
    ``busy`` intervals ran (the jobs of phase 3, from their start to their end in the pool)."""
    total = hit = 0.0
    for a, b in zip(blocks[::2], blocks[1::2], strict=True):
        total += b - a
        hit += sum(max(0.0, min(b, e) - max(a, s)) for s, e in busy)
    return hit / total if total > 0 else 0.0


def _job_client(url: str, n: int, stop: Any, out: Any, running: Any, depth: int = 2) -> None:
    """Phase 3's job load, in its own process (a thread would share the controller client's
    GIL): ``n``³-pose workspace jobs, ``depth`` submitted at a time (the next one waits in the
    queue while one runs, so the pool never idles between jobs), each polled every 50 ms until
    done, until ``stop``; the ones still queued then are cancelled. Sets ``running`` once the
    first job runs. Puts ([(started,
    finished)] of the finished jobs as the server recorded them, on CLOCK_MONOTONIC [s]; worker
    seconds of each) on ``out``."""
    from datetime import datetime  # noqa: PLC0415 - only here

    offset = time.time() - time.perf_counter()  # wall clock → CLOCK_MONOTONIC

    def mono(stamp: str) -> float:
        return datetime.fromisoformat(stamp).timestamp() - offset

    spans: list[tuple[float, float]] = []
    busy: list[float] = []
    pending: list[str] = []
    region = {"kind": "grid", "shape": [n, n, n]}
    with Client(url, token=TOKEN) as c:
        while not stop.is_set():
            while len(pending) < depth:
                pending.append(c.submit_workspace("rowc", include_points=False, region=region).id)
            last: list[Any] = []

            def seen(info: Any, last: list[Any] = last) -> None:
                last.append(info)
                if info.state == "running":
                    running.set()

            res = c.wait_job(pending.pop(0), seen, poll=0.05)
            info = last[-1]
            if info.started_at and info.finished_at:
                spans.append((mono(info.started_at), mono(info.finished_at)))
            busy.append(float(res.result["elapsed_s"]))
        for job_id in pending:
            with contextlib.suppress(Exception):
                c.cancel_job(job_id)
    out.put((spans, busy))


def goal_line(name: str, res: list[dict[str, list[float]]], period_s: float) -> str:
    """Goal 1 for these streams: late (> one period) ≤ 0.1 %, stream p99 ≤ 1.5 × the echo's p99
    (same run, same transport), paced server compute ≤ 2 × back to back (p50s)."""
    rtt = np.concatenate([r["stream"] for r in res]) * 1e6
    echo = np.concatenate([r["echo"] for r in res]) * 1e6
    comp = np.concatenate([r["compute"] for r in res])
    b2b = np.concatenate([r["compute_b2b"] for r in res])
    late = float(np.mean(rtt > period_s * 1e6)) * 100
    late_echo = float(np.mean(echo > period_s * 1e6)) * 100
    p99, p99e = float(np.percentile(rtt, 99)), float(np.percentile(echo, 99))
    c50, b50 = float(np.percentile(comp, 50)), float(np.percentile(b2b, 50))
    c99 = float(np.percentile(comp, 99))
    ok = late <= 0.1 and p99 <= 1.5 * p99e and c50 <= 2 * b50
    return (
        f"{name}: stream p50 {np.percentile(rtt, 50):.0f} p99 {p99:.0f} max {rtt.max():.0f} "
        f"µs, late(>{period_s * 1e3:g} ms) {late:.3f} % | echo p50 "
        f"{np.percentile(echo, 50):.0f} p99 {p99e:.0f} µs, late {late_echo:.3f} % | "
        f"p99 ratio {p99 / p99e:.2f} (≤ 1.5) | server compute paced p50 {c50:.1f} "
        f"(p99 {c99:.0f}) µs vs "
        f"back to back {b50:.1f} µs, ratio {c50 / b50:.2f} (≤ 2) | "
        f"{'OK' if ok else 'MISSED'}"
    )


def _hiccup_meter(cpu: int, stop: Any, out: Any, ready: Any, period: float = 1e-3) -> None:
    """cyclictest in miniature: on ``cpu`` at SCHED_FIFO 99 (when permitted), sleep ``period``
    again and again and record how late each wake-up is. What even the highest-priority task on
    that CPU suffers (hypervisor preemption, non-preemptible kernel work) bounds from below what
    the stream can achieve there."""
    os.sched_setaffinity(0, {cpu})
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
        rt = True
    except OSError:
        rt = False
    ready.release()
    late: list[float] = []
    stalls: list[tuple[float, float]] = []  # (due, woke) of wake-ups more than 1 ms late
    while not stop.is_set():
        t0 = time.perf_counter()
        time.sleep(period)
        t1 = time.perf_counter()
        late.append(t1 - t0 - period)
        if late[-1] > 1e-3:
            stalls.append((t0 + period, t1))
    a = np.asarray(late or [0.0]) * 1e6  # an overloaded host may leave it no wake-up
    out.put(
        (
            cpu,
            rt,
            len(a),
            float(np.percentile(a, 99.99)),
            float(a.max()),
            int(np.sum(a > 1000)),
            int(np.sum(a > 2000)),
            stalls,
        )
    )


class Hiccups:
    """``with Hiccups() as h: ...; print(h.report)``: one :func:`_hiccup_meter` per CPU."""

    def __enter__(self) -> Hiccups:
        ctx = mp.get_context("spawn")
        self._stop = ctx.Event()
        self._out: Any = ctx.Queue()
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        ready = ctx.Semaphore(0)
        self._procs = [
            ctx.Process(target=_hiccup_meter, args=(c, self._stop, self._out, ready), daemon=True)
            for c in cpus
        ]
        for p in self._procs:
            p.start()
        for _ in self._procs:  # every meter runs before the phase starts
            ready.acquire(timeout=120)
        self.report = "platform: no hiccup meter"
        self.stalls: list[tuple[float, float]] = []
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        rows = sorted((self._out.get(timeout=30) for _ in self._procs), key=lambda r: r[0])
        for p in self._procs:
            p.join(timeout=10)
        self.stalls = [(a, b) for row in rows for a, b in row[7]]
        self.report = "    platform (FIFO-99 sleeper per CPU, 1 ms period): " + "; ".join(
            f"cpu{c}{'' if rt else ' (not RT)'}: {n} wake-ups, p99.99 {p:.0f} µs, "
            f"max {mx:.0f} µs, >1 ms {n1}, >2 ms {n2}"
            for c, rt, n, p, mx, n1, n2, _ in rows
        )

    def attribute(self, rtt: list[float], starts: list[float], late_s: float = 2e-3) -> str:
        """How many late replies were in flight while a FIFO-99 sleeper was stalled > 1 ms."""
        late = [(t, t + r) for r, t in zip(rtt, starts, strict=True) if r > late_s]
        hit = sum(1 for a, b in late if any(s < b and e > a for s, e in self.stalls))
        return (
            f"    {hit} of {len(late)} late replies were in flight during a > 1 ms stall "
            "of the FIFO-99 sleeper (on either CPU)"
        )


def _cpu_s(pid: int | None) -> float:
    """CPU time [s] (user + system) of process ``pid`` and its waited-for children so far
    (``/proc/PID/stat``; 0 where unreadable)."""
    if pid is None:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return sum(int(x) for x in fields[11:13]) / os.sysconf("SC_CLK_TCK")


def tuning_env(kind: str) -> tuple[dict[str, str], frozenset[int] | None]:
    """(server environment, CPUs of the controller client) for ``--tuning``: ``realtime`` is
    exactly ``cdpr serve --realtime`` (:func:`service.realtime.realtime_profile`), with the
    stream plane on any free port."""
    if kind == "none":
        return {}, None
    profile = realtime_profile(0)
    profile["stream_port"] = 0
    env = {f"CDPR_{key.upper()}": str(value) for key, value in profile.items()}
    cpus = profile.get("stream_cpus")
    return env, (parse_cpus(str(cpus)) if cpus else None)


@contextlib.contextmanager
def pinned(cpus: frozenset[int] | None):  # type: ignore[no-untyped-def]
    """Run the calling thread on ``cpus`` for the block (no-op for None)."""
    if cpus is None:
        yield
        return
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, cpus)
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def _load() -> str:
    """The host's load averages (1, 5, 15 min), for the phase headers."""
    return ", ".join(f"{x:.1f}" for x in os.getloadavg())


def phase2_clients(
    pinning: str,
    ticks: str,
    client_cpus: frozenset[int] | None,
    period_s: float,
    plane_cpus: frozenset[int] | None = None,
) -> list[tuple[frozenset[int] | None, float | None]]:
    """(CPUs, tick offset [s]) of the four clients of phase 2. ``pinning``: ``spread`` client
    k on the k-th CPU of this process's (round robin), ``stream`` all on the controller CPUs
    (``--client-cpus``), ``other`` all on the CPUs this process may use but the stream's
    (``CDPR_STREAM_CPUS``), ``float`` unpinned. ``ticks``: ``staggered`` client k sends at
    k/4 of the period on the common grid, ``aligned`` all four at once, ``free`` no barrier
    and no grid (each client's own clock)."""
    allowed = sorted(os.sched_getaffinity(0))
    others = frozenset(allowed) - (plane_cpus or frozenset()) or frozenset(allowed)
    out: list[tuple[frozenset[int] | None, float | None]] = []
    for k in range(4):
        cpus = {
            "spread": frozenset({allowed[k % len(allowed)]}),
            "stream": client_cpus,
            "other": others,
            "float": None,
        }[pinning]
        offset = {"staggered": k * period_s / 4, "aligned": 0.0, "free": None}[ticks]
        out.append((cpus, offset))
    return out


def describe_phase2(four: list[tuple[frozenset[int] | None, float | None]], args: Any) -> str:
    """One phrase: where the four clients run and when they send."""
    where = ", ".join("any" if c is None else ",".join(map(str, sorted(c))) for c, _ in four)
    when = {
        "staggered": "ticks staggered by a quarter period, the four echo blocks at the same "
        "time and the four stream blocks at the same time",
        "aligned": "all four send at the same tick, the four echo blocks at the same time and "
        "the four stream blocks at the same time",
        "free": "each client on its own clock, blocks not synchronised",
    }[args.phase2_ticks]
    rt = f"SCHED_FIFO {args.client_rt}" if args.client_rt else "ordinary scheduling"
    return f"clients on CPUs {where}, {rt}; {when}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="per stream phase (default 60)")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--workspace-points", type=int, default=50_000)
    ap.add_argument("--rest-seconds", type=float, default=10.0)
    ap.add_argument("--rest-clients", type=int, default=8, help="client processes of phase 4")
    ap.add_argument(
        "--rest-rounds",
        type=int,
        default=2,
        help="phase 4: /health and /distribute alternate this many times",
    )
    ap.add_argument(
        "--tuning",
        choices=("realtime", "none"),
        default="realtime",
        help="server host tuning (see the module docstring)",
    )
    ap.add_argument(
        "--encodings",
        default="msgpack,json",
        help="comma-separated, for every stream phase (default msgpack,json)",
    )
    ap.add_argument(
        "--phases",
        default="0,1,2,3,4",
        help="comma-separated phases to run (default all: 0,1,2,3,4)",
    )
    ap.add_argument(
        "--client-rt",
        type=int,
        default=None,
        metavar="PRIORITY",
        help="run the controller clients of phases 1-3 at SCHED_FIFO PRIORITY, as a "
        "real-time controller runs (default: 40 under --tuning realtime, else "
        "ordinary; 0: ordinary scheduling)",
    )
    ap.add_argument(
        "--server-env",
        action="append",
        default=[],
        metavar="CDPR_X=VALUE",
        help="extra server setting (repeatable), e.g. CDPR_STREAM_PREWARM_US=300; "
        "CDPR_X= removes one the tuning sets",
    )
    ap.add_argument(
        "--with-client",
        action="store_true",
        help="phase 1 also times cdpr_client's Client.stream().step (reply validation included)",
    )
    ap.add_argument(
        "--phase2-pinning",
        choices=("spread", "stream", "other", "float"),
        default="other",
        help="phase 2: the four clients each on one CPU round robin, all on the "
        "controller CPUs (--client-cpus), all on the CPUs the stream plane does not use "
        "(default: the stream CPU's real-time budget is the plane's), or unpinned",
    )
    ap.add_argument(
        "--phase2-ticks",
        choices=("staggered", "aligned", "free"),
        default="staggered",
        help="phase 2: the four clients send a quarter period apart (default) or at the same "
        "tick, their echo blocks and their stream blocks at the same time; free: each on its "
        "own clock, blocks not synchronised",
    )
    ap.add_argument(
        "--job-client",
        choices=("process", "thread"),
        default="process",
        help="phase 3: the job-submitting client in its own process (default) or in a thread "
        "of the controller client's process (sharing its GIL)",
    )
    ap.add_argument(
        "--client-cpus",
        default=None,
        help="CPUs of the controller client of phases 1 and 3, e.g. 1 or 0-1 "
        "(default: the stream CPUs under --tuning realtime, else any)",
    )
    args = ap.parse_args()
    cycles = int(args.seconds * args.rate)
    encodings = [e.strip() for e in args.encodings.split(",") if e.strip()]
    phases = {int(p) for p in args.phases.split(",") if p.strip()}
    env, client_cpus = tuning_env(args.tuning)
    if args.client_rt is None:
        args.client_rt = 40 if args.tuning == "realtime" else 0
    args.client_rt = args.client_rt or None
    if args.client_cpus is not None:
        client_cpus = parse_cpus(args.client_cpus)
    env["CDPR_STREAM_ECHO"] = "true"  # the reference of phases 1-3 (off in production)
    for item in args.server_env:
        key, _, value = item.partition("=")
        if value:
            env[key] = value
        else:
            env.pop(key, None)

    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp) / "bench.sqlite3", token=TOKEN, env=env) as srv,
    ):
        url = srv.url
        print(
            f"server: {url} (uvicorn subprocess, pid {srv.proc.pid if srv.proc else '?'}), "
            f"tuning {args.tuning}: "
            + (", ".join(f"{k}={v}" for k, v in env.items() if v) or "defaults")
            + (f"; controller client on CPUs {sorted(client_cpus)}" if client_cpus else "")
        )
        with Client(url, token=TOKEN) as c:
            plane = c.stream_port()
        print(
            "streams: "
            + (
                f"dedicated stream plane on port {plane}"
                if plane is not None
                else "served by the HTTP event loop"
            )
        )
        # reference under the same host state (the server's latency request is system-wide)
        with pinned(client_cpus):
            hot = np.asarray(in_process_reference(min(cycles, 5000))) * 1e6
            ref = np.asarray(in_process_reference(min(cycles, 2500), args.rate)) * 1e6
        ref_p50 = float(np.percentile(ref, 50))
        print(
            f"reference: in-process distribute (intermediate, ν=0.5), back to back: "
            f"p50 = {np.percentile(hot, 50):.1f} µs, p99 = {np.percentile(hot, 99):.1f} µs; "
            f"paced at {args.rate:g} Hz (idle gaps as in the stream): p50 = {ref_p50:.1f} µs, "
            f"p99 = {np.percentile(ref, 99):.1f} µs"
        )
        if 0 in phases:
            print(
                "\n[0] server compute per message in-process (StreamSession.handle: decode, "
                "solve, encode; back to back) vs the kernel per distribution in batch"
            )
            for enc in encodings:
                with pinned(client_cpus):
                    handle_us, kernel_us = in_process_compute(enc, min(cycles, 10_000))
                ratio = handle_us / kernel_us
                print(
                    f"stream {enc:<8} handle p50 = {handle_us:.1f} µs, kernel (distribute_batch"
                    f", intermediate) = {kernel_us:.2f} µs/distribution, ratio = {ratio:.2f} "
                    f"(target ≤ 2.5) {'OK' if ratio <= 2.5 else 'MISSED'}"
                )
        if 1 in phases:
            print(
                f"\n[1] one stream, {args.rate:g} Hz, {cycles} cycles, against the bare echo "
                "(same transport, port and frames, alternating in ten blocks)"
            )
        host = _ws_host(url, plane)
        period = 1.0 / args.rate
        for enc in encodings if 1 in phases else []:
            print(f"    load average {_load()}")
            with Hiccups() as hic, pinned(client_cpus):
                res = paired_round_trips(
                    (host, enc, cycles, args.rate, 10, args.client_rt, None, None)
                )
            print(goal_line(f"stream {enc}", [res], period))
            print(hic.report)
            print(hic.attribute(res["stream"], res["stream_starts"], period))
            if args.with_client:
                starts: list[float] = []
                with pinned(client_cpus):
                    rtt, server = stream_round_trips(
                        url, TOKEN, encoding=enc, cycles=cycles, rate_hz=args.rate, starts=starts
                    )
                st = summarize(f"stream {enc} (Client.step)", rtt, server, late_us=period * 1e6)
                print(st.line(), f" ratio rtt/in-process = {st.p50_us / ref_p50:.2f}")

        ctx = mp.get_context("spawn")
        plane_cpus = parse_cpus(env["CDPR_STREAM_CPUS"]) if env.get("CDPR_STREAM_CPUS") else None
        four = phase2_clients(
            args.phase2_pinning, args.phase2_ticks, client_cpus, period, plane_cpus
        )
        for enc in encodings if 2 in phases else []:
            print(
                f"\n[2] four simultaneous streams ({enc}), {cycles} cycles each, each against "
                f"its own bare echo (alternating blocks; {describe_phase2(four, args)}); "
                f"load average {_load()}"
            )
            barrier = None if args.phase2_ticks == "free" else ctx.Barrier(4)
            with (
                Hiccups() as hic,
                ctx.Pool(4, initializer=_client_init, initargs=(barrier,)) as pool,
            ):
                results = pool.map(
                    paired_round_trips,
                    [
                        (host, enc, cycles, args.rate, 10, args.client_rt, cpus, offset)
                        for cpus, offset in four
                    ],
                    chunksize=1,
                )
            for k, res in enumerate(results):
                print("    " + goal_line(f"stream {k + 1}/4", [res], period))
            print(goal_line(f"all 4 streams {enc}", results, period))
            shared, n_late = shared_late(
                [(r["stream"], [], r["stream_starts"]) for r in results], period
            )
            print(
                f"    {shared} of {n_late} late replies start within 3 ms of a late reply on "
                "another stream (one stall, several streams)"
            )
            print(hic.report)
            print(
                hic.attribute(
                    [x for r in results for x in r["stream"]],
                    [t for r in results for t in r["stream_starts"]],
                    period,
                )
            )

        n = int(round(args.workspace_points ** (1 / 3)))
        for enc in encodings if 3 in phases else []:
            print(
                f"\n[3] one stream ({enc}) while {n**3}-pose workspace jobs run back to "
                "back in the job pool (two submitted at a time; the client polls progress "
                "every 50 ms, "
                f"from {'a thread of the controller' if args.job_client == 'thread' else 'its own'}"
                f" process); load average {_load()}"
            )
            stop: Any = ctx.Event() if args.job_client == "process" else threading.Event()
            box: Any = ctx.Queue() if args.job_client == "process" else queue.Queue()
            running: Any = ctx.Event() if args.job_client == "process" else threading.Event()
            submitter: Any = (ctx.Process if args.job_client == "process" else threading.Thread)(
                target=_job_client, args=(url, n, stop, box, running), daemon=True
            )
            submitter.start()
            running.wait(timeout=300)  # the first job runs: the controller starts
            with Hiccups() as hic, pinned(client_cpus):
                res = paired_round_trips(
                    (host, enc, cycles, args.rate, 10, args.client_rt, None, None)
                )
            stop.set()
            spans, done = box.get(timeout=600)
            submitter.join(timeout=60)
            print(goal_line(f"stream {enc} during jobs", [res], period))
            print(hic.report)
            print(hic.attribute(res["stream"], res["stream_starts"], period))
            busy = sum(done)
            print(
                f"    {len(done)} jobs of {n**3} poses ran ({busy:.1f} s of worker compute, "
                f"median {np.median(done) if done else float('nan'):.2f} s per job); a job "
                f"ran during {100 * covered(res['stream_blocks'], spans):.0f} % of the stream "
                f"blocks and {100 * covered(res['echo_blocks'], spans):.0f} % of the echo "
                "blocks"
            )

        if 4 in phases:
            print(
                f"\n[4] REST /distribute and /health, {args.rest_clients} client processes each, "
                f"{args.rest_rounds} alternating rounds"
            )
            # one process per client: eight threads of one client process would queue for its
            # GIL (5 ms switch interval) and make the latency tail the client's
            pid = srv.proc.pid if srv.proc else None
            runs: dict[str, list[tuple[Any, float, float]]] = {"health": [], "distribute": []}
            for _ in range(args.rest_rounds):
                for kind, load in (("health", rest_health), ("distribute", rest_distribute)):
                    cpu0 = _cpu_s(pid)
                    r = load(
                        url,
                        TOKEN,
                        clients=args.rest_clients,
                        seconds=args.rest_seconds,
                        processes=True,
                    )
                    runs[kind].append(
                        (r, (_cpu_s(pid) - cpu0) / max(1, r.n) * 1e6, r.extra["client_cpu_us"])
                    )
            for kind in ("health", "distribute"):
                for r, server_us, client_us in runs[kind]:
                    print(
                        f"{r.name}: {r.extra['requests_per_s']:.0f} req/s, p50 = "
                        f"{r.p50_us:.0f} µs, p99 = {r.p99_us:.0f} µs (p99/p50 = "
                        f"{r.p99_us / r.p50_us:.2f}), max = {r.max_us:.0f} µs; CPU per "
                        f"request: server {server_us:.0f} µs, clients {client_us:.0f} µs"
                    )
            shares = [
                d[0].extra["requests_per_s"] / h[0].extra["requests_per_s"]
                for h, d in zip(runs["health"], runs["distribute"], strict=True)
            ]
            # server and clients share the CPUs: when they are the bottleneck, the share is the
            # ratio of the total CPU per request (server + clients) of the two routes
            cpu_shares = [
                (h[1] + h[2]) / (d[1] + d[2])
                for h, d in zip(runs["health"], runs["distribute"], strict=True)
            ]
            # the server's own CPU per request (its process's CPU time over the round ÷ the
            # requests answered): with the clients on other cores, a single server process is
            # the bottleneck and /distribute's share is /health's server cost ÷ its own
            server_ratios = [
                d[1] / h[1] if h[1] > 0 else math.nan
                for h, d in zip(runs["health"], runs["distribute"], strict=True)
            ]
            print(
                "    server CPU per request, /distribute ÷ /health = "
                f"{', '.join(f'{x:.2f}' for x in server_ratios)} (the share a server-bound "
                f"host allows: {', '.join(f'{100 / x:.0f}' for x in server_ratios)} %)"
            )
            st = runs["distribute"][-1][0]
            tail = st.p99_us / st.p50_us
            print(
                "    CPU per request (server + clients), /health ÷ /distribute = "
                f"{', '.join(f'{100 * x:.0f}' for x in cpu_shares)} % (the share CPU-bound "
                "clients and server allow)"
            )
            print(
                f"    /distribute throughput = "
                f"{', '.join(f'{100 * x:.0f}' for x in shares)} % of /health's (target ≥ 75 %)"
                f", p99/p50 = {tail:.2f} (target ≤ 3), ratio p50/in-process = "
                f"{st.p50_us / ref_p50:.1f} "
                f"{'OK' if min(shares) >= 0.75 and tail <= 3 else 'MISSED'}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
