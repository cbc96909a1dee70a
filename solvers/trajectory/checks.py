"""Exact kinematic extrema of piecewise constant-jerk profiles, and dense tension checks.

Kinematics (exact). On a constant-jerk segment of duration T starting at (p0, v0, a0) with jerk
j, a(τ) = a0 + j τ is linear (extremes at the segment ends), v(τ) = v0 + a0 τ + j τ²/2 is a
parabola (extreme at τ* = −a0/j when 0 < τ* < T) and p(τ) is a cubic (extremes at the roots of
v in (0, T)). ``profile_extrema`` evaluates exactly these candidates for every coordinate and
segment, so position, velocity, acceleration and jerk bounds of a ruckig profile are known to
rounding error, not to the sampling period (ruckig's own ``Trajectory.get_position_extrema``
does the same for positions).

Tensions (dense). The tension margin along a trajectory (min slack of the selected distribution
to [t_min, t_max], negative when no distribution exists) is smooth between the profile's phase
boundaries, where the acceleration has kinks. ``refine_margins`` checks, in addition to the
samples the caller already has (the control period), every phase boundary and a grid of at most
``max_step`` (0.5 ms) on each control interval whose margin is within reach of zero: an interval
[t_k, t_k+1] of length h is refined when min(margin_k, margin_k+1) < 3 · L_k · h, L_k the steepest
margin slope observed on it and its two neighbours (a local Lipschitz estimate with a safety
factor of 3), or when a margin is not finite — except where both ends are already infeasible
(the verdict is known there). The worst sample (margin, time, cable) over all checked instants
is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import Robot
from solvers.trajectory._euler import euler_to_body_rates
from solvers.trajectory._physics import distribute_batch_detailed
from solvers.trajectory.types import Array, PiecewiseJerk, Trajectory

MAX_CHECK_STEP = 5e-4  # [s] densest tension-check grid (≤ 0.5 ms)


@dataclass(frozen=True, eq=False)
class KinematicExtrema:
    """Exact extrema of a piecewise constant-jerk profile over [0, duration], per coordinate.

    position_min, position_max (d,) [m | rad]; max_velocity, max_acceleration, max_jerk (d,):
    max |v|, |a|, |j|; time_max_velocity, time_max_acceleration (d,) [s] where they occur.
    """

    position_min: Array
    position_max: Array
    max_velocity: Array
    max_acceleration: Array
    max_jerk: Array
    time_max_velocity: Array
    time_max_acceleration: Array


@dataclass(frozen=True, eq=False)
class TensionCheck:
    """Worst tension sample along a trajectory.

    feasible: every checked instant has a distribution within [t_min, t_max];
    worst_margin [N] (negative = the bounds are missed by that much at the best distribution);
    worst_time [s]; worst_cable: 0-based index of the cable that limits the worst sample (−1 if
    unknown); first_infeasible_time [s] (NaN if feasible); n_checked: instants checked.
    """

    feasible: bool
    worst_margin: float
    worst_time: float
    worst_cable: int
    first_infeasible_time: float
    n_checked: int


def _segments(profile: PiecewiseJerk, duration: float) -> tuple[Array, Array, Array, Array, Array]:
    """Per coordinate and segment: (T, p0, v0, a0, j) (d, K), T clipped to [0, duration]."""
    starts = np.asarray(profile.starts, dtype=float)
    ends = np.concatenate([starts[:, 1:], np.full((starts.shape[0], 1), duration)], axis=1)
    ends = np.minimum(np.maximum(ends, starts), duration)
    T = np.maximum(ends - np.minimum(starts, duration), 0.0)
    return (
        T,
        np.asarray(profile.p),
        np.asarray(profile.v),
        np.asarray(profile.a),
        np.asarray(profile.j),
    )


def profile_extrema(profile: PiecewiseJerk, duration: float) -> KinematicExtrema:
    """Exact position range and max |v|, |a|, |j| of ``profile`` on [0, duration] [s]."""
    T, p0, v0, a0, j = _segments(profile, duration)
    starts = np.asarray(profile.starts, dtype=float)
    live = (T > 0) | (starts <= duration)  # zero-length segments still give their start state
    # velocity: ends and the parabola's vertex
    a1 = a0 + j * T
    v1 = v0 + T * (a0 + 0.5 * j * T)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(j != 0, -a0 / j, -1.0)
    inside = (tau > 0) & (tau < T)
    tau_c = np.where(inside, tau, 0.0)
    vv = v0 + tau_c * (a0 + 0.5 * j * tau_c)
    cand_v = np.stack([np.abs(v0), np.abs(v1), np.where(inside, np.abs(vv), 0.0)])
    cand_v = np.where(live[None], cand_v, -1.0)
    cand_tv = np.stack([starts, starts + T, starts + tau_c])
    cand_a = np.where(live[None], np.stack([np.abs(a0), np.abs(a1)]), -1.0)
    cand_ta = np.stack([starts, starts + T])
    # position: ends and the roots of v in (0, T)
    disc = a0 * a0 - 2.0 * j * v0
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = np.where(j != 0, (-a0 - sq) / j, np.where(a0 != 0, -v0 / a0, -1.0))
        r2 = np.where(j != 0, (-a0 + sq) / j, -1.0)
    pos = [p0, p0 + T * (v0 + T * (0.5 * a0 + T * j / 6.0))]
    for r in (r1, r2):
        ok = (disc >= 0) & (r > 0) & (r < T)
        rc = np.where(ok, r, 0.0)
        pos.append(np.where(ok, p0 + rc * (v0 + rc * (0.5 * a0 + rc * j / 6.0)), p0))
    P = np.stack(pos)
    P_lo = np.where(live[None], P, np.inf)
    P_hi = np.where(live[None], P, -np.inf)
    d = T.shape[0]
    rows = np.arange(d)
    fv = cand_v.transpose(1, 0, 2).reshape(d, -1)
    ftv = cand_tv.transpose(1, 0, 2).reshape(d, -1)
    fa = cand_a.transpose(1, 0, 2).reshape(d, -1)
    fta = cand_ta.transpose(1, 0, 2).reshape(d, -1)
    iv = fv.argmax(axis=1)
    ia = fa.argmax(axis=1)
    jmax = np.where(T > 0, np.abs(j), 0.0).max(axis=1)
    return KinematicExtrema(
        position_min=P_lo.min(axis=(0, 2)),
        position_max=P_hi.max(axis=(0, 2)),
        max_velocity=fv[rows, iv],
        max_acceleration=fa[rows, ia],
        max_jerk=jmax,
        time_max_velocity=ftv[rows, iv],
        time_max_acceleration=fta[rows, ia],
    )


def kinematic_violations(traj: Trajectory, *, rtol: float = 1e-9) -> tuple[str, ...]:
    """Exact check of a point-to-point / stop profile against ``traj.limits`` (per coordinate
    max |v|, |a|, |j| from :func:`profile_extrema`); empty when within the limits (relative
    tolerance ``rtol``) or when the trajectory has no limits / is a path (s-profile)."""
    if traj.limits is None or traj.path is not None or not traj.ok:
        return ()
    ext = profile_extrema(traj.profile, traj.duration)
    out: list[str] = []
    for name, peak, lim in (
        ("velocity", ext.max_velocity, traj.limits.max_velocity),
        ("acceleration", ext.max_acceleration, traj.limits.max_acceleration),
        ("jerk", ext.max_jerk, traj.limits.max_jerk),
    ):
        bad = np.flatnonzero(peak > lim * (1.0 + rtol))
        out.extend(f"{name} of coordinate {k}: {peak[k]:.6g} > {lim[k]:.6g}" for k in bad)
    return tuple(out)


def phase_boundaries(traj: Trajectory) -> Array:
    """Sorted distinct times [s] in [0, duration] where some coordinate's jerk switches."""
    starts = np.asarray(traj.profile.starts, dtype=float).ravel()
    t = starts[(starts >= 0.0) & (starts <= traj.duration)]
    return np.unique(np.concatenate([t, [0.0, traj.duration]]))


