"""Where the server spends a REST request, in-process (the ASGI app called directly, no socket,
no uvicorn). Run:

    .venv/bin/python bench/profile_rest.py                      # CPU per request, both routes
    .venv/bin/python bench/profile_rest.py --profile distribute # cProfile, sorted by own time
    .venv/bin/python bench/profile_rest.py --breakdown          # /distribute's CPU by part
    .venv/bin/python bench/profile_rest.py --live --n 2000      # the same on a real uvicorn

The requests are the ones ``bench/bench_service.py`` phase 4 sends (``cdpr_client``'s headers,
ROWC, ``intermediate`` ν = 0.5, water-jet wrench 30 N along y, the sweep of poses). CPU per
request: ``time.process_time`` over ``--n`` requests, the minimum of ``--rounds`` rounds, the
two routes alternating.

``--breakdown``: where /distribute's CPU goes between requests (whose code and data evict
each other's from the caches: a part costs there several times what it costs in a loop), by
difference, the variants alternating in one process: the whole route; the solve replaced by
its first answer (``_solve``); the stability eigenvalue by a constant; the answer's JSON by the
first one (the details, the fields and their serialisation); both solve and JSON (what is
left: the framework, the auth check, the body's validation, the model lookup); and /health.

``--live``: the same requests to a real uvicorn (``cdpr_devtools.LiveServer``, default
settings), sent one at a time over one keep-alive connection by this process (a raw HTTP
client: its own cost is not measured); the server's CPU per request is its process's CPU time
(``/proc/PID/stat``, all threads, 10 ms ticks: use ``--n`` ≥ 2000) over the requests.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import http.client
import json
import os
import pstats
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable, Mapping
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pydantic import SecretStr  # noqa: E402

from cdpr_client.benchmark import sweep_pose  # noqa: E402
from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402

TOKEN = "bench-token-0123456789"
App = Callable[[dict[str, Any], Any, Any], Awaitable[None]]


def _headers(body: bytes | None) -> list[tuple[bytes, bytes]]:
    h = [
        (b"host", b"127.0.0.1:8000"),
        (b"accept", b"*/*"),
        (b"accept-encoding", b"gzip, deflate"),
        (b"connection", b"keep-alive"),
        (b"user-agent", b"cdpr-client"),
        (b"authorization", f"Bearer {TOKEN}".encode()),
    ]
    if body is not None:
        h += [(b"content-length", str(len(body)).encode()), (b"content-type", b"application/json")]
    return h


def distribute_body(i: int) -> bytes:
    """The body ``Client.distribute`` sends for the i-th request of the bench."""
    return json.dumps(
        {
            "method": "intermediate",
            "nu": 0.5,
            "pose": list(sweep_pose(i)),
            "external_wrench": [0, 30, 0, 0, 0, 0],
        },
        separators=(",", ":"),
    ).encode()


async def call(app: App, method: str, path: str, body: bytes | None) -> tuple[int, bytes]:
    """One request through the whole ASGI stack; (status, body)."""
    scope = {
        "type": "http",
        "asgi": {"version": "3.0", "spec_version": "2.3"},
        "http_version": "1.1",
        "method": method,
        "scheme": "http",
        "path": path,
        "raw_path": path.encode(),
        "query_string": b"",
        "root_path": "",
        "headers": _headers(body),
        "client": ("127.0.0.1", 40000),
        "server": ("127.0.0.1", 8000),
        "state": {},
    }
    sent = False

    async def receive() -> dict[str, Any]:
        nonlocal sent
        if sent:
            return {"type": "http.disconnect"}
        sent = True
        return {"type": "http.request", "body": body or b"", "more_body": False}

    status = 0
    chunks: list[bytes] = []

    async def send(message: dict[str, Any]) -> None:
        nonlocal status
        if message["type"] == "http.response.start":
            status = message["status"]
        elif message["type"] == "http.response.body":
            chunks.append(message.get("body", b""))

    await app(scope, receive, send)
    return status, b"".join(chunks)


async def run(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        settings = Settings(
            db_path=Path(tmp) / "p.sqlite3",
            token=SecretStr(TOKEN),
            log_json=False,
            log_level="warning",
        )
        app = create_app(settings)
        async with app.router.lifespan_context(app):
            bodies = [distribute_body(i) for i in range(args.n)]
            path = "/api/v1/robots/rowc/distribute"

            async def health() -> None:
                for _ in range(args.n):
                    s, _b = await call(app, "GET", "/api/v1/health", None)
                    assert s == 200, s

            async def distribute() -> None:
                for b in bodies:
                    s, out = await call(app, "POST", path, b)
                    assert s == 200, (s, out[:300])

            loads = {"health": health, "distribute": distribute}
            for load in loads.values():  # warm
                await load()
            if args.breakdown:
                await breakdown(loads, args)
                return
            if args.profile:
                prof = cProfile.Profile()
                prof.enable()
                await loads[args.profile]()
                prof.disable()
                pstats.Stats(prof).sort_stats(args.sort).print_stats(args.top)
                return
            best = {k: float("inf") for k in loads}
            for _ in range(args.rounds):
                for kind, load in loads.items():
                    c0 = time.process_time()
                    await load()
                    best[kind] = min(best[kind], (time.process_time() - c0) / args.n * 1e6)
            print(
                f"in-process CPU per request (min of {args.rounds} × {args.n}): "
                f"/health {best['health']:.0f} µs, /distribute {best['distribute']:.0f} µs, "
                f"ratio {best['distribute'] / best['health']:.2f}"
            )


async def breakdown(loads: Mapping[str, Callable[[], Awaitable[None]]], args: Any) -> None:
    """CPU per request of the variants of the module doc, min and median over the rounds."""
    from service.routes import tension  # noqa: PLC0415 - the app is built
    from solvers.tension.kernel import polygon  # noqa: PLC0415

    # (module, attribute, part): the functions a variant replaces
    targets: list[tuple[Any, str, str]] = [
        (tension, "_solve", "solve"),
        (tension, "distribution_json", "json"),
        (polygon, "record_stability", "eigenvalue"),
    ]
    originals: dict[str, Callable[..., Any]] = {p: getattr(m, a) for m, a, p in targets}
    variant = ["whole route"]
    canned: dict[str, Any] = {}

    def replaced(part: str) -> Callable[..., Any]:
        fn = originals[part]

        def call(*a: Any) -> Any:
            if part not in variant[0]:
                return fn(*a)
            if part == "eigenvalue":
                return 800.0
            if part not in canned:
                canned[part] = fn(*a)  # the first answer, for every later request
            return canned[part]

        return call

    variants = ["whole route", "no solve", "no eigenvalue", "no json", "no solve, no json"]
    times: dict[str, list[float]] = {v: [] for v in [*variants, "/health"]}
    for module, attr, part in targets:
        setattr(module, attr, replaced(part))
    try:
        for _ in range(args.rounds):
            for v in times:
                variant[0] = v
                c0 = time.process_time()
                await loads["health" if v == "/health" else "distribute"]()
                times[v].append((time.process_time() - c0) / args.n * 1e6)
    finally:
        for module, attr, part in targets:
            setattr(module, attr, originals[part])
    whole = min(times["whole route"])
    print(f"/distribute CPU per request by part (in-process, {args.rounds} × {args.n} each):")
    for v, xs in times.items():
        xs.sort()
        part = "" if v in ("whole route", "/health") else f", the part: {whole - xs[0]:.0f} µs"
        print(f"  {v:<18} min {xs[0]:4.0f} µs, median {xs[len(xs) // 2]:4.0f} µs{part}")


def _server_cpu_s(pid: int) -> float:
    """CPU time [s] (user + system, all threads) of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(x) for x in fields[11:13]) / os.sysconf("SC_CLK_TCK")


