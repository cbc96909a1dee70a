"""Tension-distribution speed (design §6.1, 500 Hz control cycle). Run:

    .venv/bin/python bench/bench_tension.py [--n 5000]

Prints the compiled kernel's per-distribution cost of the BM + SO + IS cycle and of the
barycenter on ROWC (model I) and ROMP (model II), per robot and summed (``--kernel-only``:
only these), then, for ROWC along its test line with the water-jet wrench:
- per control cycle (pose → W → polygon → BM, SO corners, IS): median and p99 [µs];
- the barycenter alone;
- the same selection through cvxpy + clarabel, measured in the same run, and the speed ratio:
  the feasible tensions closest to the IS tensions (one QP; a lower bound on the cost of the
  selection, which cvxpy cannot express directly), as a parametrised problem built once and
  as a problem built per call;
- proxsuite QP per call (warm-started, through distribute and raw);
- the batch form (distribute_batch) in distributions/s (kernel serial / parallel);
- the numba compile time: uncached (fresh NUMBA_CACHE_DIR, in a subprocess), cached (second
  subprocess on the same cache), and warmup() in this process;
- the Python reference path (DistributionContext(use_kernel=False)) for comparison, and ROMP
  model II per cycle (kernel vs reference);
- the Python around the kernel, as a table: one ``distribute()`` call, the call with every
  field but ``details`` read after it, and one ``StreamSolver.solve`` (the stream's solver
  step, lists in and out) per kernel method, each as a ratio to the kernel's own
  per-distribution cost in a serial batch (ROWC model I, ROMP model II), the four measured in
  turn in each of ``--rounds`` rounds (default 2) of this run.
Targets: median ≤ 50 µs, p99 ≤ 150 µs, ≥ 50× faster than cvxpy + clarabel; distribute() with
every field read and StreamSolver.solve ≤ 1.5 × the kernel's per-distribution cost.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from models.kinematics import GeometricModel, wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from solvers.tension import DistributionContext, distribute, distribute_batch, warmup
from solvers.tension.reference import ParametricSelection, qp_reference
from solvers.tension.result import Method

try:
    from solvers.tension import StreamSolver
except ImportError:  # a revision before the kernel sub-package
    from solvers.tension.stream_solver import StreamSolver  # type: ignore[no-redef]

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


def compile_times() -> None:
    """warmup() in fresh interpreters: uncached (empty cache dir), then cached."""
    code = (
        "import time, json; t0 = time.perf_counter(); from solvers.tension import warmup; "
        "t1 = time.perf_counter(); w = warmup(); "
        "print(json.dumps({'import': t1 - t0, 'warmup': time.perf_counter() - t1, **w}))"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("uncached", "cached"):
            r = subprocess.run(
                [sys.executable, "-c", code],
                env=env,
                cwd=root,
                capture_output=True,
                text=True,
                check=True,
            )
            res = json.loads(r.stdout.strip().splitlines()[-1])
            parts = ", ".join(f"{k} {v:.2f} s" for k, v in res.items())
            print(f"{'compile (' + label + ', fresh process)':<52s} {parts}")


def kernel_runner(
    robot: Any, method: str, model: str
) -> Callable[[np.ndarray, np.ndarray], None] | None:
    """A serial kernel batch over poses (N, 6) balancing ws (N, 6) (``KernelData.run_batch``;
    ``fast.batch`` on revisions before the kernel sub-package); None if the revision has no
    kernel batch for the model."""
    lo, hi = np.asarray(robot.t_min, float), np.asarray(robot.t_max, float)
    meth, probe = Method(method), (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    ctx = DistributionContext(robot)
    try:
        from solvers.tension.kernel.data import kernel_data
        from solvers.tension.kernel.plan import kernel_plan
    except ImportError:  # a revision before the kernel sub-package
        from solvers.tension import fast  # type: ignore[attr-defined]

        if model == "II" and "point_model" not in fast.batch.__code__.co_varnames:
            return None
        kw = {"point_model": model == "I", "context": ctx}

        def run(P: np.ndarray, w: np.ndarray) -> None:
            fast.batch(robot, P, w, meth, lo, hi, 0.5, probe, **kw)

        return run
    kd, plan = kernel_data(ctx), kernel_plan(robot, meth, ctx, model)
    assert kd is not None
    assert plan is not None
    bounds, fixed = kd.bounds(lo, hi)
    probe_d = kd.mode_probe(plan.mode, probe)

    def run_batch(P: np.ndarray, w: np.ndarray) -> None:
        kd.run_batch(P, w, bounds, probe_d, plan.mode, 0.5, fixed, plan.point)

    return run_batch


#: the kernel cycles' clock: wall time, or this process's CPU time (``--cpu-time``: less
#: sensitive to other processes on a loaded host)
CLOCK: list[Callable[[], float]] = [time.perf_counter]


def batch_call_cost(run: Callable[[np.ndarray, np.ndarray], None], poses: np.ndarray) -> float:
    """The Python cost of one empty batch call [s] (subtracted from every chunk)."""
    clock = CLOCK[0]
    empty = []
    for _ in range(200):
        t0 = clock()
        run(poses[:0], poses[:0])
        empty.append(clock() - t0)
    return float(np.median(empty))


def kernel_samples(
    run: Callable[[np.ndarray, np.ndarray], None],
    poses: np.ndarray,
    ws: np.ndarray,
    call: float,
    chunk: int = 20,
) -> list[float]:
    """The kernel's per-distribution cost [µs] of each batch of ``chunk`` poses, less the
    empty call's cost (short batches: a scheduler preemption spoils few of them)."""
    clock = CLOCK[0]
    per: list[float] = []
    for k in range(0, len(poses) - chunk + 1, chunk):
        P, w = poses[k : k + chunk], ws[k : k + chunk]
        t0 = clock()
        run(P, w)
        per.append((clock() - t0 - call) / chunk * 1e6)
    return per


