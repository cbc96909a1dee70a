"""Benchmark of the catenary cable model against the straight one, in the same run.

Run: .venv/bin/python bench/bench_catenary.py [--calls] [--survey]
Prints, for ROMP and camera4 at their home pose: the per-call time of ``distribute`` with
straight cables (the reference path, no compiled kernel, and the default path) and of
``distribute_sag`` with catenaries, their ratio (aim ≤ 10× the reference path) from the
medians, from the fastest calls and from the median CPU times (the last two are steadier on
a loaded machine: time spent preempted by other processes does not count in CPU time), the
fixed point's iterations and evaluations, the per-call time of the m catenaries alone, and a
workspace slice (6 × 6 on ROMP at z = 1 m, 7 × 5 on camera4 at z = 20 m) with and without
sag: the time ratio and the feasible shares (``--calls``: the per-call figures only).
``--survey``: the statuses of every method that applies over 60 camera4 poses (three 5 × 4
slices) and the formulation that settled them.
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


def per_call(fn: Callable[[], object], repeat: int = REPEAT) -> tuple[float, float]:
    """(median, fastest) time of one call [s] over ``repeat`` calls (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), float(np.min(times))


def cpu_per_call(fn: Callable[[], object], repeat: int = REPEAT) -> float:
    """Median CPU time of one call [s] (the process's own, so time spent preempted on a loaded
    machine does not count) over ``repeat`` calls after one warm-up."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return float(np.median(times))


def survey() -> None:
    """Statuses and formulations of every applicable method over 60 camera4 poses."""
    from collections import Counter

    from solvers.tension.result import Method
    from solvers.tension.sag import REFUSED

    robot = sagging_preset("camera4")
    pts = np.vstack(
        [slice_points(robot, "z", z, (5, 4), inset=1.0).points for z in (5.0, 20.0, 35.0)]
    )
    for meth in Method:
        if meth in REFUSED:
            continue
        statuses: Counter[str] = Counter()
        forms: Counter[str] = Counter()
        for p in pts:
            s = distribute_sag(robot, np.r_[p, 0.0, 0.0, 0.0], method=meth)
            statuses[s.distribution.status.value] += 1
            forms[str(s.distribution.details.get("catenary", {}).get("formulation"))] += 1
        print(f"camera4 {meth.value:24s} {dict(statuses)} formulation {dict(forms)}")


def main(calls_only: bool = False) -> None:
    for name in ("romp", "camera4"):
        robot = sagging_preset(name)
        X = robot.home_pose
        model = robot.own_model
        for method in ("barycenter", "qp_min_norm"):
            ref_ctx = DistributionContext(robot, use_kernel=False)
            t_ref, f_ref = per_call(
                partial(distribute, robot, X, method=method, model=model, context=ref_ctx)
            )
            t_def, _f = per_call(partial(distribute, robot, X, method=method, model=model))
            s = distribute_sag(robot, X, method=method)
            t_sag, f_sag = per_call(partial(distribute_sag, robot, X, method=method))
            c_ref = cpu_per_call(
                partial(distribute, robot, X, method=method, model=model, context=ref_ctx)
            )
            c_sag = cpu_per_call(partial(distribute_sag, robot, X, method=method))
            print(
                f"{name:8s} {method:12s} straight {t_ref * 1e3:6.2f} ms (reference path), "
                f"{t_def * 1e3:6.2f} ms (default); catenary {t_sag * 1e3:6.2f} ms: "
                f"{t_sag / t_ref:5.1f}x the reference path (fastest calls "
                f"{f_sag * 1e3:.2f} / {f_ref * 1e3:.2f} ms: {f_sag / f_ref:4.1f}x; CPU time "
                f"{c_sag * 1e3:.2f} / {c_ref * 1e3:.2f} ms: {c_sag / c_ref:4.1f}x); "
                f"{s.iterations} iterations, {s.evaluations} evaluations, "
                f"{s.distribution.status.value}"
            )
        t = np.asarray(s.distribution.tensions)
        t_cat, _f = per_call(partial(cable_catenaries, robot, X, t, model))
        print(f"{name:8s} {robot.m} catenaries from their tensions: {t_cat * 1e6:7.1f} µs")
        if calls_only:
            continue
        z, shape = (1.0, (6, 6)) if name == "romp" else (20.0, (7, 5))
        spec = slice_points(robot, "z", z, shape, inset=0.0 if name == "romp" else 1.0)
        t0 = time.perf_counter()
        straight = compute_map(preset(name), spec, model=model, executor="serial")
        t_map = time.perf_counter() - t0
        t0 = time.perf_counter()
        ws = sag_workspace(robot, spec)
        t_ws = time.perf_counter() - t0
        print(
            f"{name:8s} workspace slice {shape} at z = {z} m: straight {t_map * 1e3:.1f} ms, "
            f"{np.mean(straight.feasible):.0%} feasible; catenary {t_ws * 1e3:.0f} ms "
            f"({t_ws / t_map:.0f}x), {ws.fraction:.0%} feasible, largest sag ratio "
            f"{np.nanmax(ws.max_sag_ratio):.3g}"
        )


if __name__ == "__main__":
    import sys

    main(calls_only="--calls" in sys.argv[1:])
    if "--survey" in sys.argv[1:]:
        survey()