def margins_at(
    robot: Robot,
    traj: Trajectory,
    times: Array,
    *,
    model: GeometricModel = "II",
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    external: npt.ArrayLike | None = None,
) -> tuple[Array, npt.NDArray[np.intp]]:
    """Tension margins (N,) [N] and limiting cables (N,) at ``times`` (N,) [s] (rigid dynamics,
    barycenter / LP max-margin distribution as in ``sample``)."""
    if times.size == 0:
        return np.zeros(0), np.zeros(0, dtype=np.intp)
    X, Xd, Xdd, Xddd = traj.euler_derivatives(times)
    twist, accel, _ = euler_to_body_rates(X, Xd, Xdd, Xddd)
    W = robot.rows_of(wrench_from_geometry(cable_geometry(robot, X, model)), axis=-2)
    b = dynamic_wrench(robot, X, twist, accel, external, mass=mass, com=com)
    _, _, marg, _, cable = distribute_batch_detailed(robot, W, b)
    return marg, cable


def _refine_times(t: Array, margins: Array, max_step: float, full: bool = False) -> Array:
    """Extra instants inside the control intervals whose margin may cross zero (module doc);
    ``full``: inside every interval."""
    if t.size < 2:
        return np.zeros(0)
    h = np.diff(t)
    dm = np.abs(np.diff(margins))
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(h > 0, dm / h, 0.0)
    slope = np.where(np.isfinite(slope), slope, np.inf)
    local = slope.copy()
    local[1:] = np.maximum(local[1:], slope[:-1])
    local[:-1] = np.maximum(local[:-1], slope[1:])
    low = np.minimum(margins[:-1], margins[1:])
    high = np.maximum(margins[:-1], margins[1:])
    # both ends already infeasible: the verdict is known, no refinement needed there
    bad = (~np.isfinite(low) | (low < 3.0 * local * h) | full) & ~(high < 0.0)
    extra: list[Array] = []
    for k in np.flatnonzero(bad & (h > max_step)):
        n = int(math.ceil(h[k] / max_step))
        extra.append(t[k] + h[k] * np.arange(1, n) / n)
    return np.concatenate(extra) if extra else np.zeros(0)


