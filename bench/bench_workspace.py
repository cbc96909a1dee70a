"""Benchmark: ROMP wrench-feasible workspace, gravity only, zero orientation, 50 x 50 x 20 grid.

    .venv/bin/python bench/bench_workspace.py [--lp-subset 400] [--repeat 3] [--process]

Prints seconds and poses/s of ``compute_map`` (serial, one core: BLAS threads pinned to 1) for
models I and II; next to it, alternating with it round by round, the numpy reference path
(``reference_pose_margins``: ``models.kinematics`` geometry, batched LU and the (56, N)
candidate rows, in chunks of ``DEFAULT_CHUNK`` poses, as the map ran before the compiled kernel)
with the speed-up and the largest margin difference; and the same for a per-pose LP (SciPy
HiGHS, W precomputed in one batch so the reference is not charged for geometry; and cvxpy +
Clarabel with a parametrised problem) on a random subset of the same grid, measured in the same
run; then the throughput ratio.
Target: <= 1 s for model I and >= 100x the per-pose LP throughput.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from models.kinematics import wrench_matrix  # noqa: E402
from models.presets import preset  # noqa: E402
from models.statics import gravity_wrench  # noqa: E402
from solvers.workspace import (  # noqa: E402
    DEFAULT_CHUNK,
    ProcessExecutor,
    compute_map,
    grid_points,
)
from solvers.workspace.feasibility import lp_margin, reference_pose_margins  # noqa: E402


def _reference_map(robot: object, points: np.ndarray, model: str) -> np.ndarray:
    """Margins (N,) [N] of the upright poses at ``points`` by the numpy reference path."""
    poses = np.hstack([points, np.zeros((len(points), 3))])
    out = np.empty(len(poses))
    for a in range(0, len(poses), DEFAULT_CHUNK):
        part = np.ascontiguousarray(poses[a : a + DEFAULT_CHUNK])
        out[a : a + DEFAULT_CHUNK] = reference_pose_margins(robot, part, model=model).margin  # type: ignore[arg-type]
    return out


def _cvxpy_margins(W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    import cvxpy as cp

    m = W.shape[2]
    Wp, bp = cp.Parameter((6, m)), cp.Parameter(6)
    t, s = cp.Variable(m), cp.Variable()
    prob = cp.Problem(cp.Maximize(s), [Wp @ t == bp, t >= lo + s, t <= hi - s])
    out = np.empty(len(W))
    for k in range(len(W)):
        Wp.value, bp.value = W[k], b[k]
        prob.solve(solver=cp.CLARABEL)
        out[k] = s.value if prob.status == "optimal" else np.nan
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lp-subset", type=int, default=400)
    ap.add_argument("--cvxpy-subset", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--process", action="store_true", help="also time the local process pool")
    args = ap.parse_args()

    robot = preset("romp")
    spec = grid_points(robot, (50, 50, 20))
    n = spec.n
    print(f"ROMP, gravity only, zero orientation, {spec.shape} grid = {n} poses over the frame")
    maps = {}
    best_time = {}
    times: dict[tuple[str, str], list[float]] = {}
    ref = {}
    for model in ("I", "II"):  # warm-up (the compiled kernel loads from its cache)
        compute_map(robot, spec, model=model, executor="serial")
    for _ in range(args.repeat):  # alternating rounds: the host is shared
        for model in ("I", "II"):
            t0 = time.perf_counter()
            ref[model] = _reference_map(robot, spec.points, model)
            times.setdefault((model, "ref"), []).append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            maps[model] = compute_map(robot, spec, model=model, executor="serial")
            times.setdefault((model, "map"), []).append(time.perf_counter() - t0)
    for model in ("I", "II"):
        best = min(times[(model, "map")])
        best_ref = min(times[(model, "ref")])
        best_time[model] = best
        wm = maps[model]
        diff = float(np.max(np.abs(wm.margin - ref[model])))
        rounds = ", ".join(
            f"{r / t:.2f}"
            for r, t in zip(times[(model, "ref")], times[(model, "map")], strict=True)
        )
        same = bool(np.array_equal(wm.feasible, ref[model] >= -wm.tolerance))
        print(
            f"  vectorised, model {model:2s}: {best:.3f} s  {n / best:10.0f} poses/s  "
            f"feasible {wm.feasible_fraction:.4f} ({wm.feasible_volume:.2f} m³), "
            f"LP fallbacks {wm.lp_fallbacks}"
        )
        print(
            f"    numpy reference path: {best_ref:.3f} s  {n / best_ref:10.0f} poses/s; "
            f"compiled / reference {best_ref / best:5.2f}x (best of {args.repeat} alternating "
            f"rounds; per round {rounds}); "
            f"max |margin difference| {diff:.2e} N, same feasible set: {same}"
        )
    if args.process:
        t0 = time.perf_counter()
        pm = compute_map(robot, spec, executor=ProcessExecutor())
        dt = time.perf_counter() - t0
        same = np.array_equal(pm.margin, maps["I"].margin)
        print(
            f"  process pool ({os.cpu_count()} workers), model I: {dt:.3f} s (incl. start-up), "
            f"identical map: {same}"
        )

    rng = np.random.default_rng(0)
    idx = rng.choice(n, size=min(args.lp_subset, n), replace=False)
    poses = np.hstack([spec.points[idx], np.zeros((len(idx), 3))])
    W = wrench_matrix(robot, poses)
    b = -gravity_wrench(robot, poses)
    t0 = time.perf_counter()
    lp = np.array([lp_margin(W[k], b[k], robot.t_min, robot.t_max) for k in range(len(idx))])
    lp_time = time.perf_counter() - t0
    lp_rate = len(idx) / lp_time
    err = np.max(np.abs(lp - maps["I"].margin[idx]))
    agree = np.mean((lp >= -1e-6) == maps["I"].feasible[idx])
    print(
        f"  per-pose LP (SciPy HiGHS), model I, {len(idx)} poses: {lp_time:.3f} s "
        f"{lp_rate:10.0f} poses/s; max |margin difference| {err:.2e} N, agreement {agree:.4f}"
    )
    k = min(args.cvxpy_subset, len(idx))
    t0 = time.perf_counter()
    cv = _cvxpy_margins(W[:k], b[:k], robot.t_min, robot.t_max)
    cv_time = time.perf_counter() - t0
    cv_rate = k / cv_time
    cv_err = np.nanmax(np.abs(cv - maps["I"].margin[idx[:k]]))
    print(
        f"  per-pose LP (cvxpy + Clarabel), model I, {k} poses: {cv_time:.3f} s "
        f"{cv_rate:10.0f} poses/s; max |margin difference| {cv_err:.2e} N"
    )
    best_i = n / best_time["I"]
    print(
        f"  throughput ratio vectorised / HiGHS per-pose LP: {best_i / lp_rate:8.1f}x "
        f"(target >= 100x); vs cvxpy: {best_i / cv_rate:8.1f}x"
    )


if __name__ == "__main__":
    main()
