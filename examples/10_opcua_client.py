"""A gateway-less PLC loop in Python: an OPC UA client that asks the service for tensions.

    .venv/bin/python examples/10_opcua_client.py                  # starts its own service
    .venv/bin/python examples/10_opcua_client.py --url opc.tcp://127.0.0.1:4840/cdpr \\
        --user plc-1 --token cdprtk_...                            # a running `cdpr serve --opcua`

What a PLC's OPC UA client does (docs/opcua.md): browse to the robot, read its active model
(tension limits in N, the model tag), then once per cycle call ``Distribute`` with the pose and
the external wrench and apply ``Tensions`` only when ``Action`` is ``none``. The poses here
sweep ROWC's water jet from 0 to 120 N along y, so the loop passes from feasible answers to the
emergency stop asked for once no tensions within the limits balance the jet. Writes
out/opcua_loop.json (one record per cycle: wrench, status, action, tensions or null) and prints
a summary.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from asyncua import Client, ua  # noqa: E402

NAMESPACE_URI = "urn:cdpr-service:opcua"
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


async def loop(
    url: str, user: str | None, token: str | None, robot: str, cycles: int
) -> list[dict[str, Any]]:
    client = Client(url, timeout=30)
    if token:
        client.set_user(user or "")
        client.set_password(token)
    records = []
    async with client:
        ns = await client.get_namespace_index(NAMESPACE_URI)
        obj = client.get_node(ua.NodeId(f"Robots/{robot}", ns))
        model = f"Robots/{robot}/ActiveModel/"
        t_min = await client.get_node(ua.NodeId(model + "TMin", ns)).read_value()
        t_max = await client.get_node(ua.NodeId(model + "TMax", ns)).read_value()
        tag = await client.get_node(ua.NodeId(model + "ModelTag", ns)).read_value()
        statuses = [
            t.Text
            for t in await client.get_node(
                ua.NodeId("Types/TensionStatus/EnumStrings", ns)
            ).read_value()
        ]
        print(f"{robot}: model {tag}, {len(t_min)} cables, t in [{min(t_min):g}, {max(t_max):g}] N")
        method = ua.NodeId(f"Robots/{robot}/Distribute", ns)
        for k in range(cycles):
            fy = 120.0 * k / max(cycles - 1, 1)
            tensions, _, status, action, message, tag = await obj.call_method(
                method,
                ua.Variant(POSE, ua.VariantType.Double),
                ua.Variant([0.0, fy, 0.0, 0.0, 0.0, 0.0], ua.VariantType.Double),
                "barycenter",
                0.0,
            )
            apply = action == 0  # SafetyAction none: the only answer a drive may apply
            records.append(
                {
                    "wrench_y": fy,
                    "status": statuses[status],
                    "action": "none" if apply else "emergency_stop",
                    "tensions": tensions if apply else None,
                    "message": message,
                    "model": tag,
                }
            )
    return records


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--url", default=None, help="a running endpoint (default: start a service)")
    p.add_argument("--user", default=None, help="the token's name")
    p.add_argument("--token", default=None, help="the token (the session's password)")
    p.add_argument("--robot", default="rowc")
    p.add_argument("--cycles", type=int, default=25)
    p.add_argument("--out", default=str(ROOT / "out"))
    args = p.parse_args()
    if args.url:
        records = asyncio.run(loop(args.url, args.user, args.token, args.robot, args.cycles))
    else:
        from cdpr_devtools import LiveServer
        from cdpr_devtools.live_server import free_port

        port = free_port()
        with (
            tempfile.TemporaryDirectory() as tmp,
            LiveServer(
                Path(tmp) / "example.sqlite3",
                env={"CDPR_OPCUA_PORT": str(port), "CDPR_LOG_LEVEL": "warning"},
            ),
        ):
            records = asyncio.run(
                loop(f"opc.tcp://127.0.0.1:{port}/cdpr", None, None, args.robot, args.cycles)
            )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "opcua_loop.json").write_text(json.dumps(records, indent=1), encoding="utf-8")
    applied = [r for r in records if r["action"] == "none"]
    stops = [r for r in records if r["action"] != "none"]
    print(
        f"{len(applied)} cycles applied, {len(stops)} asked for an emergency stop"
        + (f" (first at {stops[0]['wrench_y']:.1f} N: {stops[0]['status']})" if stops else "")
    )
    print(f"wrote {out / 'opcua_loop.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
