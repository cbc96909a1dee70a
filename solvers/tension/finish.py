"""Assemble a :class:`Distribution` from a candidate t with the one verdict rule.

Shared by the reference path (:mod:`solvers.tension.methods`) and the kernel's answer
(:mod:`solvers.tension.kernel.polygon`), so neither imports the other. The status comes from
:func:`solvers.tension.verdict.verdict` unless the caller already knows it (an empty polygon,
a singular pose, an unstable choice); the action always from
:func:`solvers.tension.verdict.action_for`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models.drives import tension_to_torque
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.linalg import is_finite
from solvers.tension.result import Distribution, Method, Status
from solvers.tension.verdict import action_for, clamp_applicable, has_fixed_cable, verdict

Array = npt.NDArray[np.float64]


def finish(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    t: Array,
    lo: Array,
    hi: Array,
    *,
    status: Status | None = None,
    details: dict[str, Any] | None = None,
    message: str = "",
    degenerate: bool = False,
    lp_margin: float | None = None,
) -> Distribution:
    """A Distribution for tensions t (m,) [N] balancing w (n,) with W (n, m).

    Status from the verdict rule unless given (``degenerate``: the feasible set is known to
    have no interior; a cable with t_min = t_max counts as such). Non-finite W columns (a
    cable of zero length) count as zero in the residual; non-finite t is replaced by t_min
    and reported as SOLVER_ERROR unless a status is given, so every number is finite.
    ``robot`` None (a raw problem, no drive data): the motor torques are empty (0,).
    An applicable answer (action "none") is clamped into [lo, hi] after the verdict
    (``verdict.clamp_applicable``); its residual and margins are the clamped t's.
    """
    if not is_finite(W):
        W = np.nan_to_num(W, nan=0.0, posinf=0.0, neginf=0.0)
    if not is_finite(t):
        t = lo.copy()
        if status is None:
            status = Status.SOLVER_ERROR
            message = message or "the solver returned non-finite tensions"
    residual, scale, mmin, mmax = _numbers(W, w, t, lo, hi)
    if status is None:
        hi_max, fixed = bounds_summary(ctx, lo, hi)
        status = verdict(
            residual, scale, mmin, mmax, hi_max, degenerate=degenerate or fixed, lp_margin=lp_margin
        )
    action = action_for(status)
    if action == "none" and (mmin < 0.0 or mmax < 0.0):  # within tol: clamp (verdict doc)
        t = clamp_applicable(t, lo, hi)
        residual, scale, mmin, mmax = _numbers(W, w, t, lo, hi)
    if ctx is not None and action == "none":
        ctx.previous = t
    return Distribution(
        tensions=t,
        motor_torques=np.zeros(0)
        if robot is None
        else np.asarray(tension_to_torque(robot, t), dtype=float),
        status=status,
        action=action,
        residual=residual,
        scaled_residual=residual / scale,
        margin_min=mmin,
        margin_max=mmax,
        wrench=w,
        method=meth,
        details=details or {},
        message=message,
    )


def _numbers(
    W: Array, w: Array, t: Array, lo: Array, hi: Array
) -> tuple[float, float, float, float]:
    """(‖W t + w‖∞, 1 + ‖w‖∞ + ‖W‖∞ ‖t‖∞, min(t − lo), min(hi − t)) for t (m,) [N]."""
    rl = (W @ t + w).tolist()
    tl, lol, hil = t.tolist(), lo.tolist(), hi.tolist()
    residual = max(map(abs, rl))
    scale = 1.0 + max(map(abs, w.tolist())) + float(np.abs(W).sum(axis=1).max()) * max(map(abs, tl))
    mmin = min([a - c for a, c in zip(tl, lol)])
    mmax = min([c - a for a, c in zip(tl, hil)])
    return residual, scale, mmin, mmax


def bounds_summary(ctx: DistributionContext | None, lo: Array, hi: Array) -> tuple[float, bool]:
    """(max t_max [N], some cable fixed) for the bounds, cached for the context's own bounds."""
    if ctx is not None and lo is ctx.t_min and hi is ctx.t_max:
        return ctx.bounds_summary()
    return float(np.max(hi)), has_fixed_cable(lo, hi)


def all_fixed(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    t: Array,
    lo: Array,
    hi: Array,
    details: dict[str, Any],
) -> Distribution:
    """The answer when every cable is fixed (t_min = t_max): t (m,) [N] is the only
    candidate; ``degenerate`` if it balances w, else ``infeasible`` saying why."""
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, degenerate=True)
    if d.status is Status.OUT_OF_BOUNDS:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            t,
            lo,
            hi,
            status=Status.INFEASIBLE,
            details=details,
            message="every cable is fixed (t_min = t_max) and "
            "those tensions do not balance this wrench",
        )
    return d


__all__ = ["all_fixed", "bounds_summary", "finish"]