def kernel_cost(
    robot: Any, poses: np.ndarray, ws: np.ndarray, method: str, model: str
) -> float | None:
    """The kernel's per-distribution cost in a serial batch [µs]: the median over batches of
    20 poses less the cost of an empty call (:func:`kernel_samples`); None if the revision
    has no kernel batch for the model."""
    run = kernel_runner(robot, method, model)
    if run is None:
        return None
    run(poses[:20], ws[:20])  # warm
    return float(np.median(kernel_samples(run, poses, ws, batch_call_cost(run, poses))))


def kernel_cycles(
    rowc: Any, poses: np.ndarray, romp: Any, rposes: np.ndarray, rounds: int = 3
) -> None:
    """The kernel's per-distribution cost (:func:`kernel_cost`) of the BM + SO + IS cycle
    (``intermediate``) on ROWC (model I, water-jet wrench) and ROMP (model II), and of the
    barycenter alone, per robot and summed: the median of ``rounds`` rounds, each robot
    measured in turn."""
    cases = (
        ("ROWC model I", rowc, poses, WATER, "I"),
        ("ROMP model II", romp, rposes, np.zeros(6), "II"),
    )
    for method in ("intermediate", "barycenter"):
        per: dict[str, list[float]] = {label: [] for label, *_ in cases}
        for _ in range(rounds):
            for label, robot, P, wrench, model in cases:
                ws = np.asarray(gravity_wrench(robot, P)) + wrench
                cost = kernel_cost(robot, P, ws, method, model)
                per[label].append(math.nan if cost is None else cost)
        meds = {label: float(np.median(v)) for label, v in per.items()}
        parts = ", ".join(f"{label} {v:5.2f} µs" for label, v in meds.items())
        name = "kernel cycle BM + SO + IS" if method == "intermediate" else "kernel barycenter"
        print(f"{name:<32s} {parts}, sum {sum(meds.values()):5.2f} µs")


def _nothing(X: Any) -> None:
    return None


def _every_field(d: Any) -> tuple[Any, ...]:
    """Every field of a Distribution but ``details``, read once (what a controller reads:
    tensions, status, action, motor torques, margins; and the rest)."""
    return (
        d.tensions,
        d.motor_torques,
        d.status,
        d.action,
        d.residual,
        d.scaled_residual,
        d.margin_min,
        d.margin_max,
        d.wrench,
        d.method,
        d.message,
    )


#: one row of the overhead table: label, then per round (kernel, distribute, distribute with
#: every field read, StreamSolver.solve) [µs]
OverheadRow = tuple[str, list[tuple[float, float, float, float]]]


