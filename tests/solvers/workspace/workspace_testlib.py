"""Workspace test helpers: random robots and an independent LP reference (cvxpy + Clarabel)."""

from __future__ import annotations

import itertools
from dataclasses import replace

import cvxpy as cp
import numpy as np

from models.dynamics import dynamic_wrench
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import PER_CABLE_FIELDS, Robot


def random_robot(seed: int, m: int = 8, suspended: bool = False) -> Robot:
    """A random 6-DoF robot with m cables: exits on a 4 x 3 x 3 m frame, anchors on a small box."""
    rng = np.random.default_rng(seed)
    base = preset("rowc")
    fields = {
        name: np.repeat(np.asarray(getattr(base, name))[:1], m, axis=0) for name in PER_CABLE_FIELDS
    }
    exits = rng.uniform([-2.0, -1.5, 0.0], [2.0, 1.5, 3.0], size=(m, 3))
    if suspended:
        exits[:, 2] = rng.uniform(2.8, 3.0, size=m)
    fields["exit_points"] = exits
    fields["anchor_points"] = rng.uniform(-0.3, 0.3, size=(m, 3))
    fields["t_min"] = np.full(m, float(rng.uniform(1.0, 20.0)))
    fields["t_max"] = np.full(m, float(rng.uniform(200.0, 600.0)))
    frame = np.array([[-2.0, -1.5, 0.0], [2.0, 1.5, 3.0]])
    return replace(
        base,
        name=f"random-{seed}",
        kind="suspended" if suspended else "fully_constrained",
        frame_box=frame,
        **fields,
    )


class LpReference:
    """max s s.t. W t_v = b_v, t_min + s <= t_v <= t_max - s for every vertex v (Clarabel)."""

    def __init__(self, m: int, n_vertices: int = 1, wrench_closure: bool = False) -> None:
        self.W = cp.Parameter((6, m))
        self.b = [cp.Parameter(6) for _ in range(n_vertices)]
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        s = cp.Variable()
        cons = []
        for bv in self.b:
            t = cp.Variable(m)
            cons += [self.W @ t == bv, t >= self.lo + s]
            if not wrench_closure:
                cons.append(t <= self.hi - s)
        if wrench_closure:
            cons.append(s <= 1e6)  # cap: +inf is reported as >= 1e6
        self.s = s
        self.problem = cp.Problem(cp.Maximize(s), cons)

    def margin(self, W: np.ndarray, bs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
        self.W.value = W
        for p, v in zip(self.b, bs, strict=True):
            p.value = v
        self.lo.value = lo
        self.hi.value = np.where(np.isfinite(hi), hi, 0.0)
        self.problem.solve(solver=cp.CLARABEL)
        if self.problem.status in ("infeasible", "infeasible_inaccurate"):
            return -np.inf
        assert self.problem.status in ("optimal", "optimal_inaccurate"), self.problem.status
        return float(self.s.value)


def reference_margins(
    robot: Robot,
    poses: np.ndarray,
    *,
    model: str = "I",
    external_wrench_box=None,
    acceleration_box=None,
    wrench_closure: bool = False,
) -> np.ndarray:
    """Per-pose LP margins with the wrench set given by its vertices (models.dynamics)."""

    def vertices(box):
        if box is None:
            return [np.zeros(6)]
        lo, hi = (np.asarray(x, float) for x in box)
        axes = [(lo[j], hi[j]) if hi[j] > lo[j] else (lo[j],) for j in range(6)]
        return [np.array(v) for v in itertools.product(*axes)]

    ev, av = vertices(external_wrench_box), vertices(acceleration_box)
    combos = list(itertools.product(ev, av))
    ref = LpReference(robot.m, len(combos), wrench_closure)
    out = np.empty(len(poses))
    for k, pose in enumerate(poses):
        W = wrench_matrix(robot, pose, model)
        bs = np.array([dynamic_wrench(robot, pose, accel=a, external=e) for e, a in combos])
        hi = np.full(robot.m, np.inf) if wrench_closure else robot.t_max
        out[k] = ref.margin(W, bs, robot.t_min, hi)
    return out
