"""Benchmark of the catenary cable model against the straight one, in the same run.

Run: .venv/bin/python bench/bench_catenary.py
Prints, for ROMP and camera4 at their home pose: the per-call time of ``distribute`` with
straight cables (the reference path, no compiled kernel, and the default path) and of
``distribute_sag`` with catenaries, their ratio (aim ≤ 10× the reference path), the
fixed point's iterations and evaluations, and the per-call time of the m catenaries alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial

import numpy as np

from models.catenary import cable_catenaries
from models.presets import sagging_preset
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag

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


if __name__ == "__main__":
    main()
