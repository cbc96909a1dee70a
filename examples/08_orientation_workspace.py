"""Orientation workspaces of ROMP, written as PNG files under out/: the largest feasible tilt at
every position (a colour map) and the total-orientation map of a tilt cone, serially or fanned
out over a Dask cluster.

    .venv/bin/python examples/08_orientation_workspace.py [--out out] [--quick]
                                                          [--dask tcp://host:8786 | --local N]

ROMP (t ∈ [100, 2667] N, 366 kg, gravity only): a horizontal slice at the home height
z = 1.5175 m and layers of a 3-D grid, with a cone of tilts up to 0.45 rad (26°) sampled on
9 rings × 11 azimuths (100 orientations per position). ``--local N`` starts a local cluster of
N worker processes; ``--dask`` uses a running scheduler (workers with this project installed).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from models.presets import preset
from solvers.workspace import DaskExecutor, cone_set, grid_points, orientation_map, slice_points
from solvers.workspace.plots import orientation_figure, save_png


@contextlib.contextmanager
def executor(args: argparse.Namespace) -> Iterator[Any]:
    if args.dask:
        yield DaskExecutor(args.dask, task_poses=32_768, retries=2)
    elif args.local:
        from distributed import Client, LocalCluster

        with (
            LocalCluster(
                n_workers=args.local, threads_per_worker=1, processes=True, dashboard_address=":0"
            ) as cluster,
            Client(cluster) as client,
        ):
            yield DaskExecutor(client=client, task_poses=32_768, retries=2)
    else:
        yield "serial"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--quick", action="store_true", help="coarse maps (smoke test)")
    ap.add_argument("--dask", default=None, help="scheduler address")
    ap.add_argument("--local", type=int, default=0, help="a local cluster of N workers")
    args = ap.parse_args()
    out = Path(args.out)
    n2, n3, rings, azimuths = (
        ((24, 30), (10, 10, 8), 3, 6) if args.quick else ((80, 160), (30, 60, 30), 9, 11)
    )
    romp = preset("romp")
    z_home = float(romp.home_pose[2])
    tilts = cone_set(0.45, rings=rings, azimuths=azimuths)
    with executor(args) as ex:
        for name, spec, kind in [
            ("slice", slice_points(romp, "z", z_home, n2), "max_tilt"),
            ("layers", grid_points(romp, n3, inset=0.1), "max_tilt"),
            ("slice", slice_points(romp, "z", z_home, n2), "total"),
        ]:
            t0 = time.perf_counter()
            omap = orientation_map(romp, spec, tilts, kind, executor=ex)
            dt = time.perf_counter() - t0
            path = save_png(
                orientation_figure(romp, omap), out / f"orientation_romp_{kind}_{name}.png"
            )
            print(
                f"{path}: {omap.n_poses} poses in {dt:.1f} s; whole cone feasible at "
                f"{omap.wmap.feasible_fraction:.1%}, upright at "
                f"{np.isfinite(omap.max_tilt).mean():.1%} of the points"
            )


if __name__ == "__main__":
    main()
