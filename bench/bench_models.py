"""Benchmark of models/: W + cable lengths (one pose, 10,000 poses), models I and II; K at one pose.

Run: .venv/bin/python bench/bench_models.py [--quick]

Reference = models.kinematics (cable_geometry + wrench_from_geometry); fast = models.fastpath.
Figures are the minimum over repeats of wall-clock time (the least-disturbed run) and of the
process CPU time (less sensitive to other processes on the machine; numpy runs single-threaded
here). Targets:
single-pose ROWC W_I ≤ 10 µs; batch ≥ 1,000,000 poses/s.
"""

from __future__ import annotations

import os
import sys
import time
import timeit
from collections.abc import Callable

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from models.fastpath import kernel  # noqa: E402
from models.kinematics import cable_geometry, wrench_from_geometry  # noqa: E402
from models.presets import preset  # noqa: E402
from models.stiffness import stiffness_matrix  # noqa: E402


def measure(fn: Callable[[], object], number: int, repeat: int) -> tuple[float, float]:
    """(best wall seconds per call, best CPU seconds per call) over ``repeat`` runs."""
    fn()
    walls, cpus = [], []
    for _ in range(repeat):
        c0 = time.process_time()
        walls.append(timeit.timeit(fn, number=number))
        cpus.append(time.process_time() - c0)
    return min(walls) / number, min(cpus) / number


def main() -> None:
    quick = "--quick" in sys.argv
    n_single, n_batch, rep = (2000, 3, 3) if quick else (20000, 10, 7)
    print(f"load average: {os.getloadavg()}, cpus: {os.cpu_count()}, numpy {np.__version__}")
    rng = np.random.default_rng(0)
    print("\n== one pose: W (6, m) + lengths (m,) ==")
    print(
        f"{'robot':6} {'model':5} {'reference µs':>13} {'fast µs':>9} {'fast cpu µs':>12} "
        f"{'speed-up':>9}"
    )
    for name in ("rowc", "romp"):
        robot = preset(name)
        X = robot.home_pose + np.array([0.05, -0.03, 0.02, 0.05, -0.02, 0.1])
        for model in ("I", "II"):
            k = kernel(robot, model)  # type: ignore[arg-type]

            def ref(X=X, robot=robot, model=model) -> object:
                return wrench_from_geometry(cable_geometry(robot, X, model))  # type: ignore[arg-type]

            def fast(X=X, k=k) -> object:
                return k.single(X)

            t_ref, _ = measure(ref, n_single // 4, rep)
            t_fast, c_fast = measure(fast, n_single, rep)
            print(
                f"{name:6} {model:5} {t_ref * 1e6:13.2f} {t_fast * 1e6:9.2f} "
                f"{c_fast * 1e6:12.2f} {t_ref / t_fast:8.1f}x"
            )

    print("\n== batch of 10,000 poses: W (N, 6, m) + lengths (N, m) ==")
    print(
        f"{'robot':6} {'model':5} {'reference ms':>13} {'fast ms':>8} {'fast cpu ms':>12} "
        f"{'fast poses/s':>13} {'speed-up':>9}"
    )
    for name in ("rowc", "romp"):
        robot = preset(name)
        XB = robot.home_pose + rng.uniform(-0.2, 0.2, (10_000, 6))
        for model in ("I", "II"):
            k = kernel(robot, model)  # type: ignore[arg-type]

            def refb(XB=XB, robot=robot, model=model) -> object:
                return wrench_from_geometry(cable_geometry(robot, XB, model))  # type: ignore[arg-type]

            def fastb(XB=XB, k=k) -> object:
                return k.batch(XB)

            t_ref, _ = measure(refb, max(1, n_batch // 3), rep)
            t_fast, c_fast = measure(fastb, n_batch, rep)
            print(
                f"{name:6} {model:5} {t_ref * 1e3:13.2f} {t_fast * 1e3:8.2f} "
                f"{c_fast * 1e3:12.2f} {1e4 / t_fast:13,.0f} {t_ref / t_fast:8.1f}x"
            )

    print("\n== stiffness K = K_p + K_a at one pose (models.stiffness) ==")
    for name in ("rowc", "romp"):
        robot = preset(name)
        X = robot.home_pose
        t = np.full(robot.m, 100.0)
        for model in ("I", "II"):

            def stiff(X=X, robot=robot, t=t, model=model) -> object:
                return stiffness_matrix(robot, X, t, model)  # type: ignore[arg-type]

            t_k, c_k = measure(stiff, n_single // 40, rep)
            print(f"{name:6} {model:5} K: {t_k * 1e6:9.1f} µs (cpu {c_k * 1e6:.1f} µs)")


if __name__ == "__main__":
    main()
