"""Emergency stops as an optimal control problem (CasADi + IPOPT), strategy "optimal".

Problem (translation stops: the orientation is held at the current one). Time grid of N equal
intervals of h = T/N, T free; state x_k = [p_k, ṗ_k, p̈_k] (9,) at the nodes; piecewise-constant
jerk u_k (3,) on each interval, integrated exactly:

    p_k+1 = p_k + h ṗ_k + h²/2 p̈_k + h³/6 u_k,   ṗ_k+1 = ṗ_k + h p̈_k + h²/2 u_k,
    p̈_k+1 = p̈_k + h u_k;

x_0 = the current state, ṗ_N = p̈_N = 0, and no reversal: each axis keeps the sign of its
initial velocity (else of its initial acceleration; an axis at rest without acceleration stays
at rest), so the displacement d = ‖p_N − p_0‖ is the stopping distance. Constraints: per-axis
|u| ≤ max_jerk, |p̈| ≤
max_acceleration (exact: p̈ is linear between nodes), |ṗ| ≤ max_velocity at the nodes; the
frame box at the nodes and the interval midpoints; tension feasibility at every node after the
first and at every midpoint (the collocation points): the tensions t_c (m,) are decision
variables with

    W(X_c) t_c = b(X_c, p̈_c),   t_min + δ ≤ t_c ≤ t_max − δ,

W the model I or II wrench matrix (symbolic IGM of :mod:`solvers.estimation.casadi_models`,
the geometry the product uses) and b the rigid dynamic wrench of :func:`models.dynamics.
dynamic_wrench` (exactly linear in p̈ when the orientation is held and ω = 0:
b = b_0 + B p̈, b_0 and B (dof, 3) evaluated by that function), δ a safety back-off [N]
(0 first). Objective J = w_d (d/d_ref)² + w_t T/T_ref, d = ‖p_N − p_0‖, references from the warm
start (the caller's weights; "distance" adds a 0.02 time weight so that T is determined).

Warm start: the best ruckig stop (``shortest_feasible``), sampled on the grid (jerk = the
difference of the node accelerations over h, tensions from the barycenter distribution).
Verification: the solution becomes a piecewise constant-jerk profile (re-integrated from the
current state) and is checked by the product's own dense check (``estop._evaluate``: frame box
by exact extrema, tensions at the control samples, every phase boundary and a 0.5 ms grid) and
its exact kinematic extrema against the limits. A failed check is retried once with a back-off
δ of 1 % of the tension range more than the worst miss; if the check still fails, or the
verified OCP stop is not better than the ruckig warm start, the best verified stop is returned
and ``message`` says so. The report gives the optimality gap against the ruckig family and the
solve time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import Robot
from solvers.estimation.casadi_models import geometry_sym
from solvers.trajectory._physics import distribute_batch, least_norm
from solvers.trajectory.checks import kinematic_violations
from solvers.trajectory.types import (
    Array,
    Limits,
    MotionState,
    PiecewiseJerk,
    Trajectory,
    TrajectoryStatus,
)

DEFAULT_INTERVALS = 40
TIME_EPSILON = 0.02  # time weight added to the "distance" objective


@dataclass(frozen=True, eq=False)
class OptimalStopReport:
    """What the optimal-control stop did.

    solver_status: IPOPT's return status of the last solve; solve_time [s]: IPOPT wall time
    (all solves); build_time [s]: building the NLP (0 when cached); iterations; intervals N;
    backoff δ [N] of the last solve; verified: the OCP stop passed the dense check;
    used: the returned stop is the OCP's (else the best verified ruckig stop);
    ruckig_time [s], ruckig_distance [m]: the warm start (best of the ruckig family);
    ocp_time [s], ocp_distance [m]: the OCP stop (NaN without a solution);
    gap_time, gap_distance: relative improvement over the ruckig family,
    (ruckig − ocp) / ruckig (positive: the OCP stop is shorter); objective: J of the OCP.
    """

    solver_status: str
    solve_time: float
    build_time: float
    iterations: int
    intervals: int
    backoff: float
    verified: bool
    used: bool
    ruckig_time: float
    ruckig_distance: float
    ocp_time: float
    ocp_distance: float
    gap_time: float
    gap_distance: float
    objective: float


def _geometry_key(robot: Robot) -> tuple[Any, ...]:
    """What the NLP depends on (the geometry, not the load): exit and anchor points, pulleys,
    cable count and wrench rows."""
    return (
        robot.exit_points.tobytes(),
        robot.anchor_points.tobytes(),
        np.asarray(robot.pulley_radius).tobytes(),
        np.asarray(robot.pulley_axis).tobytes(),
        robot.m,
        tuple(int(r) for r in robot.wrench_rows),
    )


_SOLVERS: dict[tuple[Any, ...], tuple[Any, dict[str, Any]]] = {}
_MAX_SOLVERS = 16


def _solver(robot: Robot, model: GeometricModel, n: int) -> tuple[Any, dict[str, Any], float]:
    """nlpsol for the stop OCP of this geometry, model and grid (parameters: module doc), built
    once (cached by geometry: the load only enters the parameters); returns (solver, layout,
    build time [s], 0 when cached)."""
    key = (_geometry_key(robot), model, n)
    hit = _SOLVERS.get(key)
    if hit is not None:
        return hit[0], hit[1], 0.0
    start = time.perf_counter()
    m, dof = robot.m, robot.dof
    rows = [int(r) for r in robot.wrench_rows]
    nx = 9
    # one collocation point (SX, built once) -> mapped over the 2N points (MX)
    xs, ts_ = ca.SX.sym("x", nx), ca.SX.sym("t", m)
    phi, b0, Bv, tsc = (
        ca.SX.sym("phi", 3),
        ca.SX.sym("b0", dof),
        ca.SX.sym("B", 3 * dof),
        ca.SX.sym("ts"),
    )
    _, _, W6 = geometry_sym(robot, ca.vertcat(xs[0:3], phi), model)
    Bm = ca.reshape(Bv, dof, 3)
    bal = (W6[rows, :] @ (ts_ * tsc) - (b0 + Bm @ xs[6:9])) / tsc
    balance = ca.Function("balance", [xs, ts_, phi, b0, Bv, tsc], [bal]).map(2 * n)
    us, hs = ca.SX.sym("u", 3), ca.SX.sym("h")
    p_, v_, a_ = xs[0:3], xs[3:6], xs[6:9]
    nxt = ca.vertcat(
        p_ + hs * v_ + hs**2 / 2 * a_ + hs**3 / 6 * us, v_ + hs * a_ + hs**2 / 2 * us, a_ + hs * us
    )
    step = ca.Function("step", [xs, us, hs], [nxt]).map(n)
    nz = 1 + nx * (n + 1) + 3 * n + 2 * m * n
    z = ca.MX.sym("z", nz)
    T = z[0]
    o = 1
    X = ca.reshape(z[o : o + nx * (n + 1)], nx, n + 1)
    o += nx * (n + 1)
    U = ca.reshape(z[o : o + 3 * n], 3, n)
    o += 3 * n
    Tc = ca.reshape(z[o : o + 2 * m * n], m, 2 * n)  # [nodes 1..N | midpoints] / t_scale
    P_phi, P_b0, P_B = ca.MX.sym("phi", 3), ca.MX.sym("b0", dof), ca.MX.sym("B", 3 * dof)
    P_j, P_w, P_ts = ca.MX.sym("jmax", 3), ca.MX.sym("w", 2), ca.MX.sym("ts")
    h = T / n
    jerk = U * ca.repmat(P_j, 1, n)
    dyn = X[:, 1:] - step(X[:, :n], jerk, ca.repmat(h, 1, n))
    mids = step(X[:, :n], jerk, ca.repmat(h / 2, 1, n))
    points = ca.horzcat(X[:, 1:], mids)
    bal_g = balance(points, Tc, P_phi, P_b0, P_B, P_ts)
    dp = X[0:3, n] - X[0:3, 0]
    J = P_w[0] * ca.dot(dp, dp) + P_w[1] * T
    g = ca.vertcat(ca.vec(dyn), ca.vec(bal_g), ca.vec(mids[0:3, :]))
    p = ca.vertcat(P_phi, P_b0, P_B, P_j, P_w, P_ts)
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.max_iter": 150,
        "ipopt.tol": 1e-8,
        "ipopt.max_wall_time": 5.0,
        "ipopt.constr_viol_tol": 1e-8,
        "error_on_fail": False,
        "expand": True,
    }
    solver = ca.nlpsol("stop_ocp", "ipopt", {"x": z, "p": p, "f": J, "g": g}, opts)
    layout = {
        "n": n,
        "m": m,
        "dof": dof,
        "nz": nz,
        "n_dyn": nx * n,
        "n_bal": 2 * dof * n,
        "n_pos": 3 * n,
        "u0": 1 + nx * (n + 1),
        "tn0": 1 + nx * (n + 1) + 3 * n,
    }
    if len(_SOLVERS) >= _MAX_SOLVERS:
        _SOLVERS.pop(next(iter(_SOLVERS)))
    _SOLVERS[key] = (solver, layout)
    return solver, layout, time.perf_counter() - start


def _linear_wrench(robot: Robot, pose: Array, mass: float | None) -> tuple[Array, Array]:
    """b = b_0 + B p̈ at the held orientation (dof,), (dof, 3) [N, N·m; kg, kg·m]."""
    b0 = dynamic_wrench(robot, pose, mass=mass)
    B = np.stack(
        [dynamic_wrench(robot, pose, accel=np.eye(6)[k], mass=mass) - b0 for k in range(3)], axis=1
    )
    return np.asarray(b0, dtype=float), B


def profile_from_jerks(state: MotionState, h: float, jerks: Array) -> PiecewiseJerk:
    """Piecewise constant-jerk profile (6 coordinates, N + 1 segments) from the current state
    and the jerks (N, 3) [m/s³] on intervals of h [s]; the orientation is held and the last
    (hold) segment sits at the final position with zero rate."""
    n = jerks.shape[0]
    p = np.zeros((6, n + 1))
    v = np.zeros((6, n + 1))
    a = np.zeros((6, n + 1))
    j = np.zeros((6, n + 1))
    p[3:, :] = state.pose[3:, None]
    x = np.r_[state.pose[:3], state.twist[:3], state.acceleration[:3]].astype(float)
    for k in range(n):
        p[:3, k], v[:3, k], a[:3, k], j[:3, k] = x[0:3], x[3:6], x[6:9], jerks[k]
        u = jerks[k]
        x = np.r_[
            x[0:3] + h * x[3:6] + h * h / 2 * x[6:9] + h**3 / 6 * u,
            x[3:6] + h * x[6:9] + h * h / 2 * u,
            x[6:9] + h * u,
        ]
    p[:3, n] = x[0:3]
    starts = np.broadcast_to(np.arange(n + 1) * h, (6, n + 1)).copy()
    return PiecewiseJerk(starts, p, v, a, j)


def solve_stop_ocp(
    robot: Robot,
    state: MotionState,
    warm: Trajectory,
    *,
    max_jerk: float,
    max_acceleration: float,
    max_velocity: float | None,
    model: GeometricModel,
    mass: float | None,
    weights: tuple[float, float],
    intervals: int = DEFAULT_INTERVALS,
    backoff: float = 0.0,
) -> tuple[Trajectory | None, dict[str, Any]]:
    """One OCP solve warm-started from ``warm``; returns (trajectory or None, info) with info
    keys status, solve_time, build_time, iterations, objective."""
    n = int(intervals)
    solver, lay, build = _solver(robot, model, n)
    T0 = float(warm.duration)
    h0 = T0 / n
    tk = np.arange(n + 1) * h0
    Xw, Vw, Aw, _ = warm.profile.evaluate(tk)
    jw = np.diff(Aw[:, :3], axis=0) / h0
    mids = (np.arange(n) + 0.5) * h0
    Xm, _, Am, _ = warm.profile.evaluate(mids)
    pose0 = state.pose.astype(float)
    b0, B = _linear_wrench(robot, pose0, mass)
    ts = float(np.max(robot.t_max))

    def tensions_at(P: Array, A: Array) -> Array:
        poses = np.c_[P[:, :3], np.broadcast_to(pose0[3:], (P.shape[0], 3))]
        W = robot.rows_of(wrench_from_geometry(cable_geometry(robot, poses, model)), axis=-2)
        b = b0[None] + A[:, :3] @ B.T
        t, status, _, _ = distribute_batch(robot, W, b)
        t = np.where(np.isfinite(t), t, least_norm(W, b))
        return np.clip(t, robot.t_min, robot.t_max)

    t_nodes = tensions_at(Xw[1:], Aw[1:])
    t_mids = tensions_at(Xm, Am)
    z0 = np.concatenate(
        [
            [T0],
            np.c_[Xw[:, :3], Vw[:, :3], Aw[:, :3]].ravel(),
            (jw / max_jerk).ravel(),
            t_nodes.ravel() / ts,
            t_mids.ravel() / ts,
        ]
    )
    # z layout: T, X (9 per node), U (3 per interval), tensions (m per point: nodes 1..N, mids)
    lbx = np.full(lay["nz"], -np.inf)
    ubx = np.full(lay["nz"], np.inf)
    lbx[0], ubx[0] = 1e-3 * T0, 4.0 * T0
    xs = slice(1, 1 + 9 * (n + 1))
    Xl = np.full((n + 1, 9), -np.inf)
    Xu = np.full((n + 1, 9), np.inf)
    box = robot.frame_box
    if np.all(box[1] > box[0]):
        Xl[:, 0:3], Xu[:, 0:3] = box[0], box[1]
    vmax = math.inf if max_velocity is None else float(max_velocity)
    Xl[:, 3:6], Xu[:, 3:6] = -vmax, vmax
    Xl[:, 6:9], Xu[:, 6:9] = -max_acceleration, max_acceleration
    x0 = np.r_[state.pose[:3], state.twist[:3], state.acceleration[:3]]
    # no reversal: every axis moves one way (that of its initial velocity, else acceleration);
    # an axis at rest with no acceleration stays at rest (module doc)
    for i in range(3):
        sgn = np.sign(x0[3 + i]) if x0[3 + i] != 0 else np.sign(x0[6 + i])
        if sgn > 0:
            Xl[:, 3 + i] = 0.0
        elif sgn < 0:
            Xu[:, 3 + i] = 0.0
        else:
            Xl[:, 3 + i] = Xu[:, 3 + i] = Xl[:, 6 + i] = Xu[:, 6 + i] = 0.0
    Xl[0], Xu[0] = x0, x0
    Xl[n, 3:], Xu[n, 3:] = 0.0, 0.0
    lbx[xs], ubx[xs] = Xl.ravel(), Xu.ravel()
    us = slice(lay["u0"], lay["tn0"])
    lbx[us], ubx[us] = -1.0, 1.0
    lo = (robot.t_min + backoff) / ts
    hi = (robot.t_max - backoff) / ts
    ten = slice(lay["tn0"], lay["nz"])
    lbx[ten] = np.tile(lo, 2 * n)
    ubx[ten] = np.tile(hi, 2 * n)
    z0 = np.clip(z0, lbx, ubx)
    ng = lay["n_dyn"] + lay["n_bal"] + lay["n_pos"]
    lbg = np.zeros(ng)
    ubg = np.zeros(ng)
    pos = slice(lay["n_dyn"] + lay["n_bal"], ng)
    if np.all(box[1] > box[0]):
        lbg[pos] = np.tile(box[0], n)
        ubg[pos] = np.tile(box[1], n)
    else:
        lbg[pos], ubg[pos] = -np.inf, np.inf
    d_ref = max(float(np.linalg.norm(Xw[-1, :3] - Xw[0, :3])), 1e-6)
    wd, wt = weights
    par = np.concatenate(
        [pose0[3:], b0, B.ravel(order="F"), np.full(3, max_jerk), [wd / d_ref**2, wt / T0], [ts]]
    )
    t_solve = time.perf_counter()
    sol = solver(x0=z0, p=par, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    elapsed = time.perf_counter() - t_solve
    stats = solver.stats()
    info = {
        "status": str(stats.get("return_status", "")),
        "solve_time": elapsed,
        "build_time": build,
        "iterations": int(stats.get("iter_count", 0)),
        "objective": float(sol["f"]),
    }
    if not bool(stats.get("success", False)):
        return None, info
    z = np.asarray(sol["x"], dtype=float).ravel()
    T = float(z[0])
    jerks = np.clip(z[us].reshape(n, 3) * max_jerk, -max_jerk, max_jerk)
    prof = profile_from_jerks(state, T / n, jerks)
    vlim = _BIG if max_velocity is None else max_velocity
    limits = Limits.of(
        [vlim] * 3 + [_BIG] * 3, [max_acceleration] * 3 + [_BIG] * 3, [max_jerk] * 3 + [_BIG] * 3
    )
    return Trajectory(
        TrajectoryStatus.OK, "stop", T, prof, limits, message="optimal-control stop"
    ), info


_BIG = 1e9


def kinematic_ok(traj: Trajectory) -> tuple[str, ...]:
    """Kinematic limit violations of an OCP stop (exact extrema), relative tolerance 1e-6."""
    return kinematic_violations(traj, rtol=1e-6)


__all__ = [
    "DEFAULT_INTERVALS",
    "TIME_EPSILON",
    "OptimalStopReport",
    "profile_from_jerks",
    "solve_stop_ocp",
]
