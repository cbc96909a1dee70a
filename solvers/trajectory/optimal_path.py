"""Fastest tension-feasible motion along a path: time-optimal path following (CasADi/IPOPT).

The planner option beside ruckig's jerk-limited time scaling (``plan_path``). On a grid
0 = s_0 < … < s_K = L of the path (nodes on every chunk boundary, where the platform stops:
corners and curvature jumps, ``Path.chunks``), the unknowns are β_k = ṡ² ≥ 0 at the nodes, the
constant path acceleration α_k = s̈ on each interval (β_k+1 − β_k = 2 α_k Δs_k: s(t) is then
exactly piecewise quadratic) and the tensions at both ends of every interval. Along a fixed
path the cable wrench is exactly affine in (s̈, ṡ²) at each s (v = X' ṡ, v̇ = X' s̈ + X'' ṡ²,
the Coriolis terms quadratic in ṡ; Euler rates through the body-rate map of ``sample``):

    b(s, s̈, ṡ²) = b_g(s) + c_1(s) s̈ + c_2(s) ṡ²,

with b_g, c_1, c_2 (dof,) evaluated by :func:`models.dynamics.dynamic_wrench`. Constraints at
both ends of every interval: W(X(s)) t = b, t_min + δ ≤ t ≤ t_max − δ (W the model I/II wrench
matrix at the path's pose); per coordinate |X' ṡ| ≤ max_velocity, |X' s̈ + X'' ṡ²| ≤
max_acceleration; β = 0 at the chunk boundaries. The objective, the traversal time
Σ 2 Δs_k / (√β_k + √β_k+1), is convex in β (Verscheure et al. 2009) and the constraints are
linear: IPOPT finds the global optimum of the discretised problem. Acceleration level: the
path acceleration jumps at the nodes (no jerk limit), unlike ruckig's jerk-limited plans.

The result is a :class:`~solvers.trajectory.types.Trajectory` (kind "path", a 1-D profile on s
with constant s̈ per interval) and is verified like every path by :func:`sample`'s dense check;
``report.verified`` says whether it passed (on failure it is re-solved once with δ = the worst
miss + 1 % of the tension range).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import Robot
from solvers.trajectory._euler import euler_to_body_rates
from solvers.trajectory.point_to_point import failed_trajectory
from solvers.trajectory.sampling import sample
from solvers.trajectory.types import (
    Array,
    FeasibilityStatus,
    Limits,
    PiecewiseJerk,
    Trajectory,
    TrajectoryStatus,
)

if TYPE_CHECKING:  # path.py dispatches here: a runtime import would be a cycle
    from solvers.trajectory.path import Path


@dataclass(frozen=True, eq=False)
class PathTimingReport:
    """solver_status (IPOPT); solve_time [s] (all solves); nodes K + 1; duration [s];
    backoff δ [N] of the last solve; verified: the dense check of ``sample`` passed;
    min_margin [N] of that check."""

    solver_status: str
    solve_time: float
    nodes: int
    duration: float
    backoff: float
    verified: bool
    min_margin: float


def _grid(path: Path, per_metre: float, min_per_chunk: int) -> tuple[Array, npt.NDArray[np.bool_]]:
    """Nodes s (K+1,) [m] with every chunk boundary, and a stop flag per node (K+1,)."""
    pieces, stops = [], []
    offsets = np.asarray(path.offsets, dtype=float)
    for i, j in path.chunks(True):
        a, b = float(offsets[i]), float(offsets[j])
        n = max(min_per_chunk, int(math.ceil((b - a) * per_metre)))
        pieces.append(np.linspace(a, b, n + 1)[:-1])
        stops.append(a)
    s: Array = np.concatenate([*pieces, [path.length]]).astype(float)
    stop = np.isin(s, np.array([*stops, path.length]))
    return s, stop


def _affine_wrench(
    robot: Robot, path: Path, s: Array, mass: float | None
) -> tuple[Array, Array, Array, Array, Array, Array]:
    """(X, X', X'' (N, 6); b_g, c_1, c_2 (N, dof)) at path positions s (N,)."""
    X, X1, X2, _ = path.evaluate(s)
    zero, one = np.zeros_like(s), np.ones_like(s)

    def wrench(sd: Array, sdd: Array) -> Array:
        P, Pd, Pdd, Pddd = path.kinematics(s, sd, sdd, zero)
        tw, ac, _ = euler_to_body_rates(P, Pd, Pdd, Pddd)
        return np.asarray(dynamic_wrench(robot, P, tw, ac, mass=mass), dtype=float)

    bg = wrench(zero, zero)
    return X, X1, X2, bg, wrench(zero, one) - bg, wrench(one, zero) - bg


def plan_path_time_optimal(
    robot: Robot,
    path: Path,
    limits: Limits,
    *,
    model: GeometricModel = "II",
    mass: float | None = None,
    nodes_per_metre: float = 40.0,
    min_nodes_per_chunk: int = 12,
) -> tuple[Trajectory, PathTimingReport]:
    """Time-optimal, tension-feasible traversal of ``path`` (module doc): the trajectory
    (kind "path") and its report. ``limits``: per-coordinate max_velocity and
    max_acceleration (max_jerk is not used: acceleration level)."""
    if not all(
        hasattr(path, a) for a in ("chunks", "offsets", "evaluate", "kinematics", "length", "start")
    ):
        raise InvalidInputError("expected a Path", field="path")
    if not (math.isfinite(nodes_per_metre) and 1.0 <= nodes_per_metre <= 1000.0):
        raise InvalidInputError("must be in [1, 1000]", field="nodes_per_metre")
    s, stop = _grid(path, nodes_per_metre, int(min_nodes_per_chunk))
    K = s.size - 1
    ds = np.diff(s)
    X, X1, X2, bg, c1, c2 = _affine_wrench(robot, path, s, mass)
    W = robot.rows_of(wrench_from_geometry(cable_geometry(robot, X, model)), axis=-2)
    m, dof = robot.m, robot.dof
    ts = float(np.max(robot.t_max))
    vmax, amax = np.asarray(limits.max_velocity), np.asarray(limits.max_acceleration)
    moving = np.abs(X1) > 1e-9
    bmax = np.min(np.where(moving, (vmax / np.where(moving, np.abs(X1), 1.0)) ** 2, np.inf), axis=1)
    beta = ca.SX.sym("beta", K + 1)
    alpha = ca.SX.sym("alpha", K)
    T0 = ca.SX.sym("t0", m, K)  # tensions at the start of each interval / ts
    T1 = ca.SX.sym("t1", m, K)  # ... at its end
    g, lbg, ubg = [], [], []
    for k in range(K):
        g.append(beta[k + 1] - beta[k] - 2 * ds[k] * alpha[k])
        lbg.append(np.zeros(1))
        ubg.append(np.zeros(1))
        for node, tt in ((k, T0[:, k]), (k + 1, T1[:, k])):
            wb = ca.DM(bg[node]) + ca.DM(c1[node]) * alpha[k] + ca.DM(c2[node]) * beta[node]
            g.append((ca.DM(W[node]) @ (tt * ts) - wb) / ts)
            lbg.append(np.zeros(dof))
            ubg.append(np.zeros(dof))
            acc = ca.DM(X1[node]) * alpha[k] + ca.DM(X2[node]) * beta[node]
            g.append(acc)
            lbg.append(-amax)
            ubg.append(amax)
    eps = 1e-9
    J = ca.sum1(ca.DM(2 * ds) / (ca.sqrt(beta[:-1] + eps) + ca.sqrt(beta[1:] + eps)))
    z = ca.vertcat(beta, alpha, ca.vec(T0), ca.vec(T1))
    solver = ca.nlpsol(
        "path_topp",
        "ipopt",
        {"x": z, "f": J, "g": ca.vertcat(*g)},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 500,
            "ipopt.tol": 1e-9,
            "error_on_fail": False,
        },
    )
    lbg_a, ubg_a = np.concatenate(lbg), np.concatenate(ubg)
    # warm start: a slow uniform traversal (β small, tensions at mid-range)
    total, backoff, status = 0.0, 0.0, ""
    traj: Trajectory | None = None
    margin, verified = -math.inf, False
    for _ in range(2):
        lbx = np.concatenate(
            [np.zeros(K + 1), np.full(K, -np.inf), np.tile((robot.t_min + backoff) / ts, 2 * K)]
        )
        ubx = np.concatenate(
            [
                np.where(stop, 0.0, bmax),
                np.full(K, np.inf),
                np.tile((robot.t_max - backoff) / ts, 2 * K),
            ]
        )
        x0 = np.concatenate(
            [
                np.where(stop, 0.0, np.minimum(1e-4, bmax)),
                np.zeros(K),
                np.full(2 * K * m, 0.5 * (lbx[-1] + ubx[-1])),
            ]
        )
        start = time.perf_counter()
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg_a, ubg=ubg_a)
        total += time.perf_counter() - start
        stats: dict[str, Any] = solver.stats()
        status = str(stats.get("return_status", ""))
        if not bool(stats.get("success", False)):
            break
        zs = np.asarray(sol["x"], dtype=float).ravel()
        traj = _trajectory(path, s, np.maximum(zs[: K + 1], 0.0), limits)
        sp = sample(robot, traj, period=0.002, model=model, mass=mass)
        margin = float(sp.min_margin)
        verified = sp.feasibility is FeasibilityStatus.FEASIBLE
        if verified:
            break
        backoff = max(0.0, -margin) + 0.01 * float(np.min(robot.t_max - robot.t_min))
    if traj is None:
        traj = failed_trajectory(TrajectoryStatus.ERROR, "path", path.start, limits)
    return traj, PathTimingReport(
        status, total, K + 1, float(traj.duration), backoff, verified, margin
    )


def _trajectory(path: Path, s: Array, beta: Array, limits: Limits) -> Trajectory:
    """Piecewise constant-s̈ profile on s through (s_k, √β_k) (module doc)."""
    sd = np.sqrt(beta)
    ds = np.diff(s)
    dt = 2 * ds / np.maximum(sd[:-1] + sd[1:], 1e-300)
    acc = (beta[1:] - beta[:-1]) / (2 * ds)
    starts = np.concatenate([[0.0], np.cumsum(dt)])
    prof = PiecewiseJerk(
        starts[None, :],
        s[None, :],
        np.r_[sd[:-1], 0.0][None, :],
        np.r_[acc, 0.0][None, :],
        np.zeros((1, s.size)),
    )
    return Trajectory(
        TrajectoryStatus.OK,
        "path",
        float(starts[-1]),
        prof,
        limits,
        path=path,
        message="time-optimal path following (tension-feasible)",
    )


__all__ = ["PathTimingReport", "plan_path_time_optimal"]
