"""Benchmarks of solvers.interference: per-pose clearance cost, and the clearance layer's cost
against the wrench-feasible map on the same grid.

Run: .venv/bin/python bench/bench_interference.py
Prints, for ROMP (model II) and ROWC (model I) with 0, 5 and 50 obstacles (random boxes,
cylinders, spheres and 12-point meshes in the frame, seeded): the pairs checked and the cost
per pose of a batch of 2000 poses [µs]; then the wrench-feasible map of a 20³ grid and the
clearance of the same poses (ratio: clearance / feasibility; aim ≤ 1.5).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from models.collision import ConvexShape, Obstacle, box_vertices, hull_vertices
from models.presets import preset
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix
from solvers.interference import clearances, pair_table, warmup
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


def per_pose(robot: Robot, n_poses: int = 2000, repeat: int = 3) -> float:
    rng = np.random.default_rng(1)
    lo, hi = robot.frame_box
    X = np.zeros((n_poses, 6))
    X[:, :3] = robot.home_pose[:3] + (rng.uniform(-0.1, 0.1, (n_poses, 3)) * (hi - lo))
    X[:, 3:] = rng.uniform(-0.05, 0.05, (n_poses, 3))
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        clearances(robot, X)
        best = min(best, time.perf_counter() - t0)
    return best / n_poses


def main() -> None:
    warmup()
    print("per-pose clearance cost (batch of 2000 poses, best of 3)")
    for name in ("romp", "rowc"):
        base = preset(name)
        for n in (0, 5, 50):
            robot = replace(base, obstacles=obstacles(base, n))
            print(
                f"  {name} ({robot.own_model}) {n:3d} obstacles: {len(pair_table(robot)):4d} "
                f"pairs, {per_pose(robot) * 1e6:8.1f} µs/pose"
            )
    print(
        "clearance layer (verdict: exact below the margin) vs wrench-feasible map, 20x20x20 "
        "grid, serial"
    )
    for name in ("romp", "rowc"):
        robot = replace(preset(name), obstacles=obstacles(preset(name), 5))
        spec = grid_points(robot, shape=(20, 20, 20))
        compute_map(robot, spec, executor="serial", model=robot.own_model)  # warm
        t0 = time.perf_counter()
        wmap = compute_map(robot, spec, executor="serial", model=robot.own_model)
        t_map = time.perf_counter() - t0
        X = np.zeros((wmap.points.shape[0], 6))
        X[:, :3] = wmap.points
        t0 = time.perf_counter()
        c = clearances(robot, X, exact_below=0.0)  # the verdict only (margin 0)
        t_clear = time.perf_counter() - t0
        both = wmap.feasible & ~c.interference
        print(
            f"  {name}: feasible map {t_map:.3f} s, clearance {t_clear:.3f} s, ratio "
            f"{t_clear / t_map:.2f}; feasible {int(wmap.feasible.sum())}, clear "
            f"{int((~c.interference).sum())}, feasible and clear {int(both.sum())} of "
            f"{X.shape[0]}"
        )


if __name__ == "__main__":
    main()
