"""Wrench-feasible workspace maps of the reference robots, written as PNG files under out/.

    .venv/bin/python examples/02_workspace_maps.py [--out out] [--quick]

ROMP (t ∈ [100, 2667] N, 366 kg, gravity only, zero orientation), like thesis Fig. 1.17 and,
after the failure of cable 1, Fig. 5.1: a horizontal slice at the home height z = 1.5175 m,
layers of a 3-D grid and a 3-D view. ROWC (t ∈ [10, 150] N, 14 kg), like Fig. 1.22: the vertical
xz slice at the reference depth y = 0.35 m, gravity only and with the water-jet wrench box
f_y ∈ [−30, 30] N.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from models.presets import preset
from solvers.workspace import compute_map, grid_points, slice_points
from solvers.workspace.plots import grid_slices_figure, save_png, slice_figure, view3d_figure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--quick", action="store_true", help="coarse grids (smoke test)")
    args = ap.parse_args()
    out = Path(args.out)
    n2, n3 = ((30, 30), (16, 16, 8)) if args.quick else ((160, 160), (50, 50, 20))

    romp = preset("romp")
    z_home = float(romp.home_pose[2])
    written = []
    for cable, tag in [(None, "intact"), (0, "without_cable1")]:
        sl = compute_map(romp, slice_points(romp, "z", z_home, n2), remove_cable=cable)
        written.append(save_png(slice_figure(romp, sl), out / f"workspace_romp_{tag}_slice.png"))
        grid = compute_map(romp, grid_points(romp, n3), remove_cable=cable)
        written.append(
            save_png(
                grid_slices_figure(romp, grid, levels=4), out / f"workspace_romp_{tag}_layers.png"
            )
        )
        written.append(save_png(view3d_figure(romp, grid), out / f"workspace_romp_{tag}_3d.png"))
        print(
            f"ROMP {tag}: slice z = {z_home} m feasible {sl.feasible_fraction:.3f} "
            f"({sl.feasible_area:.2f} m²); grid {grid.spec.shape} feasible "
            f"{grid.feasible_fraction:.4f} ({grid.feasible_volume:.2f} m³), "
            f"{grid.elapsed:.2f} s"
        )

    rowc = preset("rowc")
    y_ref = float(rowc.home_pose[1])
    jet = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    for box, tag in [(None, "gravity"), ((-jet, jet), "waterjet30N")]:
        sl = compute_map(rowc, slice_points(rowc, "y", y_ref, n2), external_wrench_box=box)
        written.append(save_png(slice_figure(rowc, sl), out / f"workspace_rowc_{tag}_slice.png"))
        print(
            f"ROWC {tag}: slice y = {y_ref} m feasible {sl.feasible_fraction:.3f} "
            f"({sl.feasible_area:.2f} m²)"
        )
    for path in written:
        print("wrote", path)


if __name__ == "__main__":
    main()
