"""Round trip of one tension distribution over OPC UA against REST, and OPC UA's cyclic
exchange against the websocket stream at 100 Hz and 500 Hz, on one real server.

    .venv/bin/python bench/bench_opcua.py                # 10 blocks of 200 calls; 2000 cycles
    .venv/bin/python bench/bench_opcua.py --blocks 4 --calls 100 --cycles 500

The server (``service.server`` on 127.0.0.1, OPC UA on: ``CDPR_OPCUA_PORT``) is started here as a
subprocess with its defaults. One client per surface, one call at a time, the two alternating in
blocks (so a slow moment of the shared host weighs on both): REST ``POST /distribute`` over a
keep-alive connection (``cdpr_client``), and the robot's ``Distribute`` method in one asyncua
session (the None policy on loopback, the client's decode of the outputs included). Same state
for both: ROWC at its reference pose, method ``intermediate`` (ν = 0.5), external wrench 30 N
along y. The answers are compared once (equal tensions). Printed: p50 / p99 / max round trip
[µs] per surface and the server's own solve time (REST's ``compute_us``) as the floor.

Cycles (``--cycles`` per rate): the OPC UA client writes a cycle's inputs and ``Input/Seq`` in
one Write each tick (service/opcua/cycle.py) and subscribes to ``Output/Seq`` with the tick as
publishing interval; timed are the Write's round trip (the outputs are updated when it returns)
and the delay from the Write's start to the notification of that cycle, plus the notifications
that never came or came out of order. The stream does the same cycles (``cdpr_client``, msgpack,
same pacing and poses). The publishing interval the server granted is printed.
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
from cdpr_client.benchmark import stream_round_trips, summarize, sweep_pose  # noqa: E402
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
    args = [
        ua.Variant(POSE, ua.VariantType.Double),
        ua.Variant(WRENCH, ua.VariantType.Double),
        ua.Variant(METHOD, ua.VariantType.String),
        ua.Variant(NU, ua.VariantType.Double),
    ]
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
    for stats in (
        summarize("REST POST /distribute", rest_rtt, rest_server),
        summarize("OPC UA Distribute", opc_rtt, rest_server),
    ):
        print(
            f"{stats.name:24s} n={stats.n:5d}  p50 {stats.p50_us:8.0f} µs  "
            f"p99 {stats.p99_us:8.0f} µs  max {stats.max_us:8.0f} µs"
        )
    print(f"server solve (REST compute_us) p50 {summarize('s', rest_server, []).p50_us:.0f} µs")


async def cycles(opc_url: str, rate_hz: float, n: int) -> None:
    """The cyclic exchange at ``rate_hz`` (module doc)."""
    period = 1.0 / rate_hz
    write_rtt: list[float] = []
    notify: list[float] = []
    starts: dict[int, float] = {}
    arrived: list[int] = []
    async with UaClient(opc_url, timeout=30) as c:
        ns = await c.get_namespace_index(NAMESPACE_URI)
        base = "Robots/rowc/Cycle/"
        method = ua.WriteValue(
            NodeId=ua.NodeId(base + "Input/Method", ns),
            AttributeId=ua.AttributeIds.Value,
            Value=ua.DataValue(ua.Variant(METHOD, ua.VariantType.String)),
        )
        await c.uaclient.write(ua.WriteParameters(NodesToWrite=[method]))

        class Handler:
            def datachange_notification(self, node: object, value: object, data: object) -> None:
                seq = int(value)  # type: ignore[call-overload]
                if seq in starts:
                    notify.append(time.perf_counter() - starts[seq])
                    arrived.append(seq)

        sub = await c.create_subscription(period * 1000.0, Handler())
        granted = sub.parameters.RequestedPublishingInterval
        await sub.subscribe_data_change(
            c.get_node(ua.NodeId(base + "Output/Seq", ns)), queuesize=1000
        )

        def write(seq: int) -> ua.WriteParameters:
            values = [
                ("Pose", ua.Variant(sweep_pose(seq), ua.VariantType.Double)),
                ("ExternalWrench", ua.Variant(WRENCH, ua.VariantType.Double)),
                ("Seq", ua.Variant(seq, ua.VariantType.UInt64)),
            ]
            return ua.WriteParameters(
                NodesToWrite=[
                    ua.WriteValue(
                        NodeId=ua.NodeId(base + "Input/" + name, ns),
                        AttributeId=ua.AttributeIds.Value,
                        Value=ua.DataValue(v),
                    )
                    for name, v in values
                ]
            )

        for k in range(1, 51):  # warm-up
            await c.uaclient.write(write(k))
        loop = asyncio.get_running_loop()
        next_t = loop.time()
        for k in range(1, n + 1):
            next_t += period
            await asyncio.sleep(max(0.0, next_t - loop.time()))
            seq = 1_000_000 + k
            t0 = time.perf_counter()
            starts[seq] = t0
            await c.uaclient.write(write(seq))
            write_rtt.append(time.perf_counter() - t0)
        await asyncio.sleep(1.0)
        await sub.delete()
    in_order = arrived == sorted(arrived)
    print(
        f"OPC UA cycle {rate_hz:g} Hz (publishing interval {granted:g} ms): "
        f"{n - len(set(arrived))} notifications missing, in order: {in_order}"
    )
    for stats in (
        summarize(f"  write round trip {rate_hz:g} Hz", write_rtt, []),
        summarize(f"  write -> notification {rate_hz:g} Hz", notify, []),
    ):
        print(
            f"{stats.name:34s} n={stats.n:5d}  p50 {stats.p50_us:8.0f} µs  "
            f"p99 {stats.p99_us:8.0f} µs  max {stats.max_us:8.0f} µs"
        )


def stream_cycles(url: str, rate_hz: float, n: int) -> None:
    rtt, server = stream_round_trips(
        url,
        None,
        cycles=n,
        rate_hz=rate_hz,
        method=METHOD,
        nu=NU,
        external_wrench=WRENCH,
        warmup=50,
    )
    stats = summarize(f"  stream round trip {rate_hz:g} Hz", rtt, [s * 1e-6 for s in server])
    print(
        f"{stats.name:34s} n={stats.n:5d}  p50 {stats.p50_us:8.0f} µs  "
        f"p99 {stats.p99_us:8.0f} µs  max {stats.max_us:8.0f} µs  late(>2 ms) {stats.late}"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--blocks", type=int, default=10)
    p.add_argument("--calls", type=int, default=200, help="calls per block and surface")
    p.add_argument("--cycles", type=int, default=2000, help="cycles per rate and surface")
    args = p.parse_args()
    opc_port = _free_port()
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(
            Path(tmp) / "bench.sqlite3",
            env={"CDPR_OPCUA_PORT": str(opc_port), "CDPR_LOG_LEVEL": "warning"},
        ) as srv,
    ):
        opc_url = f"opc.tcp://127.0.0.1:{opc_port}/cdpr"
        asyncio.run(run(srv.url, opc_url, args.blocks, args.calls))
        for rate in (100.0, 500.0):
            asyncio.run(cycles(opc_url, rate, args.cycles))
            stream_cycles(srv.url, rate, args.cycles)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
