"""Round-trip measurement of the control stream and REST distribute (``cdpr bench`` and
bench/bench_service.py). Client side only: talks to a running server through the client, and
needs nothing beyond the client's own dependencies (no numpy: percentiles from the standard
library, numpy's default "linear" definition)."""

from __future__ import annotations

import multiprocessing as mp
import statistics
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal, cast

from api_schemas.stream import Encoding
from api_schemas.tension import DistributionMethod
from cdpr_client import Client, StreamTransport


@dataclass
class Stats:
    """Round-trip statistics [µs] and the replies later than ``late_us``."""

    name: str
    n: int
    p50_us: float
    p99_us: float
    max_us: float
    mean_us: float
    late: int
    late_us: float
    server_p50_us: float
    extra: dict[str, Any] = field(default_factory=dict)

    def line(self) -> str:
        share = 100 * self.late / max(1, self.n)
        return (
            f"{self.name:<34} n={self.n:>6}  p50={self.p50_us:7.1f} µs  "
            f"p99={self.p99_us:7.1f} µs  max={self.max_us:8.1f} µs  "
            f"late(>{self.late_us / 1000:g} ms)={self.late} ({share:.3f} %)"
            f"  server p50={self.server_p50_us:.1f} µs"
        )


def percentile(ordered: list[float], q: float) -> float:
    """The q-th percentile (0 ≤ q ≤ 100) of ascending values, interpolated linearly between the
    closest ranks (numpy.percentile's default method)."""
    position = (len(ordered) - 1) * q / 100.0
    lower = int(position)
    upper = min(lower + 1, len(ordered) - 1)
    return ordered[lower] + (ordered[upper] - ordered[lower]) * (position - lower)


def summarize(
    name: str, rtt: list[float], server: list[float], late_us: float = 2000.0, **extra: Any
) -> Stats:
    """Statistics of ``rtt`` [s]; an empty sample (a run too short to finish one request)
    gives n = 0 and NaN figures instead of an error."""
    if not rtt:
        nan = float("nan")
        return Stats(
            name=name,
            n=0,
            p50_us=nan,
            p99_us=nan,
            max_us=nan,
            mean_us=nan,
            late=0,
            late_us=late_us,
            server_p50_us=nan,
            extra=extra,
        )
    us = sorted(x * 1e6 for x in rtt)
    return Stats(
        name=name,
        n=len(us),
        p50_us=percentile(us, 50),
        p99_us=percentile(us, 99),
        max_us=us[-1],
        mean_us=statistics.fmean(us),
        late=sum(x > late_us for x in us),
        late_us=late_us,
        server_p50_us=float(statistics.median(server)) if server else float("nan"),
        extra=extra,
    )


def paced(cycles: int, rate_hz: float, spin_us: float = 150.0) -> Iterator[int]:
    """0 … cycles-1, each yielded at its tick of ``rate_hz`` (sleep most of the gap, then spin
    the last ``spin_us`` to the tick: a spinning client would steal a core); no pacing for
    ``rate_hz`` = 0."""
    period = 1.0 / rate_hz if rate_hz > 0 else 0.0
    spin = spin_us * 1e-6
    next_t = time.perf_counter()
    for i in range(cycles):
        if period:
            next_t += period
            slack = next_t - time.perf_counter()
            if slack > spin:
                time.sleep(slack - spin)
            while time.perf_counter() < next_t:
                pass
        yield i


def stream_round_trips(
    url: str,
    token: str | None,
    *,
    robot: str = "rowc",
    encoding: Encoding = "msgpack",
    method: str = "intermediate",
    nu: float = 0.5,
    cycles: int = 1000,
    rate_hz: float = 500.0,
    external_wrench: list[float] | None = None,
    warmup: int = 200,
    spin_us: float = 150.0,
    starts: list[float] | None = None,
) -> tuple[list[float], list[float]]:
    """Send ``cycles`` messages paced at ``rate_hz`` (:func:`paced`); return the round-trip
    times [s] and the server compute times [µs]. ``starts`` (if given) receives each send time
    (``time.perf_counter``: CLOCK_MONOTONIC, comparable across processes on Linux)."""
    wrench = external_wrench if external_wrench is not None else [0, 30, 0, 0, 0, 0]
    rtt: list[float] = []
    server: list[float] = []
    stream_method = cast(DistributionMethod, method)
    with (
        Client(url, token=token) as c,
        c.stream(robot, encoding=encoding, method=stream_method, nu=nu, deadline=1.0) as s,
    ):
        for i in range(warmup):
            s.step({"pose": sweep_pose(i), "external_wrench": wrench}, deadline=30.0)
        for i in paced(cycles, rate_hz, spin_us):
            t0 = time.perf_counter()
            reply = s.step({"pose": sweep_pose(i), "external_wrench": wrench})
            rtt.append(time.perf_counter() - t0)
            server.append(reply.compute_us)
            if starts is not None:
                starts.append(t0)
    return rtt, server


