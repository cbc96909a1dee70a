"""Tension-distribution speed (SPEC §6.1, 500 Hz control cycle). Run:

    .venv/bin/python bench/bench_tension.py [--n 5000]

Prints, for ROWC along its test line with the water-jet wrench:
- per control cycle (pose → W → polygon → BM, SO corners, IS): median and p99 [µs];
- the barycenter alone;
- the same selection through cvxpy + clarabel, measured in the same run, and the speed ratio:
  the feasible tensions closest to the IS tensions (one QP; a lower bound on the cost of the
  selection, which cvxpy cannot express directly), as a parametrised problem built once and
  as a problem built per call;
- proxsuite QP per call (warm-started, through distribute and raw);
- the batch form (distribute_batch) in distributions/s.
Targets: median ≤ 50 µs, p99 ≤ 150 µs, ≥ 50× faster than cvxpy + clarabel.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from models.kinematics import wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from solvers.tension import DistributionContext, distribute, distribute_batch
from solvers.tension.reference import ParametricSelection, qp_reference

WATER = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])


def timed(fn: Callable[[Any], object], poses: Any, repeat: int = 1) -> np.ndarray:
    out = np.empty(len(poses) * repeat)
    k = 0
    for _ in range(repeat):
        for X in poses:
            t0 = time.perf_counter_ns()
            fn(X)
            out[k] = (time.perf_counter_ns() - t0) * 1e-3
            k += 1
    return out


def line(n: int) -> np.ndarray:
    X = np.zeros((n, 6))
    X[:, 0] = np.linspace(0.5, 2.5, n)
    X[:, 1] = 0.35
    X[:, 2] = 0.59
    return X


def cpu_per_call(fn: Callable[[Any], object], poses: Any) -> float:
    """CPU time per call [µs] (less sensitive to other processes than wall time)."""
    c0 = time.process_time()
    for X in poses:
        fn(X)
    return (time.process_time() - c0) / len(poses) * 1e6


def stats(name: str, us: np.ndarray) -> float:
    med, p99 = np.median(us), np.percentile(us, 99)
    print(f"{name:<52s} median {med:8.1f} µs   p99 {p99:8.1f} µs   (n={us.size})")
    return float(med)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=3000)
    args = ap.parse_args()
    rowc = preset("rowc")
    poses = line(args.n)
    ctx = DistributionContext(rowc)

    def cycle(X: np.ndarray) -> Any:
        return distribute(rowc, X, external_wrench=WATER, method="intermediate", nu=0.5,
                          context=ctx)

    def bm(X: np.ndarray) -> Any:
        return distribute(rowc, X, external_wrench=WATER, method="barycenter", context=ctx)

    for X in poses[:200]:  # warm-up
        cycle(X)
    print("ROWC, line x ∈ [0.5, 2.5] m, y = 0.35, z = 0.59, w_e = [0, 30, 0, 0, 0, 0] N")
    med_cycle = stats("cycle: W → polygon → BM + SO corners + IS", timed(cycle, poses))
    print(f"{'  (CPU time per cycle)':<52s} {cpu_per_call(cycle, poses):8.1f} µs")
    stats("barycenter only", timed(bm, poses))

    sel = ParametricSelection(rowc.m, 6)
    targets = [cycle(X).tensions for X in poses[:300]]

    def cvx(i: int) -> Any:
        X = poses[i]
        W = wrench_matrix(rowc, X)
        w = gravity_wrench(rowc, X) + WATER
        return sel.solve(W, w, targets[i], rowc.t_min, rowc.t_max)

    for i in range(20):
        cvx(i)
    us_cvx = timed(cvx, list(range(300)))
    med_cvx = stats("cvxpy + clarabel, same selection (parametrised)", us_cvx)
    print(f"{'speed ratio cvxpy+clarabel / polygon cycle':<52s} {med_cvx / med_cycle:8.1f} ×")

    def cvx_fresh(i: int) -> Any:
        X = poses[i]
        W = wrench_matrix(rowc, X)
        w = gravity_wrench(rowc, X) + WATER
        return qp_reference(W, w, rowc.t_min, rowc.t_max, np.ones(rowc.m), targets[i])

    med_fresh = stats("cvxpy + clarabel, problem built per call", timed(cvx_fresh, range(100)))
    print(f"{'speed ratio (built per call) / polygon cycle':<52s} {med_fresh / med_cycle:8.1f} ×")

    ctx_qp = DistributionContext(rowc)

    def qp(X: np.ndarray) -> Any:
        return distribute(rowc, X, external_wrench=WATER, method="qp_reference", context=ctx_qp)

    for X in poses[:50]:
        qp(X)
    stats("proxsuite QP (qp_reference, warm, polished)", timed(qp, poses))
    romp = preset("romp")
    ctx_r = DistributionContext(romp)
    rposes = np.zeros((args.n, 6))
    rposes[:, 1] = np.linspace(-1.4, 1.4, args.n)
    rposes[:, 2] = 1.2
    stats("ROMP proxsuite QP (qp_min_norm, model I)", timed(
        lambda X: distribute(romp, X, method="qp_min_norm", context=ctx_r), rposes))
    stats("ROMP barycenter (model II, models.fastpath W)", timed(
        lambda X: distribute(romp, X, method="barycenter", model="II", context=ctx_r),
        rposes[:500]))

    nb = 20_000
    bposes = line(nb)
    t0 = time.perf_counter()
    res = distribute_batch(rowc, bposes, external_wrench=WATER, method="barycenter")
    dt = time.perf_counter() - t0
    n_ok = sum(1 for s in res.status if s.value == "feasible")
    print(f"{'batch barycenter (distribute_batch)':<52s} {nb / dt:10.0f} distributions/s "
          f"({n_ok}/{nb} feasible)")
    t0 = time.perf_counter()
    distribute_batch(rowc, bposes[:5000], external_wrench=WATER, method="intermediate", nu=0.5)
    dt = time.perf_counter() - t0
    print(f"{'batch intermediate (BM + SO corners + IS)':<52s} {5000 / dt:10.0f} distributions/s")
    t0 = time.perf_counter()
    for X in bposes[:5000]:
        bm(X)
    dt = time.perf_counter() - t0
    print(f"{'loop of distribute(barycenter), for comparison':<52s} {5000 / dt:10.0f} "
          "distributions/s")


if __name__ == "__main__":
    main()
