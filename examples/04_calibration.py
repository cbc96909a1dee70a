"""Self-calibration of ROMP as in the thesis (§3.3.5, Fig. 3.2–3.7), with CasADi.

Run: .venv/bin/python examples/04_calibration.py [--out out/estimation]
Writes PNGs of the errors D_A (exit points), D_l (initial lengths) and D_X (pose positions) for
every data-model / solve-model pair of the thesis and prints the numbers next to the thesis'.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402

from solvers.estimation import (  # noqa: E402
    CalibrationReport,
    calibrate,
    ipopt_available,
    simulate_calibration_data,
    simulate_calibration_experiment,
)

CASES = [  # (data model, solve model, thesis figure, thesis numbers)
    ("M1", "M1", "Fig. 3.4", "|D_A| ≈ 45 mm, |D_l| < 1e-7 mm"),
    ("M2", "M1", "Fig. 3.5a/3.6", "|D_A| up to 900 mm, resnorm 1.52e-5"),
    ("M2", "M2", "Fig. 3.5b/3.6", "|D_A| ≤ 14 mm, resnorm 7.9e-27"),
    ("M3", "M1", "Fig. 3.7", "resnorm 1.53e-5"),
    ("M3", "M2", "Fig. 3.7", "resnorm 4.51e-6"),
    ("M3", "M3", "Fig. 3.7", "resnorm 6.26e-21"),
]


def bars(ax: Axes, values: np.ndarray, labels: list[str], title: str, unit: str) -> None:
    """Grouped bars, one group per row of ``values`` (k components)."""
    rows, k = values.shape
    width = 0.8 / k
    for c in range(k):
        ax.bar(
            np.arange(rows) + (c - (k - 1) / 2) * width,
            values[:, c],
            width,
            label="xyz"[c] if k > 1 else None,
        )
    ax.set_xticks(np.arange(rows))
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(unit)
    ax.axhline(0.0, color="k", lw=0.5)
    if k > 1:
        ax.legend(fontsize=7)


def plot_report(rep: CalibrationReport, path: Path, title: str) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(9, 9))
    m = rep.D_A.shape[0]
    bars(
        axes[0],
        rep.D_A * 1e3,
        [f"A{i + 1}" for i in range(m)],
        f"D_A = A − A* (max {rep.max_D_A * 1e3:.3g} mm)",
        "mm",
    )
    bars(
        axes[1],
        rep.D_l[:, None] * 1e3,
        [f"l0,{i + 1}" for i in range(m)],
        f"D_l = l0 − l0* (max {rep.max_D_l * 1e3:.3g} mm)",
        "mm",
    )
    n = rep.D_X.shape[0]
    bars(
        axes[2],
        rep.D_X[:, :3] * 1e3,
        [str(j + 1) for j in range(n)],
        f"D_X position (max {rep.max_D_X_position * 1e3:.3g} mm)",
        "mm",
    )
    res = rep.result
    fig.suptitle(
        f"{title}: data {rep.data_model}, solver {rep.solve_model} — "
        f"{res.status.value}, resnorm {res.cost:.2e} m², {res.iterations} it.",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default="out/estimation", help="output folder for the PNGs")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    first = None
    for data_model, solve_model, fig, thesis in CASES:
        rep = simulate_calibration_experiment(data_model, solve_model, seed=args.seed)
        first = first or rep
        r = rep.result
        name = out / f"calibration_{data_model}_data_{solve_model}_solve.png"
        plot_report(rep, name, fig)
        print(
            f"{data_model} data / {solve_model} solve ({fig}): {r.status.value:15s} "
            f"resnorm {r.cost:.2e} m², max|D_A| {rep.max_D_A * 1e3:8.3g} mm, "
            f"max|D_l| {rep.max_D_l * 1e3:8.3g} mm, "
            f"max|D_X| {rep.max_D_X_position * 1e3:8.3g} mm,"
            f" rank {r.identifiability.rank}/{len(r.identifiability.parameter_names)}, "
            f"{r.solve_time:.2f} s   [thesis: {thesis}]  -> {name}"
        )
    # the initial errors of the guesses (Fig. 3.2)
    assert first is not None
    fig2, axes = plt.subplots(2, 1, figsize=(9, 6))
    bars(
        axes[0],
        first.initial_D_A * 1e3,
        [f"A{i + 1}" for i in range(first.D_A.shape[0])],
        "D_A = A − A_0 (guess)",
        "mm",
    )
    bars(
        axes[1],
        first.initial_D_X[:, :3] * 1e3,
        [str(j + 1) for j in range(first.D_X.shape[0])],
        "D_X = X − X_0 (guess)",
        "mm",
    )
    fig2.suptitle("Fig. 3.2: errors of the initial solution", fontsize=10)
    fig2.tight_layout()
    fig2.savefig(out / "calibration_initial_errors.png", dpi=110)
    plt.close(fig2)
    # beyond the thesis: level poses with known orientation are fully identifiable
    rep = simulate_calibration_experiment("M2", "M2", seed=args.seed, known_orientations=True)
    plot_report(rep, out / "calibration_M2_known_orientations.png", "known orientations")
    print(
        f"M2/M2 with known (level) orientations: max|D_A| {rep.max_D_A * 1e3:.2e} mm, "
        f"rank {rep.result.identifiability.rank}/"
        f"{len(rep.result.identifiability.parameter_names)}"
    )
    # bounded alternative: IPOPT with A within ±0.5 m of the guess and l_0 > 0
    if ipopt_available():
        for data_model, solve_model in (("M2", "M2"), ("M2", "M1"), ("M3", "M2")):
            sim = simulate_calibration_data(data_model, seed=args.seed)
            guess = np.asarray(sim.data.exit_points_guess)
            for solver in ("lm", "ipopt"):
                r = calibrate(sim.robot, sim.data, solve_model, solver=solver)
                print(
                    f"{data_model} data / {solve_model} solve, {solver:5s}: {r.status.value:15s}"
                    f" resnorm {r.cost:.2e} m², max|D_A| "
                    f"{np.abs(r.exit_points - sim.true_exit_points).max() * 1e3:8.3g} mm, "
                    f"max|A − guess| {np.abs(r.exit_points - guess).max() * 1e3:6.0f} mm, "
                    f"{r.iterations} iterations, {r.solve_time:.2f} s"
                )


if __name__ == "__main__":
    main()
