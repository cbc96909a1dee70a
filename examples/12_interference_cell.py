"""A ROMP cell with a pallet and a column: the pick-and-place path checked for interference,
its emergency stops compared against the column, and the interference map of the cell.

    .venv/bin/python examples/12_interference_cell.py [--out out] [--quick]

Writes under ``out/interference/``: ``cell_map.png`` (wrench-feasible, clear, feasible and
clear at the home height, obstacles hatched), ``path_clearance.png`` (the worst clearance
along the path against time, with the column's) and prints the path's minimum clearance with
its proven bound and which stop strategies end before the column.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from models.definition import robot_from_dict, robot_to_dict
from models.presets import preset
from solvers.interference import clearances, motion_clearance
from solvers.interference.maps import interference_figure, interference_map
from solvers.interference.stops import stops_before_obstacle
from solvers.trajectory import MotionState, plan_path, reference_limits, reference_path
from solvers.workspace import slice_points
from solvers.workspace.plots import save_png

OBSTACLES = [
    {"name": "pallet", "shape": "box", "centre": [0.3, 1.4, 0.3], "half_extents": [0.5, 0.4, 0.3]},
    {
        "name": "column",
        "shape": "cylinder",
        "centre": [1.15, 0.0, 1.5],
        "axis": [0, 0, 1],
        "radius": 0.12,
        "length": 3.0,
    },
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--quick", action="store_true", help="coarser map (smoke test)")
    args = ap.parse_args()
    out = Path(args.out) / "interference"
    d = robot_to_dict(preset("romp"))
    d["name"] = "romp-cell"
    d["obstacles"] = OBSTACLES
    robot = robot_from_dict(d)

    limits, duration = reference_limits("romp_pick_and_place_one_way")
    traj = plan_path(
        robot, reference_path("romp_pick_and_place_one_way"), limits, duration=duration
    )
    mc = motion_clearance(robot, traj, minimum=False)
    pair = mc.pair.label if mc.pair else "-"
    print(
        f"path A→E ({traj.duration:.1f} s): {mc.status.value}; minimum clearance "
        f"{mc.min_clearance * 1e3:.3f} mm at t = {mc.time:.2f} s ({pair}); proven bound "
        f"{mc.lower_bound * 1e3:.3f} mm ({mc.evaluations} poses)"
    )
    col = motion_clearance(robot, traj, minimum=False, obstacle="column")
    print(
        f"  against the column alone: {col.min_clearance * 1e3:.1f} mm at "
        f"t = {col.time:.2f} s ({col.pair.label if col.pair else '-'})"
    )

    ts = np.linspace(0.0, traj.duration, 301 if args.quick else 1501)
    c = clearances(robot, traj.pose(ts))
    cols = [k for k, p in enumerate(c.pairs) if p.obstacle == "column"]
    fig = Figure(figsize=(7.5, 3.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(ts, c.worst * 1e3, label="worst pair")
    ax.plot(ts, c.clearance[:, cols].min(axis=1) * 1e3, label="closest to the column")
    ax.axhline(mc.lower_bound * 1e3, color="grey", ls="--", lw=0.8, label="proven bound")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance [mm]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_title("ROMP pick-and-place A→E in a cell with a pallet and a column", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, out / "path_clearance.png")

    # the emergency stop is asked where the cables come within 20 mm of the column
    near = c.clearance[:, cols].min(axis=1)
    k = int(np.argmax(near < 0.02)) if np.any(near < 0.02) else int(np.argmin(near))
    _, v, _, _ = traj.euler_derivatives(ts[k : k + 1])
    state = MotionState(pose=traj.pose(ts[k : k + 1])[0], twist=v[0].copy())
    rows = stops_before_obstacle(
        robot,
        state,
        "column",
        strategies=("time_optimal", "shortest_feasible", ("window", 0.5), ("window", 2.0)),
        max_jerk=0.5,
        max_acceleration=0.2,
    )
    print(
        f"stops from t = {ts[k]:.2f} s (speed {np.linalg.norm(v[0, :3]):.3f} m/s, column "
        f"{near[k] * 1e3:.1f} mm away):"
    )
    for r in rows:
        name = r.strategy + (f" {r.window:g} s" if r.window else "")
        gap = r.clearance.min_clearance * 1e3 if r.clearance else float("nan")
        print(
            f"  {name:18s} {r.status:10s} {r.stop_time:.3f} s {r.stop_distance * 1e3:7.1f} mm"
            f"  column clearance {gap:8.1f} mm  ends before the column: {r.ends_before}"
        )

    n = 24 if args.quick else 60
    wmap, layers = interference_map(
        robot, slice_points(robot, "z", 1.5175, (n, n)), executor="serial"
    )
    save_png(interference_figure(robot, wmap, layers), out / "cell_map.png")
    print(
        f"map z = 1.5175 m: feasible {100 * layers.fraction('feasible'):.1f} %, clear "
        f"{100 * layers.fraction('clear'):.1f} %, feasible and clear "
        f"{100 * layers.fraction('feasible_and_clear'):.1f} %"
    )


if __name__ == "__main__":
    main()
