"""Benchmarks of solvers.interference: per-pose clearance cost, and the clearance layer's cost
against the wrench-feasible map on the same grid.

Run: .venv/bin/python bench/bench_interference.py
Prints, for ROMP (model II) and ROWC (model I) with 0, 5 and 50 obstacles (random boxes,
cylinders, spheres and 12-point meshes in the frame, seeded): the pairs checked and the cost
per pose of a batch of 2000 poses [µs] of ``clearances`` (every pair exact, with closest
points) and of ``worst_clearance`` (the exact worst pair only, branch and bound); then the
wrench-feasible map of a 20³ grid and the clear layer of the same poses, both serial, in
alternate rounds (ratio: clear layer / feasibility; aim ≤ 1.5): the layer as maps compute it
(``far = margin``: exact below the margin) and verdict-only. Last, the per-message cost of
the control stream's optional interference check: ``distribute`` alone and ``distribute`` +
``check_pose`` at 300 poses near home, alternate rounds (median per message), against the
check's cost model (``CHECK_FIXED_US + CHECK_PER_PAIR_US × pairs``) and budget.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from models.collision import ConvexShape, Obstacle, box_vertices, hull_vertices
from models.presets import preset
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix
from solvers.interference import clearances, pair_table, warmup, worst_clearance
from solvers.interference.worst import CHECK_BUDGET_US, check_cost_us, check_pose
from solvers.tension import DistributionContext, distribute
from solvers.workspace import compute_map, grid_points


def obstacles(robot: Robot, n: int, seed: int = 5) -> tuple[Obstacle, ...]:
    """n random obstacles inside the frame box (sizes ~2 % of the frame span)."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.frame_box
    span = float(np.max(hi - lo))
    out = []
    for k in range(n):
        c = rng.uniform(lo, hi)
        kind = ("box", "cylinder", "sphere", "mesh")[k % 4]
        s = 0.02 * span
        if kind == "box":
            shape = ConvexShape(
                box_vertices(
                    c, rng.uniform(0.5, 1.0, 3) * s, euler_xyz_to_matrix(rng.uniform(-3, 3, 3))
                )
            )
        elif kind == "cylinder":
            ax = rng.normal(size=3)
            ax /= np.linalg.norm(ax)
            shape = ConvexShape(np.stack([c - s * ax, c + s * ax]), 0.0, 0.5 * s, ax)
        elif kind == "sphere":
            shape = ConvexShape(c[None, :], s)
        else:
            shape = ConvexShape(hull_vertices(c + rng.normal(size=(12, 3)) * s, "bench"))
        out.append(Obstacle(f"o{k}", kind, shape, {}))
    return tuple(out)


