"""Jerk-limited trajectories and emergency stops (thesis §1.4, ch. 5).

Run: `.venv/bin/python examples/03_trajectories.py` — writes PNGs under out/:
    out/trajectory_romp_path.png        ROMP pick-and-place path (3-D, top and side views)
    out/trajectory_romp_profiles.png    speed, acceleration, jerk along the path (500 Hz)
    out/trajectory_romp_tensions.png    cable tensions (366 kg and 615 kg, model II) + margin
    out/trajectory_estop.png            immediate vs 500 ms soft stop: travel and tensions
and prints the reference-case numbers.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.presets import preset  # noqa: E402
from solvers.trajectory import (  # noqa: E402
    MotionState,
    plan_emergency_stop,
    plan_path,
    reference_limits,
    reference_path,
    romp_points,
    sample,
)

OUT = Path(__file__).resolve().parents[1] / "out"


def main() -> None:
    OUT.mkdir(exist_ok=True)
    romp = preset("romp")
    path = reference_path("romp_pick_and_place")
    lim, T = reference_limits("romp_pick_and_place")
    traj = plan_path(romp, path, lim, duration=T)
    s366 = sample(romp, traj, model="II", mass=366.0)
    s615 = sample(romp, traj, model="II", mass=615.0)
    print(f"ROMP path: {path.length:.3f} m, {traj.duration:.1f} s, {s366.n} samples; "
          f"min margin 366 kg {s366.min_margin:.1f} N, 615 kg {s615.min_margin:.1f} N "
          f"({s366.feasibility.value}, {s615.feasibility.value})")

    pts = romp_points()
    fig = plt.figure(figsize=(13, 4.2))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    p = s366.pose[:, :3]
    ax.plot(p[:, 0], p[:, 1], p[:, 2], "b-")
    ax.scatter(*romp.exit_points.T, c="orange", marker="^", label="exit points A_i")
    for k, v in pts.items():
        ax.text(v[0], v[1], v[2], k)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("ROMP pick-and-place path")
    ax2 = fig.add_subplot(1, 3, 2)
    ax2.plot(p[:, 0], p[:, 1], "b-")
    ax2.plot(*romp.exit_points[:, :2].T, "^", color="orange")
    ax2.set_aspect("equal")
    ax2.set_title("top view")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax3 = fig.add_subplot(1, 3, 3)
    ax3.plot(p[:, 1], p[:, 2], "b-")
    for k, v in pts.items():
        ax3.annotate(k, (v[1], v[2]))
    ax3.set_title("side view (y-z)")
    ax3.set_xlabel("y [m]")
    ax3.set_ylabel("z [m]")
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_romp_path.png", dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    t = s366.time
    labels = ("x", "y", "z")
    for k in range(3):
        axs[0].plot(t, s366.pose[:, k], label=labels[k])
        axs[1].plot(t, s366.twist[:, k], label=labels[k])
        axs[2].plot(t, s366.acceleration[:, k], label=labels[k])
        axs[3].plot(t, s366.jerk[:, k], label=labels[k])
    for a, name in zip(axs, ("position [m]", "velocity [m/s]", "acceleration [m/s²]",
                             "jerk [m/s³]")):
        a.set_ylabel(name)
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel("time [s]")
    axs[0].set_title("ROMP pick-and-place: jerk-limited time scaling (ruckig on s), 500 Hz")
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_romp_profiles.png", dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for a, s, mass in ((axs[0], s366, 366), (axs[1], s615, 615)):
        a.plot(t, s.tensions)
        a.axhline(romp.t_min[0], color="k", ls="--", lw=0.8)
        a.axhline(romp.t_max[0], color="k", ls="--", lw=0.8)
        a.set_ylabel("tension [N]")
        a.set_title(f"{mass} kg, model II, barycenter of the feasible polygon")
    axs[2].plot(t, s366.margins, label="366 kg")
    axs[2].plot(t, s615.margins, label="615 kg")
    axs[2].set_ylabel("margin [N]")
    axs[2].legend()
    axs[2].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_romp_tensions.png", dpi=110)
    plt.close(fig)

    r266 = romp.with_platform(romp.platform.with_mass(266.0))
    state = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    opt = plan_emergency_stop(r266, state, "time_optimal", 10.0, 10.0, elastic=True)
    soft = plan_emergency_stop(r266, state, "window", 10.0, 10.0, 0.5, elastic=True)
    hard = plan_emergency_stop(r266, state, "immediate")
    for name, plan in (("time-optimal", opt), ("500 ms window", soft), ("immediate", hard)):
        e = plan.elastic
        assert e is not None
        print(f"{name:14s}: stop {plan.stop_time * 1e3:6.1f} ms, travel "
              f"{plan.stop_distance * 1e3:6.1f} mm, peak decel {plan.peak_deceleration:5.2f} "
              f"m/s², elastic tension peak {e.peak_increase * 100:+6.1f} % "
              f"({plan.status.value})")
    fig, axs = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, (plan, name) in enumerate(((hard, "immediate (motors locked)"),
                                        (soft, "500 ms soft stop (10 m/s³, 10 m/s²)"))):
        e = plan.elastic
        assert e is not None
        axs[0, col].plot(e.time, (e.pose[:, :3] - e.pose[0, :3]) * 1e3)
        axs[0, col].set_title(name)
        axs[0, col].set_ylabel("displacement [mm]")
        axs[0, col].legend(["x", "y", "z"])
        axs[1, col].plot(e.time, e.tensions)
        axs[1, col].set_ylabel("tension [N]")
        axs[1, col].set_xlabel("time after the stop request [s]")
        axs[1, col].set_title(f"peak +{e.peak_increase * 100:.0f} % "
                              f"(thesis: +{66 if col == 0 else 15} %)")
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_estop.png", dpi=110)
    plt.close(fig)
    print(f"wrote PNGs to {OUT}")


if __name__ == "__main__":
    main()
