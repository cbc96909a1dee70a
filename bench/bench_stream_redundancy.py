"""Per-message cost of the control stream at redundancy 1, 2, 3 and 4, in one run. Run:

    PYTHONPATH=. .venv/bin/python bench/bench_stream_redundancy.py [--n 2000] [--methods ...]

The service's own per-message path (``StreamSession.handle``: decode, solve, encode; the one
the websocket calls) on an in-process app, for spatial robots built from ROWC's cables with
7 (r = 1), 8 (ROWC, r = 2: the compiled kernel), 9 (r = 3) and 10 (r = 4) cables, plus the
presets camera4 and planar4 (3-DoF, r = 1), at ``n`` poses on a 4 cm circle around home (one
message per pose, in order, as a controller sends them). For each robot and method: the
vertex candidates C(m, r)·2^r the full path enumerates per message, the median, p99 and max
wall time [µs] of one message, and the ratio of the median to r = 2's in the same run.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fastapi.testclient import TestClient  # noqa: E402

import service.stream.endpoint as endpoint  # noqa: E402
from models.errors import UnsupportedError  # noqa: E402
from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402
from service.stream.endpoint import StreamSession  # noqa: E402
from solvers.capabilities import stream_method_refusal  # noqa: E402

TOKEN = "bench-token-0123456789"
ROBOTS = {"r1-7": 7, "rowc": 8, "r3-9": 9, "r4-10": 10}


def _extended(base: dict[str, Any], m: int, seed: int, name: str) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    d = copy.deepcopy(base)
    d["name"] = name
    cables = [copy.deepcopy(base["cables"][i % len(base["cables"])]) for i in range(m)]
    for c, de, da in zip(
        cables, rng.normal(0.0, 0.2, (m, 3)), rng.normal(0.0, 0.03, (m, 3)), strict=True
    ):
        c["exit_point"] = (np.asarray(c["exit_point"]) + de).tolist()
        c["anchor_point"] = (np.asarray(c["anchor_point"]) + da).tolist()
    d["cables"] = cables
    d["crossing_cables"] = []
    return d


def _frames(home: list[float], n: int, motion: str) -> list[str]:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    X = np.tile(np.asarray(home, dtype=float), (n, 1))
    r = 0.02 if motion == "planar" else 0.04
    X[:, 0] += r * np.cos(a)
    X[:, 1] += r * np.sin(a)
    return [json.dumps({"seq": k, "pose": x.tolist()}) for k, x in enumerate(X)]


def measure(state: Any, rid: str, method: str, frames: list[str]) -> dict[str, Any]:
    """Per-message wall times [µs] of the session's handle, and the statuses seen. A stream
    the service refuses at open (past the vertex-candidate bound) is measured on the full path
    it would have taken (the open check bypassed here only), and marked refused."""
    refused = False
    try:
        session = StreamSession(state, rid, "json", method, 0.5, None)
    except UnsupportedError:
        refused = True
        endpoint.stream_method_refusal = lambda *args: None  # type: ignore[assignment]
        try:
            session = StreamSession(state, rid, "json", method, 0.5, None)
        finally:
            endpoint.stream_method_refusal = stream_method_refusal
    for f in frames[:50]:  # warm caches as a running stream has them
        session.handle(f)
    times, statuses = [], set()
    for f in frames:
        t0 = time.perf_counter_ns()
        reply = session.handle(f)
        times.append((time.perf_counter_ns() - t0) / 1e3)
        statuses.add(json.loads(reply).get("status"))
    t = np.array(times)
    robot = session.robot
    r = robot.redundancy
    return {
        "robot": rid,
        "m": robot.m,
        "r": r,
        "motion": robot.motion,
        "method": method,
        "candidates": math.comb(robot.m, r) * 2**r,
        "compiled": session.solver.kd is not None and r == 2 and robot.dof == 6,
        "refused": refused,
        "median": float(np.median(t)),
        "p99": float(np.percentile(t, 99)),
        "max": float(t.max()),
        "statuses": sorted(str(s) for s in statuses),
    }


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=2000, help="messages per robot and method")
    ap.add_argument(
        "--methods", nargs="+", default=["barycenter", "sotda_corners", "closed_form_improved"]
    )
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    app = create_app(
        Settings(db_path=tmp / "bench.sqlite3", token=TOKEN, log_json=False, log_level="warning")
    )  # type: ignore[call-arg]
    auth = {"Authorization": f"Bearer {TOKEN}"}
    rows = []
    with TestClient(app) as c:
        base = c.get("/api/v1/robots/rowc").json()["definition"]
        for rid, m in ROBOTS.items():
            if rid != "rowc":
                seed = 1 if m == 7 else 0
                r = c.post(
                    "/api/v1/robots",
                    headers=auth,
                    json={"definition": _extended(base, m, seed, rid), "id": rid},
                )
                assert r.status_code == 201, r.text
        state = app.state.cdpr
        for rid in [*ROBOTS, "camera4", "planar4"]:
            det = c.get(f"/api/v1/robots/{rid}").json()
            frames = _frames(det["home_pose"], args.n, det["motion"])
            for method in args.methods:
                rows.append(measure(state, rid, method, frames))
    ref = {row["method"]: row["median"] for row in rows if row["robot"] == "rowc"}
    print(f"per-message cost of StreamSession.handle, {args.n} messages each [µs]")
    print("| robot | m | r | path | C(m,r)·2^r | method | median | p99 | max | × r=2 | statuses |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        path = (
            "kernel" if row["compiled"] else ("full, refused at open" if row["refused"] else "full")
        )
        print(
            f"| {row['robot']} | {row['m']} | {row['r']} | {path} | {row['candidates']} | "
            f"{row['method']} | {row['median']:.0f} | {row['p99']:.0f} | {row['max']:.0f} | "
            f"{row['median'] / ref[row['method']]:.1f} | {', '.join(row['statuses'])} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
