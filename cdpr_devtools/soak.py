"""Soak run against a real server (bench/bench_soak.py and tests/service/test_service_soak.py).

Client side only, like cdpr_client/benchmark.py: :func:`run_soak` starts ``service.server`` in a
subprocess (cdpr_devtools.LiveServer) with the stream plane on (``CDPR_STREAM_PORT=0``) and, for
``seconds``, drives it with

- ``rest_clients`` REST threads: reads, /distribute, small synchronous workspace slices, robot
  writes with ``If-Match`` (each thread owns a robot; every acknowledged version is re-read at
  the end), deletes and re-creates of that robot, and ``invalid_share`` invalid requests;
- ``streams`` control streams (one process each, cdpr_client, msgpack) at ``rate_hz``, which
  reconnect after a disconnect;
- one job thread: workspace jobs back to back, every third cancelled while it runs, finished ones
  deleted every other time (429 answers are honoured with ``Retry-After``);
- chaos: a SIGKILL of the stream plane at 40 % of the run and of a job worker (while a job runs)
  at 60 %.

It samples the server's RSS every second and returns a :class:`SoakReport`.
"""

from __future__ import annotations

import contextlib
import copy
import multiprocessing as mp
import os
import random
import signal
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from cdpr_devtools import LiveServer

TOKEN = "soak-token-0123456789"
H = {"Authorization": f"Bearer {TOKEN}"}
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
WRENCH = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
JOB = {"region": {"kind": "grid", "shape": [20, 20, 20]}, "include_points": True}


@dataclass
class SoakReport:
    seconds: float
    rss_warm_mib: float = 0.0
    rss_end_mib: float = 0.0
    rss_max_mib: float = 0.0
    rss_children_end_mib: float = 0.0
    statuses: Counter[int] = field(default_factory=Counter)
    errors_5xx: list[str] = field(default_factory=list)
    transport_errors: int = 0
    writes_acked: int = 0
    writes_lost: list[str] = field(default_factory=list)
    etag_reuse: int = 0  # stale ETags of a deleted robot that matched its successor
    stream_replies: int = 0
    stream_late: int = 0
    stream_max_ms: float = 0.0
    stream_reconnects: int = 0
    jobs: Counter[str] = field(default_factory=Counter)
    jobs_429: int = 0
    db_mib: float = 0.0
    chaos: list[str] = field(default_factory=list)

    @property
    def count_5xx(self) -> int:
        return sum(n for s, n in self.statuses.items() if s >= 500)

    @property
    def rss_growth(self) -> float:
        """(end − warm-up) / warm-up RSS of the server process."""
        return (self.rss_end_mib - self.rss_warm_mib) / max(self.rss_warm_mib, 1e-9)

    def lines(self) -> list[str]:
        share = 100.0 * self.stream_late / max(1, self.stream_replies)
        req = sum(self.statuses.values())
        return [
            f"soak {self.seconds:.0f} s",
            f"server RSS: after warm-up {self.rss_warm_mib:.1f} MiB, end {self.rss_end_mib:.1f} "
            f"MiB, max {self.rss_max_mib:.1f} MiB, growth after warm-up "
            f"{100 * self.rss_growth:+.1f} % (job workers + stream plane at the end: "
            f"{self.rss_children_end_mib:.1f} MiB)",
            f"REST: {req} requests, 5xx {self.count_5xx}, transport errors "
            f"{self.transport_errors}, statuses {dict(sorted(self.statuses.items()))}",
            f"writes: {self.writes_acked} acknowledged, {len(self.writes_lost)} lost on re-read, "
            f"stale ETags matched after DELETE {self.etag_reuse}",
            f"stream: {self.stream_replies} replies, {self.stream_late} later than 2 ms "
            f"({share:.3f} %), max {self.stream_max_ms:.1f} ms, reconnects "
            f"{self.stream_reconnects}",
            f"jobs: completed {self.jobs['succeeded']}, cancelled {self.jobs['cancelled']}, "
            f"failed {self.jobs['failed']}, deleted {self.jobs['deleted']}, 429 answers "
            f"{self.jobs_429}",
            f"database: {self.db_mib:.2f} MiB (file + WAL)",
            "chaos: " + ("; ".join(self.chaos) or "none"),
        ] + [f"5xx: {e}" for e in self.errors_5xx[:10]]


