"""Service benchmark against a real uvicorn on 127.0.0.1 (started here as a subprocess).

    .venv/bin/python bench/bench_service.py               # 60 s per stream phase (30,000 cycles)
    .venv/bin/python bench/bench_service.py --seconds 10  # shorter

Phases (ROWC, method ``intermediate`` = SOTDA corners + ν = 0.5, water-jet wrench 30 N along y):
  1. one stream at 500 Hz, msgpack and JSON: round trip p50 / p99 / max, replies > 2 ms
     (targets: p50 ≤ 300 µs, p99 ≤ 1 ms, none > 2 ms);
  2. four simultaneous streams (one client process each), msgpack and JSON;
  3. one stream while 50,000-pose workspace jobs run back to back in the job pool
     (target ≤ 0.1 % late), msgpack and JSON;
  4. REST /distribute with 8 concurrent clients: requests/s, p50 and p99, next to the same load
     on ``GET /health`` (targets: /distribute ≥ 50 % of /health's requests/s, p99 ≤ 3 × p50).
Reference measured in the same run: the in-process ``solvers.tension.distribute`` time for the
same states, so ``ratio = round trip / in-process compute`` shows the service overhead, and
  0. the server compute per message in-process (``StreamSession.handle``: decode, solve, encode),
     back to back, against the compiled kernel's cost per distribution in batch
     (``solvers.tension.distribute_batch`` on the same states; target ≤ 2.5 ×);
  1. a bare websocket echo (``CDPR_STREAM_ECHO=true``: the stream's open checks and reader loop on
     the same port, answering each frame with itself), timed with the same client transport and
     frames as the stream, the two alternating in ten blocks (target: stream round trip
     p50 ≤ 1.5 × the echo's).

Host tuning (``--tuning``, default ``realtime``): the server is started as deploy/cdpr.env's
real-time profile configures it: ``CDPR_CPU_DMA_LATENCY_US=0`` (no deep CPU idle states while it
runs), ``CDPR_GIL_SWITCH_INTERVAL_US=250``, ``CDPR_STREAM_RT_PRIORITY=50`` (SCHED_FIFO stream
loop) and, with ≥ 2 CPUs, the stream plane (``CDPR_STREAM_PORT=0``: a child process serving only
the stream) on ``CDPR_STREAM_CPUS`` = the first CPU, the HTTP loop and the job workers on the
others (``CDPR_HTTP_CPUS``, ``CDPR_JOB_CPUS``). The controller client of phases 1 and 3 runs on
the stream CPU too (it alternates with the server: it waits while the server answers); the four
clients of phase 2 float. ``cdpr_client`` finds the plane's port through ``/ready``.
``--tuning none`` starts the server with the defaults (no pinning, no latency request) for
comparison.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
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


def _one_stream(args: tuple[str, str, int, float]) -> tuple[list[float], list[float],
                                                             list[float]]:
    url, encoding, cycles, rate = args
    starts: list[float] = []
    rtt, server = stream_round_trips(url, TOKEN, encoding=encoding, cycles=cycles, rate_hz=rate,
                                     starts=starts)
    return rtt, server, starts


def shared_late(results: list[tuple[list[float], list[float], list[float]]],
                late_s: float = 2e-3, window_s: float = 3e-3) -> tuple[int, int]:
    """(late replies that start within ``window_s`` of a late reply on another stream, all
    late replies): one stall seen by several streams (server or platform) vs. one stream's."""
    events = [(t, k) for k, (rtt, _, st) in enumerate(results)
              for r, t in zip(rtt, st, strict=True) if r > late_s]
    shared = sum(1 for t, k in events
                 if any(k2 != k and abs(t - t2) < window_s for t2, k2 in events))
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
        distribute(robot, np.array(_pose(i)), external_wrench=WRENCH, method="intermediate",
                   nu=0.5, context=ctx)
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