def python_overhead(
    robot: Any, poses: np.ndarray, wrench: np.ndarray, model: GeometricModel, rounds: int
) -> list[OverheadRow]:
    """Per kernel method: the kernel's per-distribution batch cost, one ``distribute()`` call,
    the call with every field but ``details`` read after it, and one ``StreamSolver.solve``
    (lists in and out), medians [µs] less the timer's own cost, in each of ``rounds`` rounds
    the four measured in turn on each block of 100 poses (same poses, same wrench)."""
    ws = np.asarray(gravity_wrench(robot, poses)) + wrench
    ctx = DistributionContext(robot)
    lean = StreamSolver(robot, ctx)
    pose_lists = [X.tolist() for X in poses]
    ext = wrench.tolist()
    rows: list[OverheadRow] = []
    for method in ("barycenter", "sotda_corners", "intermediate"):
        meth = Method(method)

        def one(X: np.ndarray, method: str = method) -> Any:
            return distribute(
                robot, X, external_wrench=wrench, method=method, nu=0.5, model=model, context=ctx
            )

        def stream(X: list[float], meth: Method = meth) -> Any:
            return lean.solve(X, ext, None, meth, 0.5, (0.0, 1.0, 0, 0, 0, 0), model)

        def every_field(X: np.ndarray) -> Any:  # the call, then every field but details read
            return _every_field(one(X))

        for X, L in zip(poses[:100], pose_lists[:100]):  # warm-up
            one(X)
            stream(L)
            every_field(X)
        run = kernel_runner(robot, method, model)
        per_round: list[tuple[float, float, float, float]] = []
        if run is not None:
            call = batch_call_cost(run, poses)
        for _ in range(rounds if run is not None else 0):
            assert run is not None
            # what timed() itself costs per call (two clock reads, the loop, an empty function
            # call): subtracted from every median, as the empty batch call from the kernel's
            clock = float(np.median(timed(_nothing, poses, 3)))
            # the four in turn on blocks of 100 poses (a change of the host's load between
            # them then moves all four): each median over all blocks, three passes
            samples: list[list[float]] = [[], [], [], []]
            for _ in range(3):
                for b in range(0, len(poses), 100):
                    block, wblock, lblock = (
                        poses[b : b + 100],
                        ws[b : b + 100],
                        pose_lists[b : b + 100],
                    )
                    samples[0] += kernel_samples(run, block, wblock, call)
                    samples[1] += timed(one, block).tolist()
                    samples[2] += timed(every_field, block).tolist()
                    samples[3] += timed(stream, lblock).tolist()
            kernel, d_us, f_us, s_us = (float(np.median(v)) for v in samples)
            per_round.append((kernel, d_us - clock, f_us - clock, s_us - clock))
        rows.append((f"{robot.name.upper()} model {model} {method}", per_round))
    return rows


