"""Time-optimal, tension-feasible path following vs the fastest uniformly scaled ruckig plan
on ROMP's pick-and-place path (one way, 366 kg, model II, 0.5 m/s).

    .venv/bin/python bench/bench_path_time_optimal.py [--out profiles.png]

ruckig: ``plan_path`` with ROMP's limits (0.5 m/s, 0.3 m/s², 1 m/s³), acceleration and jerk
scaled by one factor λ, the largest λ whose plan is tension-feasible under ``sample``'s dense
check (geometric bisection to 1 %). Time-optimal: ``plan_path(..., timing="time_optimal")``
with the same 0.5 m/s and a 10 m/s² ceiling (tensions bind first). Prints both durations and
writes a PNG of the speed and the tension margin along both motions.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    Limits,
    SampledTrajectory,
    Trajectory,
    plan_path,
    reference_path,
    sample,
)

ANGULAR = {"max_angular_velocity": 0.1, "max_angular_acceleration": 1.0, "max_angular_jerk": 10.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="path_time_optimal.png")
    args = parser.parse_args()
    robot = preset("romp")
    path = reference_path("romp_pick_and_place_one_way")

    def ruckig(lam: float) -> tuple[Trajectory, SampledTrajectory]:
        traj = plan_path(robot, path, Limits.uniform(0.5, 0.3 * lam, 1.0 * lam, **ANGULAR))
        return traj, sample(robot, traj, model="II", mass=366.0)

    lo, hi = 1.0, 1000.0
    while hi / lo > 1.01:
        mid = float(np.sqrt(lo * hi))
        if ruckig(mid)[1].feasibility is FeasibilityStatus.FEASIBLE:
            lo = mid
        else:
            hi = mid
    r_traj, r_s = ruckig(lo)
    start = time.perf_counter()
    o_traj = plan_path(
        robot,
        path,
        Limits.uniform(0.5, 10.0, 100.0, **ANGULAR),
        timing="time_optimal",
        model="II",
        mass=366.0,
    )
    elapsed = time.perf_counter() - start
    o_s = sample(robot, o_traj, model="II", mass=366.0)
    gain = 1.0 - o_traj.duration / r_traj.duration
    print(
        f"ruckig, fastest uniform scale λ = {lo:.1f}: {r_traj.duration:.3f} s, "
        f"min margin {r_s.min_margin:.1f} N"
    )
    print(
        f"time-optimal path following: {o_traj.duration:.3f} s ({100 * gain:.1f} % faster), "
        f"{o_s.feasibility.value}, min margin {o_s.min_margin:.1f} N, planned in {elapsed:.2f} s"
    )
    fig = Figure(figsize=(9, 6))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for s, name in (
        (r_s, f"ruckig λ = {lo:.0f} ({r_traj.duration:.2f} s)"),
        (o_s, f"time-optimal ({o_traj.duration:.2f} s)"),
    ):
        ax1.plot(s.time, np.linalg.norm(s.twist[:, :3], axis=1), label=name)
        ax2.plot(s.time, s.margins, label=name)
    ax1.set_ylabel("speed ‖ṗ‖ [m/s]")
    ax2.set_ylabel("tension margin [N]")
    ax2.set_xlabel("time [s]")
    ax1.legend()
    ax1.set_title("ROMP pick-and-place (one way), 366 kg, model II")
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
