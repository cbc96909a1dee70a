"""Per-message cost of the literature methods against the barycenter. Run:

    PYTHONPATH=. .venv/bin/python bench/bench_literature_methods.py [--n 200] [--repeat 3]

For ROWC and ROMP (redundancy 2) and user robots with 9 and 10 cables (r = 3, 4) at n poses
on a 4 cm circle around home (water jet 5 N along y), the median CPU cost [µs] of one
``distribute`` call with one DistributionContext per method, as in a control loop (the
analytic centre and smooth slack start from the previous tensions), for barycenter
(the compiled kernel at r = 2, the polytope at r ≠ 2), analytic_centre,
analytic_centre_weighted (stiffness gain 1) and smooth_slack; printed with the ratio to the
barycenter of the same robot. A cold row (a fresh context per call: the median start) is
printed for the analytic centre.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from models.presets import preset  # noqa: E402
from models.robot import Robot  # noqa: E402
from solvers.tension import DistributionContext, distribute, warmup  # noqa: E402
from tests.solvers.tension.tension_helpers import extended_robot  # noqa: E402

WATER = np.array([0.0, 5.0, 0.0, 0.0, 0.0, 0.0])
METHODS: list[tuple[str, dict[str, Any]]] = [
    ("barycenter", {}),
    ("analytic_centre", {}),
    ("analytic_centre_weighted", {"stiffness_gain": 1.0}),
    ("smooth_slack", {}),
]


def poses(robot: Robot, n: int) -> np.ndarray:
    """n poses on a 4 cm horizontal circle around home (N, 6) [m, rad]."""
    X = np.tile(robot.home_pose, (n, 1))
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    X[:, 0] += 0.04 * np.cos(a)
    X[:, 1] += 0.04 * np.sin(a)
    return X


def cost(
    robot: Robot, meth: str, kw: dict[str, Any], X: np.ndarray, repeat: int, cold: bool = False
) -> float:
    """Median CPU cost of one call [µs] over the poses, best of ``repeat`` passes."""
    best = np.inf
    for _ in range(repeat):
        ctx = DistributionContext(robot)
        times = []
        for x in X:
            c = DistributionContext(robot) if cold else ctx
            t0 = time.process_time_ns()
            d = distribute(robot, x, external_wrench=WATER, method=meth, context=c, **kw)
            times.append((time.process_time_ns() - t0) / 1e3)
            assert d.feasible, (robot.name, meth, d.status)
        best = min(best, float(np.median(times)))
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warmup()
    rowc = preset("rowc")
    robots = [
        preset("rowc"),
        preset("romp"),
        extended_robot(rowc, 9, 0, "rigid9"),
        extended_robot(rowc, 10, 0, "rigid10"),
    ]
    print(f"median CPU µs per call (n = {args.n}, best of {args.repeat}); ratio to barycenter")
    for robot in robots:
        X = poses(robot, args.n)
        base = cost(robot, "barycenter", {}, X, args.repeat)
        line = [f"{robot.name:8s} r={robot.redundancy}  barycenter {base:8.1f}"]
        for meth, kw in METHODS[1:]:
            c = cost(robot, meth, kw, X, args.repeat)
            line.append(f"{meth} {c:8.1f} ({c / base:5.1f}×)")
        cold = cost(robot, "analytic_centre", {}, X[: max(1, args.n // 4)], 1, cold=True)
        line.append(f"analytic_centre cold {cold:8.1f} ({cold / base:5.1f}×)")
        print("  ".join(line))


if __name__ == "__main__":
    main()