def refine_margins(
    robot: Robot,
    traj: Trajectory,
    times: Array,
    margins: Array,
    cables: npt.NDArray[np.intp] | None = None,
    *,
    model: GeometricModel = "II",
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    external: npt.ArrayLike | None = None,
    max_step: float = MAX_CHECK_STEP,
    full: bool = False,
) -> TensionCheck:
    """Worst tension sample over ``times`` (N,) with known ``margins`` (N,), every phase
    boundary, and a ≤ ``max_step`` grid where the margin may cross zero (module docstring;
    ``full``: everywhere, except between two already-infeasible samples)."""
    extra = np.concatenate([phase_boundaries(traj), _refine_times(times, margins, max_step, full)])
    extra = np.setdiff1d(np.unique(extra), times)
    m2, c2 = margins_at(robot, traj, extra, model=model, mass=mass, com=com, external=external)
    c1 = np.full(times.size, -1, dtype=np.intp) if cables is None else cables
    allt = np.concatenate([times, extra])
    allm = np.concatenate([margins, m2])
    allc = np.concatenate([c1, c2])
    order = np.argsort(allt, kind="stable")
    allt, allm, allc = allt[order], allm[order], allc[order]
    if allm.size == 0:
        return TensionCheck(True, float("nan"), float("nan"), -1, float("nan"), 0)
    score = np.where(np.isnan(allm), -np.inf, allm)
    k = int(np.argmin(score))
    bad = ~(score >= 0.0)
    first = float(allt[int(np.argmax(bad))]) if bad.any() else float("nan")
    return TensionCheck(
        bool(not bad.any()), float(score[k]), float(allt[k]), int(allc[k]), first, int(allt.size)
    )


def sample_times(duration: float, period: float) -> Array:
    """0, period, 2·period, … and the final instant ``duration`` (N,) [s]."""
    n = int(np.floor(duration / period + 1e-9))
    t: Array = np.arange(n + 1, dtype=float) * period
    if duration - t[-1] > 1e-12:
        t = np.append(t, duration)
    return t


def check_tensions(
    robot: Robot,
    traj: Trajectory,
    *,
    period: float = 0.002,
    model: GeometricModel = "II",
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    external: npt.ArrayLike | None = None,
    max_step: float = MAX_CHECK_STEP,
) -> TensionCheck:
    """Dense tension check of ``traj``: control grid of ``period`` refined as in the module
    docstring (phase boundaries + ≤ ``max_step`` grid near zero margin)."""
    t = sample_times(traj.duration, period)
    m, c = margins_at(robot, traj, t, model=model, mass=mass, com=com, external=external)
    return refine_margins(
        robot, traj, t, m, c, model=model, mass=mass, com=com, external=external, max_step=max_step
    )


__all__ = [
    "MAX_CHECK_STEP",
    "KinematicExtrema",
    "TensionCheck",
    "check_tensions",
    "kinematic_violations",
    "margins_at",
    "phase_boundaries",
    "profile_extrema",
    "refine_margins",
    "sample_times",
]
