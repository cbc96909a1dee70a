"""Continuity of the tension distributions along ROMP and ROWC trajectories, side by side:
barycenter, SOTDA (corners), ν-IS (ν = 0.5), the analytic centre and smooth slack.

Run: `.venv/bin/python examples/09_literature_methods.py` — writes PNGs under out/:
    out/literature_romp.png   ROMP pick-and-place: tensions, tension rate ṫ and its
                              derivative ẗ of every method (cable with the largest |ẗ|)
    out/literature_rowc.png   ROWC line: the same
and prints the table of docs/literature_methods.md (max |ṫ|, max |ẗ| over the cables and the
samples, max |ẗ| away from the trajectory's own jerk switches — where a jump of ṫ is the
method's: a change of the polygon's active corners — and the Newton iterations).

The wrench of each sample is the trajectory's cable wrench (gravity and the dynamic term,
models.dynamics.dynamic_wrench) with geometric model I; one DistributionContext per method,
so the analytic centre and smooth slack start from the previous tensions, as in a control loop.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from models.presets import preset  # noqa: E402
from solvers.tension import DistributionContext, distribute  # noqa: E402
from solvers.trajectory import plan_path, reference_limits, reference_path, sample  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "out"
Array = npt.NDArray[np.float64]
PERIOD = 0.01  # [s] sampling of the trajectory
METHODS = [
    ("barycenter", {}),
    ("sotda_corners", {}),
    ("intermediate", {"nu": 0.5}),
    ("analytic_centre", {}),
    ("smooth_slack", {}),
]
LABELS = {
    "barycenter": "barycenter",
    "sotda_corners": "SOTDA",
    "intermediate": "ν-IS 0.5",
    "analytic_centre": "analytic centre",
    "smooth_slack": "smooth slack",
}


def along(
    robot_name: str, path_name: str
) -> tuple[Array, dict[str, Array], dict[str, int], npt.NDArray[np.bool_]]:
    """(time (N,), tensions per method (N, m) [N], max Newton iterations per method, quiet
    (N − 2,): ẗ samples whose trajectory jerk is the same at the three samples involved —
    away from the trajectory's own jerk switches, a jump of ṫ there is the method's)."""
    robot = preset(robot_name)
    lim, T = reference_limits(path_name)
    traj = plan_path(robot, reference_path(path_name), lim, duration=T)
    s = sample(robot, traj, period=PERIOD, model="I", feasibility=False)
    out: dict[str, Array] = {}
    iters: dict[str, int] = {}
    for meth, kw in METHODS:
        ctx = DistributionContext(robot)
        rows, n_it = [], 0
        for i in range(s.time.size):
            d = distribute(
                robot, s.pose[i], wrench=-s.cable_wrench[i], method=meth, context=ctx, **kw
            )  # type: ignore[arg-type]
            if not d.feasible:
                raise SystemExit(f"{robot_name} {meth}: {d.status.value} at t = {s.time[i]}")
            rows.append(d.tensions)
            n_it = max(n_it, int(d.details.get("iterations", 0)))
        out[meth] = np.array(rows)
        iters[meth] = n_it
    jerk = s.jerk
    quiet = np.all(
        np.isclose(jerk[:-2], jerk[1:-1], rtol=1e-9, atol=1e-12)
        & np.isclose(jerk[1:-1], jerk[2:], rtol=1e-9, atol=1e-12),
        axis=1,
    )
    return s.time, out, iters, quiet


def rates(t: Array, T: Array) -> tuple[Array, Array]:
    """ṫ (N−1, m) [N/s] and ẗ (N−2, m) [N/s²] by finite differences."""
    dT = np.diff(T, axis=0) / np.diff(t)[:, None]
    ddT = np.diff(dT, axis=0) / np.diff(t)[1:, None]
    return dT, ddT


def figure(name: str, t: Array, runs: dict[str, Array]) -> None:
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for meth, T in runs.items():
        dT, ddT = rates(t, T)
        c = int(np.argmax(np.abs(ddT).max(axis=0)))
        ax[0].plot(t, T[:, c], label=f"{LABELS[meth]} (cable {c + 1})")
        ax[1].plot(t[1:], dT[:, c], label=LABELS[meth])
        ax[2].plot(t[2:], ddT[:, c], label=LABELS[meth])
    ax[0].set_ylabel("tension [N]")
    ax[1].set_ylabel("ṫ [N/s]")
    ax[2].set_ylabel("ẗ [N/s²]")
    ax[2].set_xlabel("time [s]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"{name}: tension, rate and its derivative (cable with the largest |ẗ|)")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / f"literature_{name}.png", dpi=110)
    plt.close(fig)


def main() -> None:
    OUT.mkdir(exist_ok=True)
    print(
        "| robot | method | max abs t' [N/s] | max abs t'' [N/s²] | max abs t'' away from "
        "the trajectory's jerk switches [N/s²] | max Newton iterations |"
    )
    print("|---|---|---|---|---|---|")
    for robot, path in (("romp", "romp_pick_and_place"), ("rowc", "rowc_line")):
        t, runs, iters, quiet = along(robot, path)
        figure(robot, t, runs)
        for meth, T in runs.items():
            dT, ddT = rates(t, T)
            it = str(iters[meth]) if meth in ("analytic_centre", "smooth_slack") else "–"
            print(
                f"| {robot} | {LABELS[meth]} | {np.abs(dT).max():.1f} | "
                f"{np.abs(ddT).max():.0f} | {np.abs(ddT[quiet]).max():.1f} | {it} |"
            )


if __name__ == "__main__":
    main()
