"""Where one ``distribute()`` call of a kernel method spends its time. Run:

    .venv/bin/python bench/profile_distribute.py [--method barycenter] [--n 5000]

cProfile over n calls (ROWC, water-jet wrench, one context), sorted by own time; the compiled
kernel shows as one entry (its numba dispatch is counted in the caller's own time).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

import numpy as np

from models.presets import preset
from solvers.tension import DistributionContext, distribute, warmup


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--method", default="barycenter")
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--top", type=int, default=20)
    args = ap.parse_args()
    warmup()
    rowc = preset("rowc")
    ctx = DistributionContext(rowc)
    water = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    poses = np.zeros((args.n, 6))
    poses[:, 0] = np.linspace(0.5, 2.5, args.n)
    poses[:, 1:3] = 0.35, 0.59
    for X in poses[:100]:
        distribute(rowc, X, external_wrench=water, method=args.method, nu=0.5, context=ctx)
    prof = cProfile.Profile()
    prof.enable()
    for X in poses:
        distribute(rowc, X, external_wrench=water, method=args.method, nu=0.5, context=ctx)
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
