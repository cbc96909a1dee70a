"""Cost of the polygon-family methods per redundancy. Run:

    PYTHONPATH=. .venv/bin/python bench/bench_redundancy.py [--n 40] [--repeat 3]

For user robots with redundancy r = 1 … 4 (rigid platforms built from ROWC with 7, 8 (ROWC
itself), 9, 10 cables; point masses with 4 and 6 cables) at n poses around their home pose
(water jet 5 N along y), the median and p99 CPU cost and the median wall time [µs] of one
``distribute`` call for barycenter, sotda_corners, intermediate (ν = 0.5, corner form) and
sotda_exact; r = 2 is shown on both its compiled kernel and its Python reference path.
References measured in the same run: the r = 2 kernel barycenter (ratio column) and one
cvxpy + clarabel LP (lp_feasibility) at the same poses. Redundancy 5 is refused (the message
is printed).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests package

from models.errors import UnsupportedError  # noqa: E402
from models.presets import preset  # noqa: E402
from models.robot import Robot  # noqa: E402
from solvers.tension import DistributionContext, distribute, warmup  # noqa: E402
from tests.solvers.tension.tension_helpers import extended_robot, redundancy_robots  # noqa: E402

METHODS = ("barycenter", "sotda_corners", "intermediate", "sotda_exact")
WATER = [0.0, 5.0, 0.0, 0.0, 0.0, 0.0]


def poses(robot: Robot, n: int) -> np.ndarray:
    """n poses on a 4 cm circle around home (horizontal), orientation of home."""
    X = np.tile(robot.home_pose, (n, 1))
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    X[:, 0] += 0.04 * np.cos(a)
    X[:, 1] += 0.04 * np.sin(a)
    return X


def cost(
    robot: Robot, method: str, X: np.ndarray, repeat: int, use_kernel: bool = True
) -> tuple[float, float, float, str]:
    """(median CPU, p99 CPU, median wall) [µs] of distribute over the poses, and the statuses.

    CPU time (CLOCK_PROCESS_CPUTIME_ID) is what one call costs; wall time on a shared,
    loaded machine also counts the time the process waited for a core."""
    ctx = DistributionContext(robot, use_kernel=use_kernel)
    distribute(robot, X[0], external_wrench=WATER, method=method, nu=0.5, context=ctx)
    cpu, wall = [], []
    seen: set[str] = set()
    for _ in range(repeat):
        for x in X:
            c0, t0 = time.process_time_ns(), time.perf_counter_ns()
            d = distribute(robot, x, external_wrench=WATER, method=method, nu=0.5, context=ctx)
            wall.append((time.perf_counter_ns() - t0) * 1e-3)
            cpu.append((time.process_time_ns() - c0) * 1e-3)
            seen.add(d.status.value)
    return (
        float(np.median(cpu)),
        float(np.percentile(cpu, 99)),
        float(np.median(wall)),
        ",".join(sorted(seen)),
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warmup()
    users = redundancy_robots()
    rowc = preset("rowc")
    rows: list[tuple[str, Robot, bool]] = [
        ("rigid7", users["rigid7"], True),
        ("rowc (kernel)", rowc, True),
        ("rowc (reference)", rowc, False),
        ("rigid9", users["rigid9"], True),
        ("rigid10", users["rigid10"], True),
        ("mass4", users["mass4"], True),
        ("mass6", users["mass6"], True),
    ]
    X_ref = poses(rowc, args.n)
    ref_bm = cost(rowc, "barycenter", X_ref, args.repeat)[0]
    lp, _, lp_wall, _ = cost(rowc, "lp_feasibility", X_ref, 1)
    print(
        f"reference, same run (CPU time): r = 2 kernel barycenter {ref_bm:.1f} µs; cvxpy + "
        f"clarabel LP (lp_feasibility) {lp:.0f} µs (wall {lp_wall:.0f} µs)\n"
    )
    print(
        f"{'robot':<18}{'r':>2} {'dof':>3} {'vertices':>8}  {'method':<14}"
        f"{'CPU µs':>9}{'p99':>9}{'wall µs':>9}{'× r2 BM':>8}{'× LP':>7}  status"
    )
    for label, robot, kernel in rows:
        X = poses(robot, args.n)
        d = distribute(robot, X[0], external_wrench=WATER)
        feas = d.details.get("polytope", d.details.get("polygon"))
        nv = 0 if feas is None else feas.vertices.shape[0]
        for method in METHODS:
            med, p99, wall, seen = cost(
                robot, method, X, args.repeat if method != "sotda_exact" else 1, kernel
            )
            print(
                f"{label:<18}{robot.redundancy:>2} {robot.dof:>3} {nv:>8}  {method:<14}"
                f"{med:>9.1f}{p99:>9.1f}{wall:>9.1f}{med / ref_bm:>8.1f}{med / lp:>7.2f}  "
                f"{seen}"
            )
    r11 = extended_robot(rowc, 11, 3, "user11")
    try:
        distribute(r11, r11.home_pose, method="barycenter")
    except UnsupportedError as err:
        print(f"\nredundancy 5 (11 cables): refused: {err.message}")


if __name__ == "__main__":
    main()