def live(args: argparse.Namespace) -> None:
    """Server CPU per request on a real uvicorn (module doc, ``--live``)."""
    from cdpr_devtools import LiveServer  # noqa: PLC0415 - only this mode starts a server

    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp) / "p.sqlite3", token=TOKEN) as srv,
    ):
        assert srv.proc is not None
        pid = srv.proc.pid
        host, port = srv.url.removeprefix("http://").split(":")
        conn = http.client.HTTPConnection(host, int(port))
        path = "/api/v1/robots/rowc/distribute"
        bodies = [distribute_body(i) for i in range(args.n)]

        def send(method: str, url: str, body: bytes | None) -> None:
            headers = {k.decode(): v.decode() for k, v in _headers(body) if k != b"host"}
            conn.request(method, url, body=body, headers=headers)
            r = conn.getresponse()
            r.read()
            assert r.status == 200, r.status

        def health() -> None:
            for _ in range(args.n):
                send("GET", "/api/v1/health", None)

        def distribute() -> None:
            for b in bodies:
                send("POST", path, b)

        loads = {"health": health, "distribute": distribute}
        for load in loads.values():  # warm
            load()
        times: dict[str, list[float]] = {k: [] for k in loads}
        for _ in range(args.rounds):
            for kind, load in loads.items():
                c0 = _server_cpu_s(pid)
                load()
                times[kind].append((_server_cpu_s(pid) - c0) / args.n * 1e6)
        conn.close()
    h, d = sorted(times["health"]), sorted(times["distribute"])
    print(
        f"real uvicorn, one sequential client, server CPU per request ({args.rounds} × "
        f"{args.n}): /health min {h[0]:.0f} µs (median {h[len(h) // 2]:.0f}), /distribute "
        f"min {d[0]:.0f} µs (median {d[len(d) // 2]:.0f}), ratio of the minima "
        f"{d[0] / h[0]:.2f}, of the medians {d[len(d) // 2] / h[len(h) // 2]:.2f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--profile", choices=("health", "distribute"), default=None)
    ap.add_argument("--sort", default="tottime")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--breakdown", action="store_true", help="CPU per request by part")
    ap.add_argument("--live", action="store_true", help="server CPU on a real uvicorn")
    args = ap.parse_args()
    if args.live:
        live(args)
    else:
        asyncio.run(run(args))


if __name__ == "__main__":
    main()
