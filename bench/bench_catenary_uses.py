"""Benchmark of the capabilities served with sagging cables, against the straight ones, in the
same run.

Run: .venv/bin/python bench/bench_catenary_uses.py [--rounds 2]
For ROMP and camera4 at their home pose, per round (the rounds alternate straight and sagging
measurements): the platform stiffness (catenary_stiffness of the sagging statics' catenaries
vs models.stiffness), SOTDA corners / exact and ν-intermediate (distribute_sag vs distribute
on the reference path), a workspace slice per pose (sag_map vs compute_map) and a trajectory
per sample (sample with the sagging statics vs the vectorised straight check). Each line:
median and fastest time per call (or per pose / sample) of both, and their ratio from the
medians and from the fastest calls (the second is steadier on a loaded machine).
``--so-survey``: the statuses of sotda_corners, sotda_exact and intermediate (ν = 0.5) with
sag over camera4's 60 survey poses and 32 ROMP poses (docs/catenary.md).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from models.catenary_stiffness import catenary_stiffness
from models.presets import preset, sagging_preset
from models.stiffness import stiffness_matrix
from solvers import trajectory as tr
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag
from solvers.workspace import compute_map, slice_points
from solvers.workspace.sag import sag_map

REPEAT = 10


def per_call(fn: Callable[[], object], repeat: int = REPEAT, per: int = 1) -> tuple[float, float]:
    """(median, fastest) time of one call [s] / ``per`` over ``repeat`` calls (after one)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / per)
    return float(np.median(times)), float(np.min(times))


def line(label: str, straight: tuple[float, float], sag: tuple[float, float]) -> None:
    print(
        f"  {label:<28} straight {straight[0] * 1e3:8.3f} ms ({straight[1] * 1e3:7.3f})   "
        f"sag {sag[0] * 1e3:8.3f} ms ({sag[1] * 1e3:7.3f})   "
        f"ratio {sag[0] / straight[0]:6.1f}× ({sag[1] / straight[1]:5.1f}×)"
    )


def one_round(name: str) -> None:
    robot, straight = sagging_preset(name), preset(name)
    X = robot.home_pose
    geo = robot.own_model
    ctx = DistributionContext(straight, use_kernel=False)
    s = distribute_sag(robot, X)
    assert s.cables is not None
    cables = s.cables
    d0 = distribute(straight, X, model=geo, context=ctx)
    line(
        "stiffness K",
        per_call(lambda: stiffness_matrix(straight, X, d0.tensions, geo)),
        per_call(lambda: catenary_stiffness(robot, X, cables, geo)),
    )
    for meth, nu in (("sotda_corners", 0.0), ("sotda_exact", 0.0), ("intermediate", 0.5)):
        line(
            meth,
            per_call(partial(distribute, straight, X, method=meth, nu=nu, model=geo, context=ctx)),
            per_call(partial(distribute_sag, robot, X, method=meth, nu=nu), repeat=4),
        )
    z = 1.0 if name == "romp" else 20.0
    spec = slice_points(robot, "z", z, (4, 3), inset=1.0 if name == "camera4" else 0.0)
    n = spec.n
    line(
        f"workspace, per pose ({n})",
        per_call(lambda: compute_map(straight, spec, model=geo), per=n),
        per_call(lambda: sag_map(robot, spec, model=geo), repeat=2, per=n),
    )
    offset = np.array([0.3, 0.2, 0.1, 0, 0, 0]) if name == "romp" else np.array([5, 3, 2, 0, 0, 0])
    state = tr.MotionState(pose=X, twist=np.zeros(6), acceleration=np.zeros(6))
    traj = tr.plan_point_to_point(robot, state, X + offset, tr.Limits.of(1.0, 1.0, 5.0))
    k = tr.sample(straight, traj, 0.05, geo).n
    line(
        f"trajectory, per sample ({k})",
        per_call(lambda: tr.sample(straight, traj, 0.05, geo), per=k),
        per_call(lambda: tr.sample(robot, traj, 0.05, geo), repeat=2, per=k),
    )


def so_survey() -> None:
    """Statuses of the stiffness-oriented methods with sag over camera4's 60 survey poses
    (three 5 × 4 slices at z = 5, 20, 35 m, 1 m inset) and 32 ROMP poses (z = 0.5, 1 m)."""
    from collections import Counter

    cases = (("camera4", (5.0, 20.0, 35.0), (5, 4), 1.0), ("romp", (0.5, 1.0), (4, 4), 0.0))
    for name, zs, shape, inset in cases:
        robot = sagging_preset(name)
        pts = np.vstack([slice_points(robot, "z", z, shape, inset=inset).points for z in zs])
        for meth in ("sotda_corners", "sotda_exact", "intermediate"):
            c: Counter[str] = Counter()
            for p in pts:
                s = distribute_sag(robot, np.r_[p, 0.0, 0.0, 0.0], method=meth, nu=0.5)
                c[s.distribution.status.value] += 1
            print(f"{name} {len(pts)} poses {meth:14s} {dict(c)}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--so-survey", action="store_true", help="the SOTDA statuses survey")
    args = ap.parse_args()
    if args.so_survey:
        so_survey()
        return
    for r in range(args.rounds):
        for name in ("romp", "camera4"):
            print(f"round {r + 1}, {name}:")
            one_round(name)


if __name__ == "__main__":
    main()