def print_overhead(rows: list[OverheadRow]) -> None:
    """The table: per (robot, method) and round, the kernel [µs] and each call [µs] with its
    ratio to the kernel of the same round (target ≤ 1.5×)."""
    print(
        "| robot, model, method | round | kernel µs | distribute µs (÷ kernel) "
        "| distribute + every field read µs (÷ kernel) | StreamSolver.solve µs (÷ kernel) |"
    )
    print("|---|---|---|---|---|---|")
    for label, per_round in rows:
        if not per_round:
            print(f"| {label} | — | no kernel batch for this model in this revision | | | |")
            continue
        for k, (kernel, d_us, f_us, s_us) in enumerate(per_round, 1):
            cells = " | ".join(f"{v:5.2f} ({v / kernel:4.2f} ×)" for v in (d_us, f_us, s_us))
            print(f"| {label} | {k} | {kernel:5.2f} | {cells} |")
    worst = [
        max(f_us / kernel, s_us / kernel)
        for _, per_round in rows
        for kernel, _, f_us, s_us in per_round
    ]
    if worst:
        print(
            f"largest ratio (distribute + every field read, StreamSolver.solve): "
            f"{max(worst):4.2f} × (target ≤ 1.5 ×)"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    ap.add_argument(
        "--overhead-only",
        action="store_true",
        help="only the distribute() / StreamSolver.solve vs kernel ratios",
    )
    ap.add_argument(
        "--rounds", type=int, default=2, help="rounds of the overhead table (each measures all)"
    )
    ap.add_argument(
        "--kernel-only", action="store_true", help="only the kernel's per-distribution costs"
    )
    ap.add_argument(
        "--cpu-time",
        action="store_true",
        help="the kernel's per-distribution costs in this process's CPU time (not wall time)",
    )
    args = ap.parse_args()
    if args.cpu_time:
        CLOCK[0] = time.process_time
    if not args.no_compile:
        compile_times()
    t0 = time.perf_counter()
    warmup(parallel=True)
    print(f"{'warmup() in this process (default cache)':<52s} {time.perf_counter() - t0:8.2f} s")
    rowc = preset("rowc")
    poses = line(args.n)
    romp = preset("romp")
    rposes = np.zeros((args.n, 6))
    rposes[:, 1] = np.linspace(-1.4, 1.4, args.n)
    rposes[:, 2] = 1.2
    kernel_cycles(rowc, poses, romp, rposes)
    if args.kernel_only:
        return
    print("Python around the kernel: median per call [µs] and ratio to the kernel's batch cost")
    print_overhead(
        python_overhead(rowc, poses, WATER, "I", args.rounds)
        + python_overhead(romp, rposes, np.zeros(6), "II", args.rounds)
    )
    if args.overhead_only:
        return
    ctx = DistributionContext(rowc)
    ctx_ref = DistributionContext(rowc, use_kernel=False)

    def cycle(X: np.ndarray) -> Any:
        return distribute(
            rowc, X, external_wrench=WATER, method="intermediate", nu=0.5, context=ctx
        )

    def cycle_ref(X: np.ndarray) -> Any:
        return distribute(
            rowc, X, external_wrench=WATER, method="intermediate", nu=0.5, context=ctx_ref
        )

    def bm(X: np.ndarray) -> Any:
        return distribute(rowc, X, external_wrench=WATER, method="barycenter", context=ctx)

    for X in poses[:200]:  # warm-up
        cycle(X)
        cycle_ref(X)
    print("ROWC, line x ∈ [0.5, 2.5] m, y = 0.35, z = 0.59, w_e = [0, 30, 0, 0, 0, 0] N")
    med_cycle = stats("cycle: W → polygon → BM + SO corners + IS", timed(cycle, poses, 3))
    print(f"{'  (CPU time per cycle)':<52s} {cpu_per_call(cycle, poses):8.1f} µs")
    stats("barycenter only", timed(bm, poses, 3))
    med_ref = stats("same cycle, Python reference path", timed(cycle_ref, poses))
    print(f"{'speed ratio reference path / kernel cycle':<52s} {med_ref / med_cycle:8.1f} ×")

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
    med_qp = stats("proxsuite QP (qp_reference, warm, polished)", timed(qp, poses))
    print(f"{'speed ratio proxsuite QP / polygon cycle':<52s} {med_qp / med_cycle:8.1f} ×")
    ctx_r = DistributionContext(romp)
    ctx_rr = DistributionContext(romp, use_kernel=False)
    stats(
        "ROMP proxsuite QP (qp_min_norm, model I)",
        timed(lambda X: distribute(romp, X, method="qp_min_norm", context=ctx_r), rposes),
    )
    stats(
        "ROMP barycenter, model II (kernel)",
        timed(
            lambda X: distribute(romp, X, method="barycenter", model="II", context=ctx_r), rposes
        ),
    )
    med_r2 = stats(
        "ROMP intermediate (BM+SO+IS), model II (kernel)",
        timed(
            lambda X: distribute(romp, X, method="intermediate", nu=0.5, model="II", context=ctx_r),
            rposes,
        ),
    )
    stats(
        "ROMP barycenter, model II (reference path)",
        timed(
            lambda X: distribute(romp, X, method="barycenter", model="II", context=ctx_rr),
            rposes[:500],
        ),
    )
    med_r2ref = stats(
        "ROMP intermediate, model II (reference path)",
        timed(
            lambda X: distribute(
                romp, X, method="intermediate", nu=0.5, model="II", context=ctx_rr
            ),
            rposes[:100],
        ),
    )
    print(f"{'speed ratio model II intermediate ref / kernel':<52s} {med_r2ref / med_r2:8.1f} ×")

    nb = 100_000
    bposes = line(nb)
    for meth in ("barycenter", "intermediate"):
        for par in (False, True):
            distribute_batch(
                rowc, bposes[:10], external_wrench=WATER, method=meth, nu=0.5, parallel=par
            )
            t0 = time.perf_counter()
            res = distribute_batch(
                rowc, bposes, external_wrench=WATER, method=meth, nu=0.5, parallel=par
            )
            dt = time.perf_counter() - t0
            n_ok = sum(1 for s in res.status if s.value == "feasible")
            label = f"batch {meth} ({'parallel' if par else 'serial'})"
            print(f"{label:<52s} {nb / dt:10.0f} distributions/s ({n_ok}/{nb} feasible)")
    t0 = time.perf_counter()
    distribute_batch(
        rowc, bposes[:5000], external_wrench=WATER, method="intermediate", nu=0.5, use_kernel=False
    )
    dt = time.perf_counter() - t0
    print(
        f"{'batch intermediate, reference (use_kernel=False)':<52s} {5000 / dt:10.0f} "
        "distributions/s"
    )
    t0 = time.perf_counter()
    for X in bposes[:5000]:
        bm(X)
    dt = time.perf_counter() - t0
    print(
        f"{'loop of distribute(barycenter), for comparison':<52s} {5000 / dt:10.0f} distributions/s"
    )


if __name__ == "__main__":
    main()
