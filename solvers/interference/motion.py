"""The minimum clearance along a motion, with a proven bound between the evaluated instants.

    mc = motion_clearance(robot, trajectory, margin=0.005)
    mc.status: CLEAR | INTERFERENCE | UNRESOLVED; mc.min_clearance [m] at mc.time [s], mc.pair;
    mc.lower_bound [m]: no instant of the motion has a smaller clearance

**The bound.** A clearance is 1-Lipschitz in the solids' points: if every point of solid a
moves by at most δ_a and every point of b by at most δ_b, the clearance changes by at most
δ_a + δ_b. On an interval [t_m − τ, t_m + τ] the pose coordinates deviate from X(t_m) by at
most, per coordinate k (ruckig profiles: piecewise constant jerk, |j_k| ≤ J_k exactly)

    dev_k = |Ẋ_k| τ + |Ẍ_k| τ²/2 + J_k τ³/6            (point-to-point motions, stops)
    dev_k = D_k (|ṡ| τ + |s̈| τ²/2 + J_s τ³/6)           (paths: D_k = max |∂X_k/∂s| on the
                                                       path, the path-limit bound)

so the position moves by δp = ‖dev_xyz‖ and the orientation by an angle δθ ≤ Σ dev_φ (each
elementary rotation of R = Rz·Ry·Rx turns by its angle's change). A platform point at distance
ρ from the platform origin moves by at most δp + δθ ρ: anchors δB_i, platform parts δP. A
model-I exit point is fixed; a model-II tangent point moves by at most
r (2/h + 1/D + r/(D l)) δB_i (h: distance of B_i from the swivel axis, D from the sheave centre,
l the free length, each taken at its lower bound over the interval). A cable segment's points,
and the point ``end_exclusion`` along it, move by at most δ_i = δB_i + δE_i + 2 e (δB_i + δE_i)/L.
Each interval's lower bound is the clearance at its midpoint minus these; intervals whose bound
could hide a clearance below the margin, or below the best found by more than ``tolerance``, are
halved until none is left (or ``max_evaluations`` poses are spent: UNRESOLVED).

INTERFERENCE is proven by an evaluated instant below the margin; CLEAR by every interval's
lower bound at or above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry
from models.robot import Robot
from solvers.interference.clearance import Clearances, Pair, check_margin, clearances
from solvers.trajectory.types import Trajectory

Array = npt.NDArray[np.float64]
#: the first pass evaluates at least this many intervals, and at most this long [s] each
INITIAL_INTERVALS = 64
MAX_INITIAL_STEP = 0.05
#: default accuracy of the minimum [m] and evaluation budget [poses]
TOLERANCE = 1e-4
MAX_EVALUATIONS = 100_000


class MotionStatus(StrEnum):
    CLEAR = "clear"  # every instant's clearance ≥ margin (proven)
    INTERFERENCE = "interference"  # some instant's clearance < margin (an evaluated pose)
    UNRESOLVED = "unresolved"  # the budget ran out before either was proven


@dataclass(frozen=True, eq=False)
class MotionClearance:
    """Minimum clearance along a motion (module doc).

    status; margin [m]; min_clearance [m] the smallest evaluated clearance, at ``time`` [s]
    and ``pose`` (6,) for ``pair``; lower_bound [m] proven bound over the whole motion;
    evaluations: poses evaluated; duration [s]."""

    status: MotionStatus
    margin: float
    min_clearance: float
    lower_bound: float
    time: float
    pose: Array
    pair: Pair | None
    evaluations: int
    duration: float

    @property
    def clear(self) -> bool:
        return self.status is MotionStatus.CLEAR


class _Motion:
    """X(t) and the per-coordinate deviation bound dev(t_m, τ) of a trajectory (module doc)."""

    def __init__(self, traj: object) -> None:

        if not isinstance(traj, Trajectory) or not traj.ok:
            raise InvalidInputError("expected a planned trajectory", field="trajectory")
        self.traj = traj
        self.duration = float(traj.duration)
        self.jerk = np.abs(traj.profile.j).max(axis=1)  # (d,) exact for ruckig profiles
        self.path = traj.path
        if self.path is not None:
            s = np.linspace(0.0, self.path.length, 4097)
            d1 = np.abs(self.path.evaluate(s)[1]).max(axis=0)
            self.d1 = d1 * (1.0 + 1e-3) + 1e-12  # the path-limit grid margin

    def poses(self, t: Array) -> Array:
        return np.asarray(self.traj.pose(t), dtype=float)

    def deviation(self, t: Array, tau: Array) -> Array:
        """(N, 6) bound on |X_k(t') − X_k(t)| for |t' − t| ≤ τ."""
        p, v, a, _ = self.traj.profile.evaluate(t)
        dev = (
            np.abs(v) * tau[:, None]
            + np.abs(a) * tau[:, None] ** 2 / 2
            + self.jerk[None, :] * tau[:, None] ** 3 / 6
        )
        if self.path is None:
            return np.asarray(dev, dtype=float)
        return np.asarray(dev[:, :1] * self.d1[None, :], dtype=float)


def _select(c: Clearances, obstacle: str | None) -> Clearances:
    """``c`` restricted to the pairs of ``obstacle`` (all pairs for None)."""
    if obstacle is None:
        return c
    keep = np.array([p.obstacle == obstacle for p in c.pairs], dtype=bool)
    return Clearances(
        pairs=tuple(p for p, k in zip(c.pairs, keep, strict=True) if k),
        clearance=c.clearance[:, keep],
        points=c.points[:, keep],
        margin=c.margin,
        model=c.model,
    )


def _cable_motion(
    robot: Robot, c: Clearances, X: Array, dev: Array, model: GeometricModel
) -> tuple[Array, Array]:
    """Per interval: δ (N, m) cable segment bound and δP (N,) platform bound [m]."""
    dp = np.linalg.norm(dev[:, :3], axis=1)
    dth = dev[:, 3:].sum(axis=1)
    rho_b = np.linalg.norm(robot.anchor_points, axis=1)  # (m,)
    dB = dp[:, None] + dth[:, None] * rho_b[None, :]
    parts = robot.collision_parts
    rho_p = max((float(np.linalg.norm(q.vertices, axis=1).max()) for q in parts), default=0.0)
    dP = dp + dth * rho_p
    geom = cable_geometry(robot, X, model)
    E = geom.exit_points
    Bw = X[:, None, :3] + geom.anchors
    L = np.linalg.norm(E - Bw, axis=2)
    dE = np.zeros_like(dB)
    r = robot.pulley_radius
    if model == "II" and np.any(r > 0):
        w = robot.pulley_axis
        d = Bw - robot.exit_points
        dw = np.einsum("nij,ij->ni", d, w)
        h = np.linalg.norm(d - dw[..., None] * w, axis=2)
        D = np.sqrt((h - r) ** 2 + dw**2)
        h_lo, D_lo = h - dB, D - dB
        ell_lo = np.sqrt(np.maximum(D_lo**2 - r**2, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            k = r * (2.0 / h_lo + 1.0 / D_lo + r / (D_lo * ell_lo))
        k = np.where((h_lo > 0) & (D_lo > r) & (ell_lo > 0), k, np.inf)
        dE = np.where(r > 0, k * dB, 0.0)
    moved = dB + dE
    L_lo = L - moved
    with np.errstate(divide="ignore", invalid="ignore"):
        trim = np.where(L_lo > 0, 2.0 * robot.end_exclusion * moved / L_lo, np.inf)
    return moved + trim, dP


def _lower_bounds(robot: Robot, c: Clearances, delta: Array, dP: Array) -> Array:
    """(N,) min over pairs of clearance − the pair's motion bound."""
    if not c.pairs:
        return np.full(delta.shape[0], np.inf)
    sub = np.zeros((delta.shape[0], len(c.pairs)))
    for k, p in enumerate(c.pairs):
        if p.kind == "cable_cable":
            sub[:, k] = delta[:, p.cables[0]] + delta[:, p.cables[1]]
        elif p.kind == "cable_platform":
            sub[:, k] = delta[:, p.cables[0]] + dP
        elif p.kind == "cable_obstacle":
            sub[:, k] = delta[:, p.cables[0]]
        else:
            sub[:, k] = dP
    with np.errstate(invalid="ignore"):
        lb = c.clearance - sub
    return np.asarray(np.nan_to_num(lb, nan=-np.inf).min(axis=1), dtype=float)


def motion_clearance(
    robot: Robot,
    trajectory: object,
    *,
    margin: float = 0.0,
    model: GeometricModel | None = None,
    tolerance: float = TOLERANCE,
    max_evaluations: int = MAX_EVALUATIONS,
    minimum: bool = True,
    obstacle: str | None = None,
) -> MotionClearance:
    """Minimum clearance along a planned trajectory (point-to-point, path or stop), with the
    proven bound of the module doc; ``model`` the cable geometry (default the robot's own).
    ``minimum=False`` refines only what the verdict needs (the minimum is then an upper
    bound, not within ``tolerance``); ``obstacle`` restricts the pairs to that obstacle's."""
    margin = check_margin(margin)
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise InvalidInputError("must be finite and > 0", field="tolerance")
    mdl: GeometricModel = robot.own_model if model is None else model
    if obstacle is not None and obstacle not in {o.name for o in robot.obstacles}:
        raise InvalidInputError(f"no obstacle named '{obstacle}'", field="obstacle")
    mo = _Motion(trajectory)
    T = mo.duration
    n0 = max(INITIAL_INTERVALS, math.ceil(T / MAX_INITIAL_STEP)) if T > 0 else 1
    edges = np.linspace(0.0, T, n0 + 1)
    lo, hi = edges[:-1], edges[1:]
    # the end points themselves (exact instants), then the midpoints with their bounds
    ends = _select(
        clearances(robot, mo.poses(np.array([0.0, T])), margin=margin, model=mdl), obstacle
    )
    best_val = float(ends.worst.min())
    kb = int(np.argmin(ends.worst))
    best = (best_val, [0.0, T][kb], mo.poses(np.array([[0.0, T][kb]]))[0], int(ends.worst_pair[kb]))
    pairs = ends.pairs
    evaluations = 2
    bounds: list[float] = []
    while lo.size:
        t = 0.5 * (lo + hi)
        tau = 0.5 * (hi - lo)
        X = mo.poses(t)
        c = _select(clearances(robot, X, margin=margin, model=mdl), obstacle)
        evaluations += t.size
        worst = c.worst
        k = int(np.argmin(worst))
        if worst[k] < best[0]:
            best = (float(worst[k]), float(t[k]), X[k].copy(), int(c.worst_pair[k]))
        delta, dP = _cable_motion(robot, c, X, mo.deviation(t, tau), mdl)
        lb = _lower_bounds(robot, c, delta, dP)
        verdict = (lb < margin) & (best[0] >= margin)
        refine = (lb < best[0] - tolerance) | verdict if minimum else verdict
        if best[0] < margin:  # interference proven: only the minimum is still refined
            refine = lb < best[0] - tolerance if minimum else np.zeros_like(verdict)
        refine &= tau > 1e-9 * max(T, 1.0)
        bounds.extend(lb[~refine].tolist())
        if evaluations + 2 * int(refine.sum()) > max_evaluations:
            bounds.extend(lb[refine].tolist())
            break
        mid = t[refine]
        lo, hi = np.concatenate([lo[refine], mid]), np.concatenate([mid, hi[refine]])
    lower = min(min(bounds, default=best[0]), best[0])
    if best[0] < margin:
        status = MotionStatus.INTERFERENCE
    elif lower >= margin:
        status = MotionStatus.CLEAR
    else:
        status = MotionStatus.UNRESOLVED
    pair = pairs[best[3]] if best[3] >= 0 else None
    return MotionClearance(
        status=status,
        margin=margin,
        min_clearance=best[0],
        lower_bound=lower,
        time=best[1],
        pose=best[2],
        pair=pair,
        evaluations=evaluations,
        duration=T,
    )


__all__ = ["MotionClearance", "MotionStatus", "motion_clearance"]
