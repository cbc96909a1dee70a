"""Closed-loop simulation speed: simulated seconds per wall second (ROMP and ROWC scenarios).

    .venv/bin/python bench/bench_simulation.py            # in-process (+ service if it starts)
    .venv/bin/python bench/bench_simulation.py --no-service

Targets: ≥ 5× real time for the ROMP pick-and-place without the service; ≥ 1× with the
service in the loop over a socket (uvicorn on 127.0.0.1, msgpack stream, one request per 2 ms
cycle). Reference method measured in the same run: the plant alone (torques held), so the
ratio shows the controller/solver overhead, and the 0.25 ms step as the accuracy reference.
The machine's load average is printed: on a shared 2-core box the figures vary by 2–3×.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulation import scenarios  # noqa: E402
from simulation.simulator import PlantParameters, Simulator  # noqa: E402


def _rate(fn, sim_seconds: float, repeat: int = 2) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return sim_seconds / best


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-service", action="store_true")
    ap.add_argument("--horizon", type=float, default=20.0, help="simulated seconds per run")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    H = args.horizon

    robot = scenarios.romp_robot()
    X = np.r_[scenarios.ROMP_A, 0, 0, 0]

    def plant_only(step: float = 5e-4) -> None:
        sim = Simulator(robot, pose=X, mass=366.0, params=PlantParameters(step=step))
        tau = sim.hold_torques
        for _ in range(int(H / 2e-3)):
            sim.step(tau)

    r_plant = _rate(plant_only, H)
    r_plant_fine = _rate(lambda: plant_only(2.5e-4), H, 1)
    print(f"plant only (ROMP, model II, 0.5 ms step)         {r_plant:7.2f} × real time")
    print(f"plant only (ROMP, 0.25 ms step, reference)       {r_plant_fine:7.2f} × real time")
    for arch, ctrl in (("PC2", "PD"), ("PC2", "SML"), ("PC1", "PD"), ("PCE", "SML")):
        r = _rate(
            lambda a=arch, c=ctrl: scenarios.romp_pick_and_place(
                a, c, "MPM1", each_way=30.0, back=False, horizon=H
            ),
            H,
        )
        print(
            f"ROMP pick-and-place {arch}-{ctrl:<3} in-process           {r:7.2f} × real time "
            f"(plant-only ratio {r / r_plant:.2f})"
        )
    r_rowc = _rate(
        lambda: scenarios.rowc_jet("intermediate", 0.9, line=True, duration=min(H, 10)),
        min(H, 10),
        1,
    )
    print(f"ROWC line TC2-PD IS(0.9) in-process               {r_rowc:7.2f} × real time")

    if args.no_service:
        return 0
    try:
        from cdpr_devtools import LiveServer
    except ImportError:
        print("service not available: skipped")
        return 0
    token = "bench-token"
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp) / "db.sqlite3", token=token) as srv,
    ):
        for robot_id, label, fn in (
            (
                "romp",
                "ROMP pick-and-place PC2-PD via service",
                lambda src: scenarios.romp_pick_and_place(
                    "PC2", "PD", "MPM1", back=False, horizon=min(H, 10), source=src
                ),
            ),
            (
                "rowc",
                "ROWC line TC2-PD BM via service      ",
                lambda src: scenarios.rowc_jet(
                    "barycenter", 0.0, line=True, duration=min(H, 10), source=src
                ),
            ),
        ):
            src = scenarios.stream_source(srv.url, token, robot_id, deadline=1.0)
            try:
                t0 = time.perf_counter()
                rec = fn(src)
                wall = time.perf_counter() - t0
            finally:
                src.close()
            rtt = np.array(src.round_trips)
            print(
                f"{label} {rec.times[-1] / wall:7.2f} × real time; round trip median "
                f"{np.median(rtt) * 1e3:.3f} ms, p99 {np.percentile(rtt, 99) * 1e3:.3f} ms, "
                f"{rtt.size} requests"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