def in_process_compute(encoding: str, cycles: int, method: str = "intermediate",
                       nu: float = 0.5) -> tuple[float, float]:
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
        state = AppState(settings=settings, db=db, registry=Registry(db), metrics=metrics,
                         jobs=JobRunner(db, metrics, 1, None, settings.job_nice), token=None)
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
        distribute_batch(robot, poses[k:k + chunk], external_wrench=WRENCH, method=method,
                         nu=nu)
        per_chunk.append(time.perf_counter() - t0)
    return float(np.percentile(times, 50)) * 1e6, float(np.median(per_chunk)) / chunk * 1e6


def echo_reference(base: str, plane: int | None, encoding: str, cycles: int,
                   rate: float, blocks: int = 10) -> tuple[float, float]:
    """(stream p50, echo p50) [µs]: the same frames on the stream and on the bare echo, the
    same transport (cdpr_client's SansIOTransport), the same port (the plane's, if any); the
    two alternate in ``blocks`` blocks so that both see the same host load."""
    host = base.replace("http://", "ws://")
    if plane is not None:
        host = host.rsplit(":", 1)[0] + f":{plane}"
    frames = encoded_frames(encoding, cycles)
    rtt: dict[str, list[float]] = {"stream": [], "echo": []}
    with contextlib.ExitStack() as stack:
        transports = {}
        for name, path in (("echo", "stream-echo"),
                           ("stream", "stream?method=intermediate&nu=0.5")):
            t = SansIOTransport(f"{host}/api/v1/robots/rowc/{path}", encoding=encoding,
                                token=TOKEN)  # type: ignore[arg-type]
            stack.callback(t.close)
            frame_round_trips(t, frames[:200], rate_hz=rate, warmup=200)
            transports[name] = t
        size = max(1, cycles // blocks)
        for k in range(0, cycles, size):
            for name, t in transports.items():
                times, answers = frame_round_trips(t, frames[k:k + size], rate_hz=rate,
                                                   warmup=0)
                if name == "echo":
                    assert answers == frames[k:k + size], "the echo changed a frame"
                rtt[name] += times
    return (float(np.percentile(rtt["stream"], 50)) * 1e6,
            float(np.percentile(rtt["echo"], 50)) * 1e6)


def _hiccup_meter(cpu: int, stop: Any, out: Any, period: float = 1e-3) -> None:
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
    out.put((cpu, rt, len(a), float(np.percentile(a, 99.99)), float(a.max()),
             int(np.sum(a > 1000)), int(np.sum(a > 2000)), stalls))


class Hiccups:
    """``with Hiccups() as h: ...; print(h.report)``: one :func:`_hiccup_meter` per CPU."""

    def __enter__(self) -> Hiccups:
        ctx = mp.get_context("spawn")
        self._stop = ctx.Event()
        self._out: Any = ctx.Queue()
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        self._procs = [ctx.Process(target=_hiccup_meter, args=(c, self._stop, self._out),
                                   daemon=True) for c in cpus]
        for p in self._procs:
            p.start()
        time.sleep(0.5)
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
            f"max {mx:.0f} µs, >1 ms {n1}, >2 ms {n2}" for c, rt, n, p, mx, n1, n2, _ in rows)

    def attribute(self, rtt: list[float], starts: list[float], late_s: float = 2e-3) -> str:
        """How many late replies were in flight while a FIFO-99 sleeper was stalled > 1 ms."""
        late = [(t, t + r) for r, t in zip(rtt, starts, strict=True) if r > late_s]
        hit = sum(1 for a, b in late if any(s < b and e > a for s, e in self.stalls))
        return (f"    {hit} of {len(late)} late replies were in flight during a > 1 ms stall "
                "of the FIFO-99 sleeper (on either CPU)")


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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="per stream phase (default 60)")
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--workspace-points", type=int, default=50_000)
    ap.add_argument("--rest-seconds", type=float, default=10.0)
    ap.add_argument("--tuning", choices=("realtime", "none"), default="realtime",
                    help="server host tuning (see the module docstring)")
    ap.add_argument("--encodings", default="msgpack,json",
                    help="comma-separated, for every stream phase (default msgpack,json)")
    ap.add_argument("--phases", default="0,1,2,3,4",
                    help="comma-separated phases to run (default all: 0,1,2,3,4)")
    ap.add_argument("--client-cpus", default=None,
                    help="CPUs of the controller client of phases 1 and 3, e.g. 1 or 0-1 "
                         "(default: the stream CPUs under --tuning realtime, else any)")
    args = ap.parse_args()
    cycles = int(args.seconds * args.rate)
    encodings = [e.strip() for e in args.encodings.split(",") if e.strip()]
    phases = {int(p) for p in args.phases.split(",") if p.strip()}
    env, client_cpus = tuning_env(args.tuning)
    if args.client_cpus is not None:
        client_cpus = parse_cpus(args.client_cpus)
    env["CDPR_STREAM_ECHO"] = "true"  # the reference of phase 1 (off in production)

    with tempfile.TemporaryDirectory() as tmp, LiveServer(Path(tmp) / "bench.sqlite3",
                                                          token=TOKEN, env=env) as srv:
        url = srv.url
        print(f"server: {url} (uvicorn subprocess, pid {srv.proc.pid if srv.proc else '?'}), "
              f"tuning {args.tuning}: "
              + (", ".join(f"{k}={v}" for k, v in env.items() if v) or "defaults")
              + (f"; controller client on CPUs {sorted(client_cpus)}" if client_cpus else ""))
        with Client(url, token=TOKEN) as c:
            plane = c.stream_port()
        print("streams: " + (f"dedicated stream plane on port {plane}" if plane is not None
                             else "served by the HTTP event loop"))
        # reference under the same host state (the server's latency request is system-wide)
        with pinned(client_cpus):
            hot = np.asarray(in_process_reference(min(cycles, 5000))) * 1e6
            ref = np.asarray(in_process_reference(min(cycles, 2500), args.rate)) * 1e6
        ref_p50 = float(np.percentile(ref, 50))
        print(f"reference: in-process distribute (intermediate, ν=0.5), back to back: "
              f"p50 = {np.percentile(hot, 50):.1f} µs, p99 = {np.percentile(hot, 99):.1f} µs; "
              f"paced at {args.rate:g} Hz (idle gaps as in the stream): p50 = {ref_p50:.1f} µs, "
              f"p99 = {np.percentile(ref, 99):.1f} µs")
        if 0 in phases:
            print("\n[0] server compute per message in-process (StreamSession.handle: decode, "
                  "solve, encode; back to back) vs the kernel per distribution in batch")
            for enc in encodings:
                with pinned(client_cpus):
                    handle_us, kernel_us = in_process_compute(enc, min(cycles, 10_000))
                ratio = handle_us / kernel_us
                print(f"stream {enc:<8} handle p50 = {handle_us:.1f} µs, kernel (distribute_batch"
                      f", intermediate) = {kernel_us:.2f} µs/distribution, ratio = {ratio:.2f} "
                      f"(target ≤ 2.5) {'OK' if ratio <= 2.5 else 'MISSED'}")
        print(f"\n[1] one stream, {args.rate:g} Hz, {cycles} cycles")
        for enc in encodings if 1 in phases else []:
            with pinned(client_cpus):
                stream_p50, echo_p50 = echo_reference(url, plane, enc, cycles, args.rate)
            ratio = stream_p50 / echo_p50
            print(f"stream {enc} vs bare echo (same transport, port and frames): round trip p50 "
                  f"{stream_p50:.1f} µs vs {echo_p50:.1f} µs, ratio = {ratio:.2f} (target ≤ 1.5) "
                  f"{'OK' if ratio <= 1.5 else 'MISSED'}")
            starts: list[float] = []
            with Hiccups() as hic, pinned(client_cpus):
                rtt, server = stream_round_trips(url, TOKEN, encoding=enc, cycles=cycles,
                                                 rate_hz=args.rate, starts=starts)
            st = summarize(f"stream {enc}", rtt, server)
            verdict = ("OK" if st.p50_us <= 300 and st.p99_us <= 1000 and st.late == 0
                       else "MISSED")
            print(st.line(), f" ratio rtt/in-process = {st.p50_us / ref_p50:.2f}", verdict)
            print(hic.report)
            print(hic.attribute(rtt, starts))

        ctx = mp.get_context("spawn")
        for enc in encodings if 2 in phases else []:
            print(f"\n[2] four simultaneous streams ({enc}), {cycles} cycles each")
            with Hiccups() as hic, ctx.Pool(4) as pool:
                results = pool.map(_one_stream, [(url, enc, cycles, args.rate)] * 4)
            for k, (rtt, server, _) in enumerate(results):
                print(summarize(f"stream {k + 1}/4 {enc}", rtt, server).line())
            allr = [x for r, _, _ in results for x in r]
            st = summarize(f"all 4 streams {enc}", allr,
                           [s for _, ss, _ in results for s in ss])
            verdict = ("OK" if st.p50_us <= 300 and st.p99_us <= 1000 and st.late == 0
                       else "MISSED")
            print(st.line(), verdict)
            shared, n_late = shared_late(results)
            print(f"    {shared} of {n_late} late replies start within 3 ms of a late reply on "
                  "another stream (one stall, several streams)")
            print(hic.report)
            print(hic.attribute([x for r, _, _ in results for x in r],
                                [t for _, _, ts in results for t in ts]))

        n = int(round(args.workspace_points ** (1 / 3)))
        for enc in encodings if 3 in phases else []:
            print(f"\n[3] one stream ({enc}) while {n ** 3}-pose workspace jobs run back to "
                  "back in the job pool (the submitting client polls progress every 50 ms)")
            stop = threading.Event()
            done: list[float] = []

            def jobs(stop: threading.Event = stop, done: list[float] = done) -> None:
                with Client(url, token=TOKEN) as c:
                    while not stop.is_set():
                        job = c.submit_workspace("rowc", include_points=False,
                                                 region={"kind": "grid", "shape": [n, n, n]})
                        res = c.wait_job(job.id, poll=0.05)
                        done.append(float(res.result["elapsed_s"]))

            worker = threading.Thread(target=jobs)
            worker.start()
            time.sleep(1.0)
            starts3: list[float] = []
            with Hiccups() as hic, pinned(client_cpus):
                rtt, server = stream_round_trips(url, TOKEN, encoding=enc, cycles=cycles,
                                                 rate_hz=args.rate, warmup=0, starts=starts3)
            stop.set()
            worker.join()
            st = summarize(f"stream {enc} during jobs", rtt, server)
            print(st.line(), "OK" if st.late <= 0.001 * st.n else "MISSED")
            print(hic.report)
            print(hic.attribute(rtt, starts3))
            busy = sum(done)
            print(f"    {len(done)} jobs of {n ** 3} poses ran ({busy:.1f} s of worker compute, "
                  f"median {np.median(done) if done else float('nan'):.2f} s per job)")

        if 4 in phases:
            print("\n[4] REST /distribute and /health, 8 concurrent clients each")
            # one process per client: eight threads of one client process would queue for its
            # GIL (5 ms switch interval) and make the latency tail the client's
            health = rest_health(url, TOKEN, clients=8, seconds=args.rest_seconds,
                                 processes=True)
            st = rest_distribute(url, TOKEN, clients=8, seconds=args.rest_seconds,
                                 processes=True)
            for r in (health, st):
                print(f"{r.name}: {r.extra['requests_per_s']:.0f} req/s, p50 = {r.p50_us:.0f} µs, "
                      f"p99 = {r.p99_us:.0f} µs (p99/p50 = {r.p99_us / r.p50_us:.2f}), "
                      f"max = {r.max_us:.0f} µs")
            share = st.extra["requests_per_s"] / health.extra["requests_per_s"]
            tail = st.p99_us / st.p50_us
            print(f"    /distribute throughput = {100 * share:.0f} % of /health's (target ≥ 50 %), "
                  f"p99/p50 = {tail:.2f} (target ≤ 3), ratio p50/in-process = "
                  f"{st.p50_us / ref_p50:.1f} "
                  f"{'OK' if share >= 0.5 and tail <= 3 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
