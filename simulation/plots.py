"""PNG figures in the style of the thesis (Fig. 4.13–4.35, 4.43–4.46, 5.4–5.7).

Every function takes :class:`simulation.loop.Record` objects (a dict label -> record for
comparisons) and a path, writes the PNG (headless Agg backend) and returns the path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simulation.loop import Record

DEG = 180.0 / np.pi


def _plt() -> Any:
    import matplotlib  # noqa: PLC0415 - optional or heavy, loaded on first use

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - optional or heavy, loaded on first use

    return plt


def _save_time_plot(
    fig: Any, ax: Any, path: str | Path, ylabel: str, title: str, **legend: Any
) -> Path:
    """Label a plot over time t [s] (grid, legend with ``legend`` options) and save it."""
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(**legend)
    return _save(fig, path)


def _save(fig: Any, path: str | Path) -> Path:
    """Save ``fig`` to ``path`` (directories created) and close it."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    _plt().close(fig)
    return p


def joint_error(
    records: dict[str, Record], path: str | Path, motor: int = 3, title: str | None = None
) -> Path:
    """e_q of one motor (default Motor 4, as Fig. 4.15/4.18/4.22) [deg] vs time."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, rec in records.items():
        ax.plot(rec.times, rec.error[:, motor] * DEG, lw=0.8, label=label)
    return _save_time_plot(
        fig,
        ax,
        path,
        f"e_q motor {motor + 1} [deg]",
        title or f"Motor {motor + 1} position error",
        fontsize=8,
    )


def all_joint_errors(rec: Record, path: str | Path, title: str | None = None) -> Path:
    """e_q of all motors (Fig. 4.13)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(rec.error.shape[1]):
        ax.plot(rec.times, rec.error[:, i] * DEG, lw=0.7, label=f"motor {i + 1}")
    return _save_time_plot(fig, ax, path, "e_q [deg]", title or rec.label, fontsize=7, ncol=4)


def joint_statistics_bars(
    stats: dict[str, dict[str, np.ndarray]],
    path: str | Path,
    title: str = "e_q over the second half",
) -> Path:
    """RMS / STD / MAX ABS per motor for several runs (Fig. 4.17/4.19/4.23)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    labels = list(stats)
    width = 0.8 / max(len(labels), 1)
    for a, key in zip(axes, ("rms", "std", "max_abs")):
        for j, label in enumerate(labels):
            v = stats[label][key]
            a.bar(np.arange(v.size) + j * width, v, width, label=label)
        a.set_ylabel(f"{key} [deg]")
        a.grid(alpha=0.3, axis="y")
    axes[-1].set_xticks(np.arange(8) + 0.4 - width / 2, [f"M{i + 1}" for i in range(8)])
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title(title)
    return _save(fig, path)


def platform_axis_error(
    records: dict[str, Record], path: str | Path, axis: int = 2, title: str | None = None
) -> Path:
    """Error of P along a base axis [mm] (Fig. 4.27, 4.34)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    name = "xyz"[axis]
    for label, rec in records.items():
        ax.plot(rec.times, (rec.pose[:, axis] - rec.pose_d[:, axis]) * 1e3, lw=0.9, label=label)
    return _save_time_plot(
        fig, ax, path, f"e_{name} of P [mm]", title or f"Platform error along {name}_b", fontsize=8
    )


def tensions(
    rec: Record,
    path: str | Path,
    bounds: tuple[float, float] | None = None,
    title: str | None = None,
    distributed: bool = False,
) -> Path:
    """Cable tensions vs time (Fig. 4.14, 4.40, 4.44, 5.6, 5.7); dashed: the TDA's."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(rec.tensions.shape[1]):
        line = ax.plot(rec.times, rec.tensions[:, i], lw=0.8, label=f"t{i + 1}")[0]
        if distributed and rec.distribution is not None:
            ax.plot(rec.times, rec.distribution[:, i], lw=0.6, ls="--", color=line.get_color())
    if bounds is not None:
        for b in bounds:
            ax.axhline(b, color="k", ls=":", lw=0.8)
    if np.isfinite(rec.stop_time):
        ax.axvline(rec.stop_time, color="r", lw=0.8, label="emergency stop")
    return _save_time_plot(
        fig, ax, path, "t [N]", title or f"Cable tensions, {rec.label}", fontsize=7, ncol=5
    )


def controller_output(
    records: dict[str, Record], path: str | Path, motor: int = 3, title: str | None = None
) -> Path:
    """Motor torque τ_m and feedforward τ_ff of one motor (Fig. 4.16, 4.20, 4.21)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, rec in records.items():
        ax.plot(rec.times, rec.torque[:, motor], lw=0.8, label=f"{label} τ_m")
        if np.any(rec.feedforward[:, motor] != 0):
            ax.plot(rec.times, rec.feedforward[:, motor], lw=0.8, ls="--", label=f"{label} τ_ff")
    return _save_time_plot(
        fig, ax, path, f"torque motor {motor + 1} [N·m]", title or "Control input", fontsize=7
    )


def stop_comparison(records: dict[str, Record], path: str | Path, request: float = 1.0) -> Path:
    """§5.3: y travel after the stop request and the sum of tension deviations (Fig. 5.5–5.6)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, rec in records.items():
        k0 = int(np.searchsorted(rec.times, request))
        axes[0].plot(rec.times, (rec.pose[:, 1] - rec.pose[k0, 1]) * 1e3, label=label)
        nominal = rec.tensions[k0 - 50 : k0].mean(axis=0)
        axes[1].plot(
            rec.times, 100 * np.max(np.abs(rec.tensions - nominal) / nominal, axis=1), label=label
        )
    for a in axes:
        a.axvline(request, color="k", ls=":", lw=0.8)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    axes[0].set_ylabel("y − y(request) [mm]")
    axes[1].set_ylabel("max |Δt| / t_nominal [%]")
    axes[1].set_xlabel("t [s]")
    axes[0].set_title("Emergency stop at 0.4 m/s: immediate vs 500 ms deceleration")
    return _save(fig, path)


def bar_summary(values: dict[str, float], path: str | Path, ylabel: str, title: str) -> Path:
    """A labelled bar chart (Fig. 4.28, 4.35, 4.42)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(list(values), list(values.values()))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    for tick in ax.get_xticklabels():
        tick.set_rotation(30)
        tick.set_ha("right")
    return _save(fig, path)


__all__ = [
    "all_joint_errors",
    "bar_summary",
    "controller_output",
    "joint_error",
    "joint_statistics_bars",
    "platform_axis_error",
    "stop_comparison",
    "tensions",
]