# -- process helpers ----------------------------------------------------------------------------


def rss_mib(pid: int) -> float:
    """Resident set size of ``pid`` [MiB] (0 if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def children(pid: int) -> list[int]:
    out: list[int] = []
    with contextlib.suppress(OSError):
        for task in os.listdir(f"/proc/{pid}/task"):
            text = Path(f"/proc/{pid}/task/{task}/children").read_text()
            out.extend(int(x) for x in text.split())
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


# -- streams (one process each) -----------------------------------------------------------------


def _stream_main(url: str, until: float, rate_hz: float, out: Any) -> None:
    from cdpr_client import Client  # noqa: PLC0415 - loads msgpack, orjson, pydantic on first use

    period = 1.0 / rate_hz
    n = late = reconnects = 0
    worst = 0.0
    while time.time() < until:
        try:
            with (
                Client(url, token=TOKEN) as c,
                c.stream(
                    "rowc", encoding="msgpack", method="intermediate", nu=0.5, deadline=5.0
                ) as s,
            ):
                for _ in range(50):  # warm the connection (not counted)
                    s.step({"pose": POSE, "external_wrench": WRENCH})
                next_t = time.perf_counter()
                k = 0
                while time.time() < until:
                    next_t += period
                    delay = next_t - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                    else:
                        next_t = time.perf_counter()
                    k += 1
                    pose = [POSE[0] + 0.05 * ((k % 100) / 100.0), *POSE[1:]]
                    t0 = time.perf_counter()
                    s.step({"pose": pose, "external_wrench": WRENCH})
                    rtt = time.perf_counter() - t0
                    n += 1
                    worst = max(worst, rtt)
                    late += rtt > 2e-3
        except Exception:  # the plane was killed: reconnect once it is back
            reconnects += 1
            time.sleep(0.5)
    out.put((n, late, worst, reconnects))


# -- the run ------------------------------------------------------------------------------------


class _Soak:
    def __init__(
        self, url: str, seconds: float, rest_clients: int, invalid_share: float, seed: int
    ) -> None:
        self.url = url
        self.t0 = time.time()
        self.until = self.t0 + seconds
        self.rest_clients = rest_clients
        self.invalid_share = invalid_share
        self.seed = seed
        self.lock = threading.Lock()
        self.statuses: Counter[int] = Counter()
        self.errors_5xx: list[str] = []
        self.transport_errors = 0
        self.acked: dict[str, list[tuple[int, float]]] = {}  # robot -> [(version, mass)]
        self.jobs: Counter[str] = Counter()
        self.jobs_429 = 0
        self.etag_reuse = 0

    def record(self, r: httpx.Response, what: str) -> httpx.Response:
        with self.lock:
            self.statuses[r.status_code] += 1
            if r.status_code >= 500:
                self.errors_5xx.append(f"{what} -> {r.status_code} {r.text[:200]}")
        return r

    def call(self, c: httpx.Client, method: str, path: str, **kw: Any) -> httpx.Response | None:
        try:
            return self.record(c.request(method, path, **kw), f"{method} {path}")
        except httpx.HTTPError:
            with self.lock:
                self.transport_errors += 1
            return None

    # REST ------------------------------------------------------------------------------------
    def rest(self, k: int, base_def: dict[str, Any]) -> None:
        rng = random.Random(self.seed * 1000 + k)
        rid = f"soak-{k}"
        d = copy.deepcopy(base_def)
        d["name"] = rid
        with httpx.Client(base_url=self.url + "/api/v1", headers=H, timeout=60) as c:
            self._create(c, rid, d, 14.0)
            while time.time() < self.until:
                x = rng.random()
                if x < self.invalid_share:
                    self._invalid(c, rng)
                elif x < 0.25:
                    self.call(
                        c,
                        "GET",
                        rng.choice(
                            [
                                "/robots",
                                "/robots/rowc",
                                "/health",
                                f"/robots/{rid}/versions",
                                "/jobs",
                            ]
                        ),
                    )
                elif x < 0.55:
                    self.call(
                        c,
                        "POST",
                        "/robots/rowc/distribute",
                        json={
                            "pose": [POSE[0] + rng.uniform(-0.1, 0.1), *POSE[1:]],
                            "external_wrench": WRENCH,
                            "method": "barycenter",
                        },
                    )
                elif x < 0.65:
                    self.call(
                        c,
                        "POST",
                        "/robots/rowc/workspace",
                        json={
                            "region": {"kind": "slice", "axis": "z", "value": 0.59, "shape": [8, 8]}
                        },
                    )
                elif x < 0.97:
                    self._write(c, rid, d, rng)
                else:
                    self._recycle(c, rid, d)

    def _create(self, c: httpx.Client, rid: str, d: dict[str, Any], mass: float) -> None:
        d["platform"]["mass"] = mass
        r = self.call(c, "POST", "/robots", json={"definition": d, "id": rid})
        if r is not None and r.status_code == 201:
            with self.lock:
                self.acked[rid] = [(int(r.json()["version"]), mass)]

    def _write(self, c: httpx.Client, rid: str, d: dict[str, Any], rng: random.Random) -> None:
        r = self.call(c, "GET", f"/robots/{rid}")
        if r is None or r.status_code != 200:
            return
        mass = round(rng.uniform(10.0, 20.0), 6)
        d["platform"]["mass"] = mass
        w = self.call(
            c,
            "PUT",
            f"/robots/{rid}",
            json={"definition": d},
            headers={**H, "If-Match": r.headers["etag"]},
        )
        if w is not None and w.status_code == 200:
            with self.lock:
                self.acked.setdefault(rid, []).append((int(w.json()["version"]), mass))

    def _recycle(self, c: httpx.Client, rid: str, d: dict[str, Any]) -> None:
        r = self.call(c, "GET", f"/robots/{rid}")
        if r is None or r.status_code != 200:
            return
        stale = r.headers["etag"]
        g = self.call(c, "DELETE", f"/robots/{rid}", headers={**H, "If-Match": stale})
        if g is None or g.status_code != 200:
            return
        with self.lock:
            self.acked.pop(rid, None)
        self._create(c, rid, d, 14.0)
        # the deleted robot's ETag must not match the new one
        s = self.call(
            c, "PUT", f"/robots/{rid}", json={"definition": d}, headers={**H, "If-Match": stale}
        )
        if s is not None and s.status_code == 200:
            with self.lock:
                self.etag_reuse += 1

    def _invalid(self, c: httpx.Client, rng: random.Random) -> None:
        choice = rng.randrange(6)
        if choice == 0:
            self.call(
                c,
                "POST",
                "/robots/rowc/distribute",
                content=b"{not json",
                headers={**H, "content-type": "application/json"},
            )
        elif choice == 1:
            self.call(c, "GET", "/robots/no-such-robot")
        elif choice == 2:
            self.call(c, "POST", "/robots/rowc/distribute", json={"pose": [1.0, 2.0]})
        elif choice == 3:
            self.call(
                c,
                "POST",
                "/robots/rowc/workspace",
                json={"region": {"kind": "grid", "shape": [100, 100, 100]}},
            )
        elif choice == 4:
            self.call(c, "POST", "/robots", json={"text": "a: &a [1]\nb: *a", "format": "yaml"})
        else:
            self.call(c, "GET", "/jobs/0123456789abcdef")

    # jobs -------------------------------------------------------------------------------------
    def job_loop(self) -> None:
        n = 0
        with httpx.Client(base_url=self.url + "/api/v1", headers=H, timeout=60) as c:
            while time.time() < self.until:
                r = self.call(c, "POST", "/robots/rowc/workspace/jobs", json=JOB)
                if r is None:
                    time.sleep(0.5)
                    continue
                if r.status_code == 429:
                    with self.lock:
                        self.jobs_429 += 1
                    time.sleep(float(r.headers.get("retry-after", "1")))
                    continue
                if r.status_code != 202:
                    time.sleep(0.5)
                    continue
                n += 1
                job_id = r.json()["id"]
                state = self._follow(c, job_id, cancel=n % 3 == 0)
                with self.lock:
                    self.jobs[state] += 1
                if state == "succeeded":
                    res = self.call(c, "GET", f"/jobs/{job_id}/result")
                    if res is not None and res.status_code == 200:
                        assert res.json()["result"]["n_points"] == 8000
                if n % 2 == 0:
                    g = self.call(c, "DELETE", f"/jobs/{job_id}")
                    if g is not None and g.status_code == 200 and g.json().get("deleted"):
                        with self.lock:
                            self.jobs["deleted"] += 1

    def _follow(self, c: httpx.Client, job_id: str, cancel: bool) -> str:
        cancelled = False
        while True:
            r = self.call(c, "GET", f"/jobs/{job_id}")
            if r is None:
                time.sleep(0.2)
                continue
            if r.status_code != 200:
                return "failed"
            info = r.json()
            if info["state"] in ("succeeded", "failed", "cancelled"):
                return str(info["state"])
            if info["state"] == "running" and cancel and not cancelled and info["progress"] > 0.2:
                self.call(c, "DELETE", f"/jobs/{job_id}")
                cancelled = True
            time.sleep(0.05)

    # re-read ----------------------------------------------------------------------------------
    def lost_writes(self) -> tuple[int, list[str]]:
        lost: list[str] = []
        n = 0
        with httpx.Client(base_url=self.url + "/api/v1", headers=H, timeout=60) as c:
            for rid, writes in self.acked.items():
                for version, mass in writes:
                    n += 1
                    r = c.get(f"/robots/{rid}", params={"version": version})
                    if r.status_code != 200 or r.json()["definition"]["platform"]["mass"] != mass:
                        lost.append(f"{rid} v{version} ({r.status_code})")
        return n, lost


def _job_running(url: str, timeout: float = 30.0) -> bool:
    """Wait until some job is running with progress (so the kill hits a busy worker)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        with contextlib.suppress(httpx.HTTPError, ValueError, KeyError):
            jobs = httpx.get(url + "/api/v1/jobs", params={"limit": 5}, timeout=10).json()["jobs"]
            if any(j["state"] == "running" and j["progress"] > 0.05 for j in jobs):
                return True
        time.sleep(0.05)
    return False