def bench_poses(robot: Robot, n_poses: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(1)
    lo, hi = robot.frame_box
    X = np.zeros((n_poses, 6))
    X[:, :3] = robot.home_pose[:3] + (rng.uniform(-0.1, 0.1, (n_poses, 3)) * (hi - lo))
    X[:, 3:] = rng.uniform(-0.05, 0.05, (n_poses, 3))
    return X


def per_pose(robot: Robot, n_poses: int = 2000, repeat: int = 3) -> tuple[float, float]:
    """Best of ``repeat`` [s / pose] of clearances() and of worst_clearance(), alternating."""
    X = bench_poses(robot, n_poses)
    best = [np.inf, np.inf]
    for _ in range(repeat):
        t0 = time.perf_counter()
        clearances(robot, X)
        best[0] = min(best[0], time.perf_counter() - t0)
        t0 = time.perf_counter()
        worst_clearance(robot, X)
        best[1] = min(best[1], time.perf_counter() - t0)
    return best[0] / n_poses, best[1] / n_poses


def map_ratio(name: str, rounds: int = 3) -> None:
    """The wrench-feasible map of a 20³ grid against the clear layer of the same poses, serial,
    alternate rounds; best time of each."""
    robot = replace(preset(name), obstacles=obstacles(preset(name), 5))
    spec = grid_points(robot, shape=(20, 20, 20))
    wmap = compute_map(robot, spec, executor="serial", model=robot.own_model)  # warm
    X = np.zeros((wmap.points.shape[0], 6))
    X[:, :3] = wmap.points
    runs = {
        "feasible map": lambda: compute_map(robot, spec, executor="serial", model=robot.own_model),
        "clear layer": lambda: worst_clearance(robot, X, far=0.0),
        "verdict only": lambda: worst_clearance(robot, X, far=0.0, verdict_only=True),
        "clearances()": lambda: clearances(robot, X, exact_below=0.0),
    }
    best = dict.fromkeys(runs, np.inf)
    for _ in range(rounds):
        for key, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            best[key] = min(best[key], time.perf_counter() - t0)
    layer = worst_clearance(robot, X, far=0.0)
    clear = ~layer.interference
    both = wmap.feasible & clear
    t_map = best["feasible map"]
    print(
        f"  {name}: feasible map {t_map * 1e3:.1f} ms; clear layer {best['clear layer'] * 1e3:.1f}"
        f" ms (ratio {best['clear layer'] / t_map:.2f}), verdict only "
        f"{best['verdict only'] * 1e3:.1f} ms (ratio {best['verdict only'] / t_map:.2f}), "
        f"clearances() {best['clearances()'] * 1e3:.1f} ms (ratio "
        f"{best['clearances()'] / t_map:.2f}); feasible {int(wmap.feasible.sum())}, clear "
        f"{int(clear.sum())}, feasible and clear {int(both.sum())} of {X.shape[0]}"
    )


def check_per_message(robot: Robot, n: int = 300, rounds: int = 3) -> tuple[float, float]:
    """Median [µs] per message of distribute() and of distribute() + check_pose(), best of
    ``rounds`` alternate rounds, at n poses near home."""
    X = bench_poses(robot, n)
    X[:, :3] = robot.home_pose[:3] + 0.2 * (X[:, :3] - robot.home_pose[:3])
    ctx = DistributionContext(robot)
    model = robot.own_model
    best = [np.inf, np.inf]
    for _ in range(rounds):
        for k, checked in enumerate((False, True)):
            times = []
            for x in X:
                t0 = time.perf_counter()
                distribute(robot, x, model=model, context=ctx)
                if checked:
                    check_pose(robot, x, model=model)
                times.append(time.perf_counter() - t0)
            best[k] = min(best[k], float(np.median(times)))
    return best[0] * 1e6, best[1] * 1e6


def main() -> None:
    warmup()
    print("per-pose cost (batch of 2000 poses, best of 3): clearances() | worst_clearance()")
    for name in ("romp", "rowc"):
        base = preset(name)
        for n in (0, 5, 50):
            robot = replace(base, obstacles=obstacles(base, n))
            t_all, t_worst = per_pose(robot)
            print(
                f"  {name} ({robot.own_model}) {n:3d} obstacles: {len(pair_table(robot)):4d} "
                f"pairs, {t_all * 1e6:8.1f} | {t_worst * 1e6:7.1f} µs/pose"
            )
    print(
        "clear layer (margin 0) vs wrench-feasible map, 20x20x20 grid, 5 obstacles, serial, "
        "alternate rounds, best of 3"
    )
    for name in ("romp", "rowc"):
        map_ratio(name)
    print(
        "interference check per message: distribute | distribute + check_pose [µs] (median, "
        f"best of 3 alternate rounds); cost model and budget {CHECK_BUDGET_US:.0f} µs"
    )
    for name in ("romp", "rowc"):
        base = preset(name)
        for n in (0, 5, 50):
            robot = replace(base, obstacles=obstacles(base, n))
            check_pose(robot, robot.home_pose)  # warm
            plain, checked = check_per_message(robot)
            model = check_cost_us(robot)
            print(
                f"  {name} {n:3d} obstacles ({len(pair_table(robot)):4d} pairs): {plain:7.1f} | "
                f"{checked:7.1f} µs, check {checked - plain:6.1f} µs (model {model:5.1f} µs, "
                f"{'served' if model <= CHECK_BUDGET_US else 'refused'})"
            )


if __name__ == "__main__":
    main()
