"""Round trip of one tension distribution over OPC UA against REST, on one real server.

    .venv/bin/python bench/bench_opcua.py                # 10 blocks of 200 calls per surface
    .venv/bin/python bench/bench_opcua.py --blocks 4 --calls 100

The server (``service.server`` on 127.0.0.1, OPC UA on: ``CDPR_OPCUA_PORT``) is started here as a
subprocess with its defaults. One client per surface, one call at a time, the two alternating in
blocks (so a slow moment of the shared host weighs on both): REST ``POST /distribute`` over a
keep-alive connection (``cdpr_client``), and the robot's ``Distribute`` method in one asyncua
session (the None policy on loopback, the client's decode of the outputs included). Same state
for both: ROWC at its reference pose, method ``intermediate`` (ν = 0.5), external wrench 30 N
along y. The answers are compared once (equal tensions). Printed: p50 / p99 / max round trip
[µs] per surface and the server's own solve time (REST's ``compute_us``) as the floor.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from asyncua import Client as UaClient  # noqa: E402
from asyncua import ua  # noqa: E402

from api_schemas.tension import DistributionMethod  # noqa: E402
from cdpr_client import Client  # noqa: E402
from cdpr_client.benchmark import summarize  # noqa: E402
from cdpr_devtools import LiveServer  # noqa: E402
from service.opcua.nodes import NAMESPACE_URI  # noqa: E402

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
WRENCH = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
METHOD: DistributionMethod = "intermediate"
NU = 0.5


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def rest_block(c: Client, n: int, rtt: list[float], server: list[float]) -> list[float]:
    t: list[float] = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = c.distribute("rowc", pose=POSE, external_wrench=WRENCH, method=METHOD, nu=NU)
        rtt.append(time.perf_counter() - t0)
        server.append(r.compute_us * 1e-6)
        t = r.tensions or []
    return t


async def opcua_block(obj: object, method: ua.NodeId, n: int, rtt: list[float]) -> list[float]:
    args = [ua.Variant(POSE, ua.VariantType.Double), ua.Variant(WRENCH, ua.VariantType.Double),
            ua.Variant(METHOD, ua.VariantType.String), ua.Variant(NU, ua.VariantType.Double)]
    out: list[float] = []
    for _ in range(n):
        t0 = time.perf_counter()
        res = await obj.call_method(method, *args)  # type: ignore[attr-defined]
        rtt.append(time.perf_counter() - t0)
        out = res[0]
    return out


async def run(url: str, opc_url: str, blocks: int, calls: int) -> None:
    rest_rtt: list[float] = []
    rest_server: list[float] = []
    opc_rtt: list[float] = []
    async with UaClient(opc_url, timeout=30) as ua_client:
        ns = await ua_client.get_namespace_index(NAMESPACE_URI)
        obj = ua_client.get_node(ua.NodeId("Robots/rowc", ns))
        method = ua.NodeId("Robots/rowc/Distribute", ns)
        with Client(url) as c:
            t_rest = rest_block(c, 20, [], [])  # warm both paths
            t_opc = await opcua_block(obj, method, 20, [])
            worst = max(abs(a - b) for a, b in zip(t_rest, t_opc, strict=True))
            print(f"answers: {len(t_rest)} tensions, largest difference {worst:.3g} N")
            for _ in range(blocks):
                rest_block(c, calls, rest_rtt, rest_server)
                await opcua_block(obj, method, calls, opc_rtt)
    for stats in (summarize("REST POST /distribute", rest_rtt, rest_server),
                  summarize("OPC UA Distribute", opc_rtt, rest_server)):
        print(f"{stats.name:24s} n={stats.n:5d}  p50 {stats.p50_us:8.0f} µs  "
              f"p99 {stats.p99_us:8.0f} µs  max {stats.max_us:8.0f} µs")
    print(f"server solve (REST compute_us) p50 {summarize('s', rest_server, []).p50_us:.0f} µs")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--blocks", type=int, default=10)
    p.add_argument("--calls", type=int, default=200, help="calls per block and surface")
    args = p.parse_args()
    opc_port = _free_port()
    with tempfile.TemporaryDirectory() as tmp, LiveServer(
            Path(tmp) / "bench.sqlite3",
            env={"CDPR_OPCUA_PORT": str(opc_port), "CDPR_LOG_LEVEL": "warning"}) as srv:
        asyncio.run(run(srv.url, f"opc.tcp://127.0.0.1:{opc_port}/cdpr", args.blocks,
                        args.calls))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
