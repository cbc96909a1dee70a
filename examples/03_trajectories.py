"""Jerk-limited trajectories and emergency stops (thesis §1.4, ch. 5).

Run: `.venv/bin/python examples/03_trajectories.py` — writes PNGs under out/:
    out/trajectory_romp_path.png        ROMP pick-and-place path (3-D, top and side views)
    out/trajectory_romp_profiles.png    speed, acceleration, jerk along the path (500 Hz)
    out/trajectory_romp_tensions.png    cable tensions (366 kg and 615 kg, model II) + margin
    out/trajectory_estop.png            immediate vs 500 ms soft stop: travel and tensions
    out/trajectory_estop_fit.png        immediate stop with the 'romp_thesis_fit' stop model
and prints the reference-case numbers, the immediate-stop sensitivity table (drive stiffness,
brake engagement, dead lengths; docs/trajectory.md) and an orientation-changing path.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from models.presets import preset  # noqa: E402
from models.robot import Robot  # noqa: E402
from solvers.trajectory import (  # noqa: E402
    Arc,
    Limits,
    MotionState,
    plan_emergency_stop,
    plan_path,
    reference_limits,
    reference_path,
    romp_points,
    rotation,
    sample,
)
from solvers.trajectory import Path as TPath  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"


def main() -> None:
    OUT.mkdir(exist_ok=True)
    romp = preset("romp")
    path = reference_path("romp_pick_and_place")
    lim, T = reference_limits("romp_pick_and_place")
    traj = plan_path(romp, path, lim, duration=T)
    s366 = sample(romp, traj, model="II", mass=366.0)
    s615 = sample(romp, traj, model="II", mass=615.0)
    print(
        f"ROMP path: {path.length:.3f} m, {traj.duration:.1f} s, {s366.n} samples; "
        f"min margin 366 kg {s366.min_margin:.1f} N, 615 kg {s615.min_margin:.1f} N "
        f"({s366.feasibility.value}, {s615.feasibility.value})"
    )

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
    for i in range(3):
        axs[0].plot(t, s366.pose[:, i], label=labels[i])
        axs[1].plot(t, s366.twist[:, i], label=labels[i])
        axs[2].plot(t, s366.acceleration[:, i], label=labels[i])
        axs[3].plot(t, s366.jerk[:, i], label=labels[i])
    for a, name in zip(
        axs, ("position [m]", "velocity [m/s]", "acceleration [m/s²]", "jerk [m/s³]")
    ):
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
        print(
            f"{name:14s}: stop {plan.stop_time * 1e3:6.1f} ms, travel "
            f"{plan.stop_distance * 1e3:6.1f} mm, peak decel {plan.peak_deceleration:5.2f} "
            f"m/s², elastic tension peak {e.peak_increase * 100:+6.1f} % "
            f"({plan.status.value})"
        )
    fig, axs = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, (plan, name) in enumerate(
        ((hard, "immediate (motors locked)"), (soft, "500 ms soft stop (10 m/s³, 10 m/s²)"))
    ):
        e = plan.elastic
        assert e is not None
        axs[0, col].plot(e.time, (e.pose[:, :3] - e.pose[0, :3]) * 1e3)
        axs[0, col].set_title(name)
        axs[0, col].set_ylabel("displacement [mm]")
        axs[0, col].legend(["x", "y", "z"])
        axs[1, col].plot(e.time, e.tensions)
        axs[1, col].set_ylabel("tension [N]")
        axs[1, col].set_xlabel("time after the stop request [s]")
        axs[1, col].set_title(
            f"peak +{e.peak_increase * 100:.0f} % (thesis: +{66 if col == 0 else 15} %)"
        )
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_estop.png", dpi=110)
    plt.close(fig)

    fit = plan_emergency_stop(r266, state, "immediate", stop_model="romp_thesis_fit").elastic
    assert fit is not None
    fig, axs = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    axs[0].plot(fit.time, (fit.pose[:, :3] - fit.pose[0, :3]) * 1e3)
    axs[0].set_ylabel("displacement [mm]")
    axs[0].legend(["x", "y", "z"])
    axs[0].set_title(
        f"immediate stop, stop model 'romp_thesis_fit': travel "
        f"{fit.stop_distance * 1e3:.1f} mm (thesis ≈ 7 mm)"
    )
    axs[1].plot(fit.time, fit.tensions, lw=0.8, alpha=0.5)
    axs[1].set_prop_cycle(None)
    axs[1].plot(fit.time, fit.sensor_tensions, lw=1.6)
    axs[1].set_ylabel("tension [N]")
    axs[1].set_xlabel("time after the stop request [s]")
    axs[1].set_title(
        f"thin: true (+{fit.peak_increase * 100:.0f} %), thick: sensor τ = "
        f"{fit.sensor_time_constant * 1e3:.0f} ms "
        f"(+{fit.sensor_peak_increase * 100:.0f} %; thesis +66 %)"
    )
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_estop_fit.png", dpi=110)
    plt.close(fig)
    stop_sensitivity_table(r266, state)
    orientation_moves(romp)
    print(f"wrote PNGs to {OUT}")


def stop_sensitivity_table(robot: Robot, state: MotionState) -> None:
    """Immediate stop vs drive stiffness k_d, brake engagement (torque ramp) and dead length,
    with the 500 ms soft stop for the same elastic parameters (docs/trajectory.md table)."""
    print("\nimmediate stop sensitivity (ROMP 266 kg, 0.4 m/s along -y; torque-ramp brakes)")
    print(
        "| k_d [N/m] | brake [ms] | dead [m] | f1 [Hz] | peak | travel [mm] | stop [s] "
        "| 500 ms: peak | 500 ms: travel [mm] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows = [(kd, tb, 0.0) for kd in (float("inf"), 4e5, 1e5, 5e4) for tb in (0.0, 0.02)]
    rows += [(float("inf"), 0.0, 3.0), (1e5, 0.0, 3.0)]
    soft_cache: dict[tuple[float, float], object] = {}
    for kd, tb, dead in rows:
        hard = plan_emergency_stop(
            robot,
            state,
            "immediate",
            drive_stiffness=kd,
            brake_time=tb,
            dead_lengths=dead,
            elastic_duration=0.5,
        )
        if (kd, dead) not in soft_cache:
            soft_cache[(kd, dead)] = plan_emergency_stop(
                robot,
                state,
                "window",
                10.0,
                10.0,
                0.5,
                feasibility=False,
                elastic=True,
                drive_stiffness=kd,
                dead_lengths=dead,
            ).elastic
        e, es = hard.elastic, soft_cache[(kd, dead)]
        assert e is not None
        kd_txt = "rigid" if kd == float("inf") else f"{kd:.0e}"
        print(
            f"| {kd_txt} | {tb * 1e3:.0f} | {dead:.0f} | {e.first_mode_frequency:.2f} | "
            f"+{e.peak_increase * 100:.0f} % | {e.stop_distance * 1e3:.1f} | "
            f"{e.stop_time:.3f} | +{es.peak_increase * 100:.1f} % | "  # type: ignore[attr-defined]
            f"{es.stop_distance * 1e3:.1f} |"
        )  # type: ignore[attr-defined]
    for name in ("neutral", "romp_thesis_fit"):
        hard = plan_emergency_stop(robot, state, "immediate", stop_model=name)
        soft = plan_emergency_stop(
            robot,
            state,
            "window",
            10.0,
            10.0,
            0.5,
            elastic=True,
            feasibility=False,
            stop_model=name,
        )
        e, es = hard.elastic, soft.elastic
        assert e is not None
        assert es is not None
        print(
            f"stop model {name!r}: immediate true peak +{e.peak_increase * 100:.0f} %, "
            f"sensor peak +{e.sensor_peak_increase * 100:.0f} %, travel "
            f"{e.stop_distance * 1e3:.1f} mm, stop {e.stop_time:.3f} s; 500 ms: true "
            f"+{es.peak_increase * 100:.1f} %, sensor +{es.sensor_peak_increase * 100:.1f} %,"
            f" travel {es.stop_distance * 1e3:.1f} mm"
        )


def orientation_moves(robot: Robot) -> None:
    """A pure rotation and an arc with an orientation change (slerp along the arc)."""
    lim = Limits.uniform(
        0.3, 0.5, 2.0, max_angular_velocity=0.2, max_angular_acceleration=0.4, max_angular_jerk=2.0
    )
    start = np.array([0.0, 0.0, 1.2, 0.0, 0.0, 0.0])
    turn = rotation(start, [0.05, -0.05, 0.4])
    arc = Arc.through(
        [0.0, 0.0, 1.2],
        [0.25, 0.25, 1.2],
        [0.5, 0.0, 1.2],
        orientation=[0.05, -0.05, 0.4],
        end_orientation=[0.0, 0.0, -0.2],
    )
    path = TPath((turn, arc))
    traj = plan_path(robot, path, lim)
    s = sample(robot, traj, feasibility=True)
    print(
        f"\nrotation (0.41 rad) then arc with -0.6 rad yaw change: {traj.duration:.2f} s, "
        f"max |Euler rate| {np.abs(s.euler_rates[:, 3:]).max():.3f} rad/s (limit 0.2), "
        f"{s.feasibility.value}, min margin {s.min_margin:.0f} N"
    )


if __name__ == "__main__":
    main()
