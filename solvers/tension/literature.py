"""Tension distributions of the current literature: the analytic centre and the smooth slack
formulation, at any redundancy (docs/literature_methods.md has the mathematics).

Both work on the same data as every other method: W (n, m) of full row rank n (3 or 6), the
wrench w (n,) with W t = −w, bounds lo ≤ t ≤ hi (m,) [N]. Cables whose bound range is below
the verdict band (t_min = t_max, :func:`solvers.tension.verdict.verdict_band`) are fixed at
t_min and moved into the wrench; the remaining (free) cables carry the barriers.

Analytic centre (``analytic_centre``, ``analytic_centre_weighted``)::

    maximise  Σ_i a_i log(t_i − lo_i) + b_i log(hi_i − t_i)   on  W t = −w

solved by damped Newton in null-space coordinates t = t_p + N λ (N (m, r) orthonormal,
r = m − n at any redundancy) from a strictly feasible start: the previous tensions or the
median of the bounds projected on W t = −w when strictly inside, else the barycenter of the
feasible polygon (r = 2) or the centre of the max-margin LP (phase I, clarabel) — which also
decides an empty interior (INFEASIBLE, or DEGENERATE when the set is thinner than the band).
a = b = 1 is the plain centre; per-cable weights a = b = weights (m,) or a (2, m) pair; the
stiffness option raises the lower-barrier weight of each cable with its axial stiffness,
a_i = 1 + γ k_i / mean(k), b_i = 1, so the stiffer cables carry more pretension (γ ≥ 0).

Smooth slack (``smooth_slack``)::

    minimise  φ(t) = −Σ_i [a_i log(t_i − lo_i) + b_i log(hi_i − t_i)] + ρ ‖W t + w‖₂² / f²

over the open box (f = max(1, max hi) [N] makes ρ dimensionless), by damped Newton from the
previous tensions or the median (the box interior is always a strictly feasible start: no
phase I, and an answer past the workspace border too); when the direct solve at the caller's
ρ does not converge in MAX_DIRECT iterations (past the border), by a continuation in ρ from 1
(× SLACK_STEP per stage, warm started, at most MAX_SLACK_STAGES stages). The wrench error
e = W t + w is not zero; at the stationary point 2ρ/f² Wᵀ e = ∇φ − ∇B, so with σ_min of W

    ‖e‖₂ ≤ f² (‖∇B(t)‖₂ + ‖∇φ(t)‖₂) / (2 ρ σ_min(W))        (a posteriori, always)
    ‖e‖₂ ≤ f √((B(t_ac) − B_min) / ρ)                       (a priori, feasible interior)

with B the barrier, t_ac the analytic centre and B_min its value with each cable at its own
barrier minimum (the a priori bound is checked in the tests).

Every loop is bounded (:data:`MAX_NEWTON` iterations per solve); iterations (and stages),
convergence, the Newton decrement and the start are reported in ``Distribution.details``.
The status comes from the one verdict rule (:mod:`solvers.tension.verdict`); the smooth slack
answer, whose wrench error may exceed the verdict's residual tolerance, is ``wrench_error``
with the action of
:func:`solvers.tension.verdict.wrench_error_action` (the caller's threshold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.finish import all_fixed, finish
from solvers.tension.linalg import is_finite, singular_values, solve
from solvers.tension.polygon import particular_and_basis, polygon_from_parametrisation
from solvers.tension.reference import lp_margin
from solvers.tension.result import Distribution, Method, Status
from solvers.tension.verdict import verdict_band, wrench_error_action

Array = npt.NDArray[np.float64]

#: the methods of this module
LITERATURE_METHODS = frozenset(
    {Method.ANALYTIC_CENTRE, Method.ANALYTIC_CENTRE_WEIGHTED, Method.SMOOTH_SLACK}
)
#: bound on the Newton iterations of every solve here
MAX_NEWTON = 80
#: converged when the squared Newton decrement (dimensionless, affine invariant) is below it
NEWTON_TOL = 1e-20
#: a squared decrement below this that stops decreasing is the rounding floor: converged
NEWTON_FLOOR = 1e-13
#: smooth_slack: iterations of the direct attempt at the caller's ρ before the continuation
MAX_DIRECT = 30
EPS = float(np.finfo(float).eps)
#: smooth_slack: a squared decrement below this that stops decreasing is converged [-]
SLACK_FLOOR = 1e-9
#: smooth_slack continuation: at most this many stages, ρ × SLACK_STEP per stage
MAX_SLACK_STAGES = 10
SLACK_STEP = 100.0
#: fraction of the step to the nearest bound a Newton step may take
STEP_FRACTION = 0.99
#: default penalty ρ [-] of smooth_slack (wrench error ~ f² ‖∇B‖ / (2ρ σ) inside)
DEFAULT_PENALTY = 1e14
#: bounds accepted for the parameters (the wire limits use the same numbers)
MAX_WEIGHT = 1e6
MAX_PENALTY = 1e16
MAX_STIFFNESS_GAIN = 1e3


@dataclass(frozen=True, eq=False)
class NewtonResult:
    """A damped Newton solve: x (k,) the last iterate, iterations, converged, decrement
    (squared Newton decrement at x [-])."""

    x: Array
    iterations: int
    converged: bool
    decrement: float


def barrier_weights(
    m: int, weights: npt.ArrayLike | None, gain: float, k: Array | None
) -> tuple[Array, Array]:
    """(a, b) (m,) each: lower- and upper-barrier weights [-].

    weights: None (ones), (m,) for both barriers, or (2, m) = (a, b); finite, in
    (0, MAX_WEIGHT] (InvalidInputError on field "barrier_weights"). gain γ ≥ 0 with the cable
    stiffness k (m,) [N/m] multiplies a by 1 + γ k / mean(k) (field "stiffness_gain").
    """
    if weights is None:
        a, b = np.ones(m), np.ones(m)
    else:
        try:
            arr = np.asarray(weights, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError("expected numbers", field="barrier_weights") from None
        if arr.shape == (m,):
            a, b = arr.copy(), arr.copy()
        elif arr.shape == (2, m):
            a, b = arr[0].copy(), arr[1].copy()
        else:
            raise InvalidInputError(
                f"expected ({m},) or (2, {m}), got {arr.shape}", field="barrier_weights"
            )
        if not (
            is_finite(a, b)
            and float(min(a.min(), b.min())) > 0.0
            and float(max(a.max(), b.max())) <= MAX_WEIGHT
        ):
            raise InvalidInputError(
                f"weights must be finite and in (0, {MAX_WEIGHT:g}]", field="barrier_weights"
            )
    if (
        isinstance(gain, bool)
        or not isinstance(gain, (int, float, np.integer, np.floating))
        or not 0.0 <= float(gain) <= MAX_STIFFNESS_GAIN
    ):
        raise InvalidInputError(
            f"stiffness gain must be a number in [0, {MAX_STIFFNESS_GAIN:g}]",
            field="stiffness_gain",
        )
    if gain > 0.0:
        if k is None or k.shape != (m,) or not is_finite(k) or float(k.min()) <= 0.0:
            raise InvalidInputError(
                "the stiffness gain needs positive cable stiffness", field="stiffness_gain"
            )
        a = a * (1.0 + float(gain) * k / float(np.mean(k)))
    return a, b


def check_penalty(penalty: Any) -> float:
    """ρ as a float in (0, MAX_PENALTY] (else InvalidInputError on field "penalty")."""
    if (
        isinstance(penalty, bool)
        or not isinstance(penalty, (int, float, np.integer, np.floating))
        or not 0.0 < float(penalty) <= MAX_PENALTY
    ):
        raise InvalidInputError(
            f"penalty must be a number in (0, {MAX_PENALTY:g}]", field="penalty"
        )
    return float(penalty)


def check_threshold(threshold: Any) -> float:
    """The wrench-error threshold [N, N·m] as a float ≥ 0 (field "wrench_error_threshold")."""
    if (
        isinstance(threshold, bool)
        or not isinstance(threshold, (int, float, np.integer, np.floating))
        or not 0.0 <= float(threshold) <= 1e7
    ):
        raise InvalidInputError(
            "threshold must be a number in [0, 1e7]", field="wrench_error_threshold"
        )
    return float(threshold)


def _barrier(t: Array, lo: Array, hi: Array, a: Array, b: Array) -> float:
    """B(t) = −Σ a log(t − lo) + b log(hi − t); inf outside the open box (no log of ≤ 0)."""
    sl, sh = t - lo, hi - t
    if not (float(sl.min()) > 0.0 and float(sh.min()) > 0.0):
        return math.inf
    return -float(a @ np.log(sl) + b @ np.log(sh))


def _max_step(t: Array, dt: Array, lo: Array, hi: Array) -> float:
    """Largest α with lo < t + α dt < hi, times STEP_FRACTION (inf: dt is zero)."""
    alpha = math.inf
    neg, pos = dt < 0.0, dt > 0.0
    if neg.any():
        alpha = min(alpha, float(np.min((t[neg] - lo[neg]) / -dt[neg])))
    if pos.any():
        alpha = min(alpha, float(np.min((hi[pos] - t[pos]) / dt[pos])))
    return STEP_FRACTION * alpha


def centre_newton(
    t_p: Array, N: Array, lo: Array, hi: Array, a: Array, b: Array, lam0: Array
) -> NewtonResult:
    """Damped Newton for min B(t_p + N λ) over λ (r,) from a strictly feasible λ0.

    t_p (m,) [N], N (m, r), lo / hi (m,) [N], a / b (m,) weights; returns λ."""
    lam = lam0.copy()
    t = t_p + N @ lam
    f = _barrier(t, lo, hi, a, b)
    prev = math.inf
    dec2 = math.inf
    for it in range(MAX_NEWTON):
        sl, sh = t - lo, hi - t
        g_t = b / sh - a / sl
        h_t = a / (sl * sl) + b / (sh * sh)
        g = N.T @ g_t
        H = (N.T * h_t) @ N
        dl = -solve(H, g)
        dec2 = float(-(g @ dl))
        dt = N @ dl
        alpha = min(1.0, _max_step(t, dt, lo, hi))
        # a feasible step below the float resolution of t: no representable progress left
        tiny = alpha * float(np.abs(dt).max()) <= 4.0 * EPS * float(np.abs(t).max())
        if dec2 <= NEWTON_TOL or (dec2 <= NEWTON_FLOOR and dec2 >= prev) or tiny:
            return NewtonResult(lam, it, True, max(dec2, 0.0))
        prev = dec2
        for _ in range(60):  # Armijo backtracking (bounded)
            t_new = t + alpha * dt
            f_new = _barrier(t_new, lo, hi, a, b)
            if f_new <= f - 0.25 * alpha * dec2 or dec2 <= NEWTON_FLOOR:
                break
            alpha *= 0.5
        if not math.isfinite(f_new):
            return NewtonResult(lam, it + 1, False, dec2)
        lam = lam + alpha * dl
        t, f = t_p + N @ lam, f_new
    return NewtonResult(lam, MAX_NEWTON, False, dec2)


def _barrier_change(
    t: Array, dt: Array, alpha: float, lo: Array, hi: Array, a: Array, b: Array
) -> float:
    """B(t + α dt) − B(t), from the ratios of the slacks (no cancellation of large B);
    inf when the step leaves the open box."""
    rl = 1.0 + alpha * dt / (t - lo)
    rh = 1.0 - alpha * dt / (hi - t)
    if not (float(rl.min()) > 0.0 and float(rh.min()) > 0.0):
        return math.inf
    return -float(a @ np.log(rl) + b @ np.log(rh))


def slack_newton(
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    a: Array,
    b: Array,
    c: float,
    t0: Array,
    max_iter: int = MAX_NEWTON,
) -> NewtonResult:
    """Damped Newton for min φ(t) = B(t) + c ‖W t + w‖² over the open box from t0 (m,).

    W (n, m), w (n,), c = ρ / f² [1/N²]; at most ``max_iter`` iterations. The Newton system
    (D + 2c WᵀW) Δ = −∇φ is solved by the Woodbury identity through an n × n system (well
    conditioned for large c); the Armijo test uses φ(t + αΔ) − φ(t) computed from slack
    ratios and e_new − e, so it stays exact when φ itself is large."""
    t = t0.copy()
    e = W @ t + w
    prev, dec2 = math.inf, math.inf
    for it in range(max_iter):
        sl, sh = t - lo, hi - t
        g_b = b / sh - a / sl
        g = g_b + 2.0 * c * (W.T @ e)
        Dinv = 1.0 / (a / (sl * sl) + b / (sh * sh))
        WD = W * Dinv  # W D⁻¹ (n, m)
        S = np.eye(W.shape[0]) / (2.0 * c) + WD @ W.T
        dt = -(Dinv * g - WD.T @ solve(S, WD @ g))
        dec2 = float(-(g @ dt))  # ≤ 0 only by rounding: then the first test below stops
        # past the border the slacks reach ~1e-10 N and rounding sets the decrement's floor:
        # a decrement below SLACK_FLOOR that stops decreasing, or a step below the float
        # resolution of t (no representable progress), is converged
        floor = SLACK_FLOOR if dec2 >= prev else NEWTON_FLOOR
        alpha = min(1.0, _max_step(t, dt, lo, hi))
        # the feasible step (cut at the bounds) below the float resolution of t
        tiny = alpha * float(np.abs(dt).max()) <= 4.0 * EPS * float(np.abs(t).max())
        if dec2 <= NEWTON_TOL or dec2 <= floor or tiny:
            return NewtonResult(t, it, True, max(dec2, 0.0))
        prev = dec2
        de = W @ dt
        change = math.inf
        for _ in range(60):
            t_new = t + alpha * dt
            if bool(np.all(t_new > lo)) and bool(np.all(t_new < hi)):  # strictly, in floats
                change = _barrier_change(t, dt, alpha, lo, hi, a, b) + c * float(
                    (alpha * de) @ (2.0 * e + alpha * de)
                )
                if change <= -0.25 * alpha * dec2 or dec2 <= floor:
                    break
            change = math.inf
            alpha *= 0.5
        if not math.isfinite(change):  # no representable step left: converged if tiny
            return NewtonResult(t, it + 1, tiny or dec2 <= SLACK_FLOOR, dec2)
        t = t_new
        e = W @ t + w
    return NewtonResult(t, max_iter, False, dec2)


def _split(W: Array, w: Array, lo: Array, hi: Array) -> tuple[npt.NDArray[np.bool_], Array, Array]:
    """(free mask (m,), W of the free cables, w with the fixed cables' t_min moved in)."""
    band = verdict_band(float(np.max(hi)))
    free = (hi - lo) > band
    w_free = w + W[:, ~free] @ lo[~free]
    return free, W[:, free], w_free


def _strict(t: Array, lo: Array, hi: Array) -> bool:
    """t strictly inside (lo, hi) by a relative 1e-9 of each range."""
    gap = 1e-9 * (hi - lo)
    return bool(np.all(t - lo > gap) and np.all(hi - t > gap))


@dataclass(frozen=True, eq=False)
class Centre:
    """The analytic centre of the free cables: t (m_free,) [N] (the start point when the set
    has no interior), kind "interior" | "degenerate" | "empty", start, Newton result (None
    when no interior), lp_margin [N] (NaN when the LP was not solved)."""

    t: Array
    kind: Literal["interior", "degenerate", "empty"]
    start: str
    newton: NewtonResult | None
    lp_margin: float


def analytic_centre_free(
    W: Array, w: Array, lo: Array, hi: Array, a: Array, b: Array, previous: Array | None
) -> Centre:
    """The analytic centre of {t | W t = −w, lo ≤ t ≤ hi} with every range above the band.

    W (n, m) [-, m], w (n,) [N, N·m], lo / hi / a / b / previous (m,)."""
    band = verdict_band(float(np.max(hi)))
    t_p, N, rank = particular_and_basis(W, w)
    r = N.shape[1]
    if float(np.max(np.abs(W @ t_p + w))) > 1e-9 * (
        1.0
        + float(np.max(np.abs(w)))
        + float(np.abs(W).sum(axis=1).max()) * float(np.max(np.abs(t_p)))
    ):
        return Centre(t_p, "empty", "none", None, -math.inf)  # W t = −w has no solution
    if r == 0:
        inside = _strict(t_p, lo, hi)
        return Centre(t_p, "degenerate" if inside else "empty", "unique", None, math.nan)
    candidates: list[tuple[str, Array]] = []
    if previous is not None and previous.shape == lo.shape and is_finite(previous):
        candidates.append(("previous", previous))
    candidates.append(("median", 0.5 * (lo + hi)))
    for name, ref in candidates:
        lam0 = N.T @ (ref - t_p)
        if _strict(t_p + N @ lam0, lo, hi):
            res = centre_newton(t_p, N, lo, hi, a, b, lam0)
            return Centre(t_p + N @ res.x, "interior", name, res, math.nan)
    margin = math.nan
    if r == 2:  # the feasible polygon: exact emptiness, and its barycenter as the start
        poly = polygon_from_parametrisation(t_p, N, lo, hi)
        if poly.is_empty:
            return Centre(t_p, "empty", "barycenter", None, -math.inf)
        start, name = poly.barycenter_tensions, "barycenter"
        if poly.kind != "polygon" or not _strict(start, lo, hi):
            return Centre(start, "degenerate", name, None, math.nan)
    else:  # phase I: the centre of the max-margin LP
        lp = lp_margin(W, w, lo, hi)
        margin, name = lp.margin, "lp_centre"
        if not math.isfinite(margin) or margin < -band or not is_finite(lp.tensions):
            return Centre(t_p, "empty", name, None, margin)
        start = lp.tensions
        if margin <= band or not _strict(start, lo, hi):
            return Centre(start, "degenerate", name, None, margin)
    lam0 = N.T @ (start - t_p)
    res = centre_newton(t_p, N, lo, hi, a, b, lam0)
    return Centre(t_p + N @ res.x, "interior", name, res, margin)


def distribute_literature(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    *,
    weights: npt.ArrayLike | None = None,
    stiffness_gain: float = 0.0,
    cable_stiffness: Array | None = None,
    penalty: float = DEFAULT_PENALTY,
    wrench_error_threshold: float = 0.0,
) -> Distribution:
    """A literature-method distribution (module doc) of W (n, m) t = −w (n,) in [lo, hi] (m,).

    weights / stiffness_gain / cable_stiffness (m,) [N/m]: the barrier weights
    (:func:`barrier_weights`; ``analytic_centre`` ignores them); penalty ρ and
    wrench_error_threshold [N, N·m] on ‖W t + w‖∞: smooth_slack only. ``robot`` / ``ctx``
    None for a raw problem. W must have full row rank (the caller checks: SINGULAR)."""
    m = W.shape[1]
    if meth is Method.ANALYTIC_CENTRE:
        a, b = np.ones(m), np.ones(m)
    else:
        a, b = barrier_weights(m, weights, stiffness_gain, cable_stiffness)
    previous = None if ctx is None else ctx.previous
    free, Wf, wf = _split(W, w, lo, hi)
    prev_f = None if previous is None or previous.shape != (m,) else previous[free]
    details: dict[str, Any] = {"fixed_cables": [i for i in range(m) if not free[i]]}
    t = lo.copy()
    if meth is Method.SMOOTH_SLACK:
        return _slack(
            robot,
            ctx,
            W,
            w,
            lo,
            hi,
            a,
            b,
            free,
            Wf,
            wf,
            prev_f,
            check_penalty(penalty),
            check_threshold(wrench_error_threshold),
            details,
        )
    if not free.any():  # every cable fixed: t = t_min is the only candidate
        return all_fixed(robot, ctx, meth, W, w, t, lo, hi, details)
    c = analytic_centre_free(Wf, wf, lo[free], hi[free], a[free], b[free], prev_f)
    t[free] = c.t
    details.update(
        start=c.start, kind=c.kind, lp_margin=c.lp_margin if math.isfinite(c.lp_margin) else None
    )
    if c.newton is not None:
        details.update(
            iterations=c.newton.iterations,
            converged=c.newton.converged,
            newton_decrement=c.newton.decrement,
        )
    if c.kind == "empty":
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
            message="the feasible tension set is empty: no "
            "tensions within the bounds balance this wrench",
        )
    if c.newton is not None and not c.newton.converged:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            t,
            lo,
            hi,
            status=Status.SOLVER_ERROR,
            details=details,
            message=f"Newton did not converge in {MAX_NEWTON} iterations",
        )
    return finish(
        robot, ctx, meth, W, w, t, lo, hi, details=details, degenerate=c.kind == "degenerate"
    )


