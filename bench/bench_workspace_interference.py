"""Benchmark of workspace maps with the clearance layer: the map with ``interference=True``
(the layer computed in the map's own blocks) against the plain map and against the plain map
followed by a separate clearance pass over the same poses (``interference_map``), same run.

Run: .venv/bin/python bench/bench_workspace_interference.py [--rounds 2] [--shape 20]
Prints, for ROMP (model II) and ROWC (model I) with 5 obstacles (bench_interference's seeded
cell) over a shape³ grid, serial executor, the best time of each variant over alternating
rounds and the ratios: with layer / plain, with layer / plain + separate pass (≈ 1: computing
the layer inside the blocks costs nothing beyond the clearances themselves).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_interference import obstacles  # noqa: E402

from models.presets import preset  # noqa: E402
from solvers.interference import warmup  # noqa: E402
from solvers.interference.maps import interference_map  # noqa: E402
from solvers.workspace import compute_map, grid_points  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--shape", type=int, default=20)
    args = ap.parse_args()
    warmup()
    for name, model in (("romp", "II"), ("rowc", "I")):
        base = preset(name)
        robot = replace(base, obstacles=obstacles(base, 5))
        spec = grid_points(robot, (args.shape,) * 3)
        runs = {
            "plain": partial(compute_map, robot, spec, model=model, executor="serial"),
            "with layer": partial(
                compute_map, robot, spec, model=model, executor="serial", interference=True
            ),
            "plain + pass": partial(interference_map, robot, spec, model=model, executor="serial"),
        }
        runs["with layer"]()  # load the kernels once
        best = {k: float("inf") for k in runs}
        for _ in range(args.rounds):  # alternate the variants in every round
            for key, fn in runs.items():
                t0 = time.perf_counter()
                fn()
                best[key] = min(best[key], time.perf_counter() - t0)
        n = spec.n
        print(
            f"{name} (model {model}, 5 obstacles, {n} poses): "
            + ", ".join(f"{k} {v:.3f} s" for k, v in best.items())
            + f"; with layer / plain {best['with layer'] / best['plain']:.1f}×, "
            f"with layer / (plain + pass) {best['with layer'] / best['plain + pass']:.2f}×"
        )


if __name__ == "__main__":
    main()
