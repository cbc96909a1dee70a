"""Where the server spends a REST request, in-process (the ASGI app called directly, no socket,
no uvicorn). Run:

    .venv/bin/python bench/profile_rest.py                      # CPU per request, both routes
    .venv/bin/python bench/profile_rest.py --profile distribute # cProfile, sorted by own time

The requests are the ones ``bench/bench_service.py`` phase 4 sends (``cdpr_client``'s headers,
ROWC, ``intermediate`` ν = 0.5, water-jet wrench 30 N along y, the sweep of poses). CPU per
request: ``time.process_time`` over ``--n`` requests, the minimum of ``--rounds`` rounds, the
two routes alternating.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import json
import pstats
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--profile", choices=("health", "distribute"), default=None)
    ap.add_argument("--sort", default="tottime")
    ap.add_argument("--top", type=int, default=40)
    asyncio.run(run(ap.parse_args()))


if __name__ == "__main__":
    main()