def _slack(
    robot: Robot | None,
    ctx: DistributionContext | None,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    a: Array,
    b: Array,
    free: npt.NDArray[np.bool_],
    Wf: Array,
    wf: Array,
    prev_f: Array | None,
    rho: float,
    threshold: float,
    details: dict[str, Any],
) -> Distribution:
    meth = Method.SMOOTH_SLACK
    t = lo.copy()
    fscale = max(1.0, float(np.max(hi)))
    details.update(penalty=rho, wrench_error_threshold=threshold)
    if free.any():
        lf, hf, af, bf = lo[free], hi[free], a[free], b[free]
        start = "previous" if prev_f is not None and _strict(prev_f, lf, hf) else "median"
        t0 = prev_f if start == "previous" and prev_f is not None else 0.5 * (lf + hf)
        c = rho / (fscale * fscale)
        res = slack_newton(Wf, wf, lf, hf, af, bf, c, t0, MAX_DIRECT)
        iterations, stages = res.iterations, 1
        if not res.converged:  # continuation in ρ from 1, ×SLACK_STEP per stage, warm
            rho_k = 1.0
            res = NewtonResult(t0, 0, True, 0.0)
            while res.converged and stages <= MAX_SLACK_STAGES:
                rho_k = min(rho, rho_k * SLACK_STEP)
                res = slack_newton(Wf, wf, lf, hf, af, bf, rho_k / (fscale * fscale), res.x)
                iterations, stages = iterations + res.iterations, stages + 1
                if rho_k >= rho:
                    break
        t[free] = res.x
        sl, sh = res.x - lf, hf - res.x
        g_b = bf / sh - af / sl
        e_f = Wf @ res.x + wf
        grad = g_b + 2.0 * c * (Wf.T @ e_f)
        s = singular_values(Wf)
        s_min = float(s[-1]) if s.size == Wf.shape[0] else 0.0
        bound = (
            fscale
            * fscale
            * (float(np.linalg.norm(g_b)) + float(np.linalg.norm(grad)))
            / (2.0 * rho * s_min)
            if s_min > 0.0
            else None
        )
        details.update(
            start=start,
            iterations=iterations,
            stages=stages,
            converged=res.converged,
            newton_decrement=res.decrement,
            wrench_error_bound=bound,
        )
        if not res.converged:
            e = W @ t + w
            details.update(
                wrench_error=float(np.max(np.abs(e))), wrench_error_2=float(np.linalg.norm(e))
            )
            return finish(
                robot,
                ctx,
                meth,
                W,
                w,
                t,
                lo,
                hi,
                status=Status.SOLVER_ERROR,
                details=details,
                message=f"Newton did not converge ({iterations} iterations, {stages} stages)",
            )
    e = W @ t + w
    err = float(np.max(np.abs(e)))
    details.update(wrench_error=err, wrench_error_2=float(np.linalg.norm(e)))
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, degenerate=not free.all())
    if d.feasible or d.margin < -verdict_band(float(np.max(hi))):
        return d
    action = wrench_error_action(err, threshold)
    if ctx is not None and action == "none":
        ctx.previous = t
    return Distribution(
        d.tensions,
        d.motor_torques,
        Status.WRENCH_ERROR,
        action,
        d.residual,
        d.scaled_residual,
        d.margin_min,
        d.margin_max,
        d.wrench,
        meth,
        d.details,
        f"wrench error {err:.3g} (‖W t + w‖∞) "
        f"{'within' if action == 'none' else 'above'} the threshold "
        f"{threshold:.3g}",
    )


__all__ = [
    "DEFAULT_PENALTY",
    "LITERATURE_METHODS",
    "MAX_NEWTON",
    "Centre",
    "NewtonResult",
    "analytic_centre_free",
    "barrier_weights",
    "centre_newton",
    "check_penalty",
    "check_threshold",
    "distribute_literature",
    "slack_newton",
]
