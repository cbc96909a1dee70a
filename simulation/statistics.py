"""The thesis' statistics of a closed-loop run (Fig. 4.17/4.19/4.23, Tab. 4.4).

Joint errors: RMS, STD and MAX ABS of e_q per motor over a window (the thesis: the second half
of the trajectory, t = 30–60 s), in degrees. Platform: error of P along z_b (mean, RMS, STD) in
mm over the same window (the thesis measures a tracker; we report the true P of the
simulation). All functions take a :class:`simulation.loop.Record`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from simulation.loop import Record

Array = npt.NDArray[np.float64]
DEG = 180.0 / np.pi


def _mask(rec: Record, window: tuple[float, float] | None) -> npt.NDArray[np.bool_]:
    if window is None:
        half = 0.5 * float(rec.times[-1])
        window = (half, float(rec.times[-1]))
    return (rec.times >= window[0] - 1e-9) & (rec.times <= window[1] + 1e-9)


def joint_statistics(rec: Record, window: tuple[float, float] | None = None) -> dict[str, Array]:
    """{"rms", "std", "max_abs", "mean"} of e_q per motor (m,) [deg] over ``window``
    (default: second half)."""
    e = rec.error[_mask(rec, window)] * DEG
    e = e[np.all(np.isfinite(e), axis=1)]
    return {
        "rms": np.sqrt(np.mean(e**2, axis=0)),
        "std": np.std(e, axis=0),
        "max_abs": np.max(np.abs(e), axis=0),
        "mean": np.mean(e, axis=0),
    }


def platform_error(
    rec: Record, axis: int = 2, window: tuple[float, float] | None = None
) -> dict[str, float]:
    """Error of P along a base axis (true − desired) over ``window`` [mm]:
    mean, rms, std, max_abs."""
    mk = _mask(rec, window)
    err = (rec.pose[mk, axis] - rec.pose_d[mk, axis]) * 1e3
    return {
        "mean": float(err.mean()),
        "rms": float(np.sqrt(np.mean(err**2))),
        "std": float(err.std()),
        "max_abs": float(np.max(np.abs(err))),
    }


def summary(rec: Record, window: tuple[float, float] | None = None) -> dict[str, Any]:
    """Compact report: joint stats (per motor, deg), platform z error (mm), mean α (SML),
    tension range, mass estimate, wall time."""
    js = joint_statistics(rec, window)
    mk = _mask(rec, window)
    alpha = rec.alpha[mk]
    return {
        "label": rec.label,
        "eq_rms_deg": js["rms"].round(3).tolist(),
        "eq_std_deg": js["std"].round(3).tolist(),
        "eq_max_abs_deg": js["max_abs"].round(3).tolist(),
        "eq_max_abs_all_deg": float(js["max_abs"].max()),
        "z_error_mm": {k: round(v, 3) for k, v in platform_error(rec, 2, window).items()},
        "alpha_mean": float(np.nanmean(alpha)) if np.any(np.isfinite(alpha)) else None,
        "tension_min": float(np.nanmin(rec.tensions[mk])),
        "tension_max": float(np.nanmax(rec.tensions[mk])),
        "mass_estimate_mean": (
            float(np.nanmean(rec.mass_estimate[mk]))
            if np.any(np.isfinite(rec.mass_estimate[mk]))
            else None
        ),
        "wall_time_s": rec.wall_time,
        "simulated_s": float(rec.times[-1]),
    }


def jet_summary(rec: Record, settle: float = 1.0) -> dict[str, Any]:
    """ROWC jet: y-displacement of P relative to the desired pose, averaged over the last
    ``settle`` s [mm]; tension range; any infeasible cycle."""
    mk = rec.times >= rec.times[-1] - settle
    dy = (rec.pose[mk, 1] - rec.pose_d[mk, 1]) * 1e3
    return {
        "label": rec.label,
        "dy_mm": float(dy.mean()),
        "dy_std_mm": float(dy.std()),
        "tension_min": float(np.nanmin(rec.tensions)),
        "tension_max": float(np.nanmax(rec.tensions)),
        "all_feasible": bool(rec.feasible.all()),
        "wall_time_s": rec.wall_time,
    }


def format_table(rows: list[list[Any]], header: list[str]) -> str:
    """A Markdown table."""

    def cell(x: Any) -> str:
        if isinstance(x, float):
            return f"{x:.2f}"
        return str(x)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


__all__ = ["format_table", "jet_summary", "joint_statistics", "platform_error", "summary"]
