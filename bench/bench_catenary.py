"""Benchmark of the catenary cable model against the straight one, in the same run.

Run: .venv/bin/python bench/bench_catenary.py
Prints, for ROMP and camera4 at their home pose: the per-call time of ``distribute`` with
straight cables (the reference path, no compiled kernel, and the default path) and of
``distribute_sag`` with catenaries, their ratio (aim ≤ 10× the reference path), the
fixed point's iterations and evaluations, the per-call time of the m catenaries alone, and
a workspace slice (6 × 6 on ROMP at z = 1 m, 7 × 5 on camera4 at z = 20 m) with and without
sag: the time ratio and the feasible shares.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

import numpy as np

from models.catenary import cable_catenaries
from models.presets import preset, sagging_preset
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag
from solvers.workspace import compute_map, slice_points
from solvers.workspace.sag import sag_workspace

REPEAT = 20


def per_call(fn: Callable[[], object], repeat: int = REPEAT) -> float:
    """Median time of one call [s] over ``repeat`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    for name in ("romp", "camera4"):
        robot = sagging_preset(name)
        X = robot.home_pose
        model = robot.own_model
        for method in ("barycenter", "qp_min_norm"):
            ref_ctx = DistributionContext(robot, use_kernel=False)
            t_ref = per_call(partial(distribute, robot, X, method=method, model=model,
                                     context=ref_ctx))
            t_def = per_call(partial(distribute, robot, X, method=method, model=model))
            s = distribute_sag(robot, X, method=method)
            t_sag = per_call(partial(distribute_sag, robot, X, method=method))
            print(f"{name:8s} {method:12s} straight {t_ref * 1e3:7.2f} ms (reference path), "
                  f"{t_def * 1e3:7.2f} ms (default); catenary {t_sag * 1e3:7.2f} ms: "
                  f"{t_sag / t_ref:5.1f}x the reference path; {s.iterations} iterations, "
                  f"{s.evaluations} evaluations, {s.distribution.status.value}")
        t = np.asarray(s.distribution.tensions)
        t_cat = per_call(partial(cable_catenaries, robot, X, t, model))
        print(f"{name:8s} {robot.m} catenaries from their tensions: {t_cat * 1e6:7.1f} µs")
        z, shape = (1.0, (6, 6)) if name == "romp" else (20.0, (7, 5))
        spec = slice_points(robot, "z", z, shape, inset=0.0 if name == "romp" else 1.0)
        t0 = time.perf_counter()
        straight = compute_map(preset(name), spec, model=model, executor="serial")
        t_map = time.perf_counter() - t0
        t0 = time.perf_counter()
        ws = sag_workspace(robot, spec)
        t_ws = time.perf_counter() - t0
        print(f"{name:8s} workspace slice {shape} at z = {z} m: straight {t_map * 1e3:.1f} ms, "
              f"{np.mean(straight.feasible):.0%} feasible; catenary {t_ws * 1e3:.0f} ms "
              f"({t_ws / t_map:.0f}x), {ws.fraction:.0%} feasible, largest sag ratio "
              f"{np.nanmax(ws.max_sag_ratio):.3g}")


if __name__ == "__main__":
    main()