def _kill_plane(url: str) -> str:
    ready = httpx.get(url + "/api/v1/ready", timeout=10).json()
    pid = ready.get("detail", {}).get("stream_plane_pid")
    if not pid:
        return "stream plane: not running"
    os.kill(int(pid), signal.SIGKILL)
    return f"SIGKILL stream plane pid {pid}"


def _kill_job_worker(server_pid: int, plane_pid: int | None) -> str:
    for pid in children(server_pid):
        cmd = _cmdline(pid)
        if pid != plane_pid and "spawn_main" in cmd and "resource_tracker" not in cmd:
            os.kill(pid, signal.SIGKILL)
            return f"SIGKILL job worker pid {pid}"
    return "job worker: none found"


def run_soak(
    seconds: float = 600.0,
    *,
    rest_clients: int = 8,
    streams: int = 4,
    rate_hz: float = 500.0,
    invalid_share: float = 0.05,
    chaos: bool = True,
    seed: int = 0,
    workdir: str | Path | None = None,
    env: dict[str, str] | None = None,
    progress: bool = False,
) -> SoakReport:
    """Start a server, soak it for ``seconds`` and return what was measured."""

    tmp = tempfile.TemporaryDirectory(prefix="cdpr-soak-") if workdir is None else None
    root = Path(workdir or (tmp.name if tmp else "."))
    db_path = root / "soak.sqlite3"
    server_env = {
        "CDPR_STREAM_PORT": "0",
        "CDPR_JOB_RETENTION_MAX_COUNT": "20",
        "CDPR_JOB_RETENTION_SWEEP_S": "5",
        **(env or {}),
    }
    report = SoakReport(seconds=seconds)
    try:
        with LiveServer(db_path, token=TOKEN, env=server_env) as srv:
            assert srv.proc is not None
            server_pid = srv.proc.pid
            base_def = httpx.get(srv.url + "/api/v1/robots/rowc", timeout=30).json()["definition"]
            soak = _Soak(srv.url, seconds, rest_clients, invalid_share, seed)
            ctx = mp.get_context("spawn")
            out: Any = ctx.Queue()
            procs = [
                ctx.Process(
                    target=_stream_main, args=(srv.url, soak.until, rate_hz, out), daemon=True
                )
                for _ in range(streams)
            ]
            for p in procs:
                p.start()
            threads = [
                threading.Thread(target=soak.rest, args=(k, base_def), daemon=True)
                for k in range(rest_clients)
            ]
            threads.append(threading.Thread(target=soak.job_loop, daemon=True))
            for t in threads:
                t.start()
            warm_at = soak.t0 + min(60.0, 0.1 * seconds)
            plane_at = soak.t0 + 0.4 * seconds
            worker_at = soak.t0 + 0.6 * seconds
            rss: list[float] = []
            plane_pid: int | None = None
            while time.time() < soak.until:
                time.sleep(1.0)
                now = time.time()
                rss.append(rss_mib(server_pid))
                if not report.rss_warm_mib and now >= warm_at:
                    report.rss_warm_mib = rss[-1]
                if chaos and plane_at and now >= plane_at:
                    with contextlib.suppress(httpx.HTTPError, ValueError):
                        d = httpx.get(srv.url + "/api/v1/ready", timeout=10).json()["detail"]
                        plane_pid = int(d.get("stream_plane_pid") or 0) or None
                    report.chaos.append(_kill_plane(srv.url))
                    plane_at = 0.0
                if chaos and worker_at and now >= worker_at and _job_running(srv.url):
                    with contextlib.suppress(httpx.HTTPError, ValueError):  # the restarted one
                        d = httpx.get(srv.url + "/api/v1/ready", timeout=10).json()["detail"]
                        plane_pid = int(d.get("stream_plane_pid") or 0) or None
                    report.chaos.append(_kill_job_worker(server_pid, plane_pid))
                    worker_at = 0.0
                if progress:
                    print(
                        f"  t={now - soak.t0:6.0f} s  rss={rss[-1]:7.1f} MiB  "
                        f"requests={sum(soak.statuses.values())}",
                        flush=True,
                    )
            for t in threads:
                t.join(timeout=120)
            for _ in procs:
                with contextlib.suppress(Exception):
                    n, late, worst, reconnects = out.get(timeout=60)
                    report.stream_replies += n
                    report.stream_late += late
                    report.stream_max_ms = max(report.stream_max_ms, worst * 1e3)
                    report.stream_reconnects += reconnects
            for p in procs:
                p.join(timeout=10)
            report.writes_acked, report.writes_lost = soak.lost_writes()
            rss.append(rss_mib(server_pid))
            report.rss_end_mib = rss[-1]
            report.rss_max_mib = max(rss)
            report.rss_warm_mib = report.rss_warm_mib or rss[0]
            report.rss_children_end_mib = sum(rss_mib(p) for p in children(server_pid))
            report.statuses = soak.statuses
            report.errors_5xx = soak.errors_5xx
            report.transport_errors = soak.transport_errors
            report.jobs = soak.jobs
            report.jobs_429 = soak.jobs_429
            report.etag_reuse = soak.etag_reuse
        report.db_mib = (
            sum(os.path.getsize(p) for p in (db_path, Path(f"{db_path}-wal")) if p.exists()) / 2**20
        )
    finally:
        if tmp is not None:
            tmp.cleanup()
    return report