def frame_round_trips(
    transport: StreamTransport,
    frames: list[str | bytes],
    *,
    rate_hz: float = 500.0,
    warmup: int = 200,
    starts: list[float] | None = None,
    spin_us: float = 150.0,
) -> tuple[list[float], list[str | bytes]]:
    """Send each of ``frames`` (already encoded) on ``transport`` paced at ``rate_hz`` (0: back
    to back; :func:`paced`, spinning the last ``spin_us`` [µs] before each tick, 0: sleeping to
    it) and wait for its answer: (round trips [s], answers). Nothing but the transport is
    timed, so the same call measures the control stream and a bare echo alike
    (bench/bench_service.py). ``starts`` (if given) receives each send time
    (``time.perf_counter``)."""
    for frame in frames[:warmup]:
        transport.send(frame)
        transport.recv(30.0)
    rtt: list[float] = []
    answers: list[str | bytes] = []
    for i in paced(len(frames), rate_hz, spin_us):
        t0 = time.perf_counter()
        transport.send(frames[i])
        answers.append(transport.recv(30.0))  # an overloaded host can stall for a second
        rtt.append(time.perf_counter() - t0)
        if starts is not None:
            starts.append(t0)
    return rtt, answers


def sweep_pose(i: int) -> list[float]:
    """A slow line along x (0.1 m/s at 500 Hz) back and forth around the ROWC reference pose."""
    x = 1.5 + 0.0002 * ((i % 2000) if (i // 2000) % 2 == 0 else 2000 - (i % 2000))
    return [x, 0.35, 0.59, 0.0, 0.0, 0.0]


def _rest_client(args: tuple[str, str | None, str, float, str, str]) -> tuple[list[float], float]:
    """One REST client: ``kind`` requests back to back until ``stop`` (``time.perf_counter``,
    CLOCK_MONOTONIC: comparable across processes on Linux), at least one; (latencies [s], the
    client's own CPU time for them [s])."""
    url, token, kind, stop, robot, method = args
    lat: list[float] = []
    cpu0 = time.process_time()
    with Client(url, token=token) as c:
        i = 0
        while i == 0 or time.perf_counter() < stop:
            t0 = time.perf_counter()
            if kind == "health":
                c.health()
            else:
                c.distribute(
                    robot,
                    pose=sweep_pose(i),
                    nu=0.5,
                    method=cast(DistributionMethod, method),
                    external_wrench=[0, 30, 0, 0, 0, 0],
                )
            lat.append(time.perf_counter() - t0)
            i += 1
    return lat, time.process_time() - cpu0


def rest_load(
    url: str,
    token: str | None,
    kind: Literal["health", "distribute"],
    *,
    clients: int = 8,
    seconds: float = 5.0,
    processes: bool = False,
    robot: str = "rowc",
    method: str = "intermediate",
) -> Stats:
    """``clients`` clients calling ``GET /health`` or ``POST …/distribute`` back to back for
    ``seconds``: threads of this process, or (``processes``) one process each, so that the
    clients do not queue for one GIL and the latency tail is the server's. Requests/s in
    ``extra['requests_per_s']``, the clients' CPU per request [µs] in
    ``extra['client_cpu_us']`` (with threads: the whole process's, GIL waits excluded)."""
    t_start = time.perf_counter()
    jobs = [(url, token, kind, t_start + seconds, robot, method)] * clients
    answers: list[tuple[list[float], float]]
    if processes:
        with mp.get_context("spawn").Pool(clients) as pool:  # start-up is not timed below
            pool.map(_rest_client, [(url, token, "health", 0.0, robot, method)] * clients)
            t_start = time.perf_counter()
            jobs = [(url, token, kind, t_start + seconds, robot, method)] * clients
            answers = pool.map(_rest_client, jobs)
    else:
        answers = [([], 0.0) for _ in range(clients)]

        def run(k: int) -> None:
            answers[k] = _rest_client(jobs[k])

        threads = [threading.Thread(target=run, args=(k,)) for k in range(clients)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    elapsed = time.perf_counter() - t_start
    flat = [x for xs, _ in answers for x in xs]
    # threads share one process clock: count it once
    cpu_s = sum(c for _, c in answers) if processes else max(c for _, c in answers)
    name = "REST health" if kind == "health" else "REST distribute"
    return summarize(
        f"{name} x{clients} {'processes' if processes else 'clients'}",
        flat,
        [],
        late_us=1e9,
        requests_per_s=len(flat) / elapsed,
        client_cpu_us=cpu_s / max(1, len(flat)) * 1e6,
    )


def rest_distribute(
    url: str,
    token: str | None,
    *,
    clients: int = 8,
    seconds: float = 5.0,
    robot: str = "rowc",
    method: str = "intermediate",
    processes: bool = False,
) -> Stats:
    """``clients`` clients posting /distribute for ``seconds``; requests/s and latency."""
    return rest_load(
        url,
        token,
        "distribute",
        clients=clients,
        seconds=seconds,
        processes=processes,
        robot=robot,
        method=method,
    )


def rest_health(
    url: str, token: str | None, *, clients: int = 8, seconds: float = 5.0, processes: bool = False
) -> Stats:
    """The same load on ``GET /health``: the server stack's own cost per request (reference)."""
    return rest_load(url, token, "health", clients=clients, seconds=seconds, processes=processes)
