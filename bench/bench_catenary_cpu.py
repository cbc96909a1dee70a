"""CPU time per call of the sagging statics against the straight reference path, interleaved.

Run: .venv/bin/python bench/bench_catenary_cpu.py [calls]
For ROMP and camera4 at their home pose, barycenter and qp_min_norm: ``distribute_sag`` and
the straight ``distribute`` (reference path, no compiled kernel) called alternately ``calls``
times (default 60), each timed in the process's CPU time (``time.process_time``: time spent
preempted on a loaded machine does not count); prints the fastest and the first-quartile
call of each [ms] and their ratios. To compare two revisions, run it from each checkout in
turn, several rounds.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from models.presets import sagging_preset
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag


def main(calls: int = 60) -> None:
    rows = []
    for name in ("romp", "camera4"):
        robot = sagging_preset(name)
        X = robot.home_pose
        for method in ("barycenter", "qp_min_norm"):
            ctx = DistributionContext(robot, use_kernel=False)

            fns: tuple[Callable[[], object], ...] = (
                partial(distribute_sag, robot, X, method=method),
                partial(distribute, robot, X, method=method, model=robot.own_model, context=ctx),
            )
            times: list[list[float]] = [[], []]
            for fn in fns:
                fn()
            for _ in range(calls):
                for k, fn in enumerate(fns):
                    t0 = time.process_time()
                    fn()
                    times[k].append(time.process_time() - t0)
            ts, tr = (np.asarray(t) for t in times)
            rows.append(
                f"{name}/{method}: sag {ts.min() * 1e3:.2f} ms (p25 "
                f"{np.percentile(ts, 25) * 1e3:.2f}), ref {tr.min() * 1e3:.3f} ms, ratio min "
                f"{ts.min() / tr.min():.1f}x p25 "
                f"{np.percentile(ts, 25) / np.percentile(tr, 25):.1f}x"
            )
    print(" | ".join(rows))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 60)
