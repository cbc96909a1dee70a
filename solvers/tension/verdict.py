"""The one verdict rule of every tension answer (design §9, the safety contract).

Every path — :func:`solvers.tension.distribute` (reference and compiled kernel),
:func:`solvers.tension.distribute_batch`, :class:`solvers.tension.kernel.stream.StreamSolver` —
decides the status of a candidate t (m,) [N] here, from the numbers it already has:

    residual   ‖W t + w‖∞ [N, N·m]
    scale      1 + ‖w‖∞ + ‖W‖∞ ‖t‖∞ (the size of the terms in W t + w) [N]
    margin_min min_i (t_i − t_min,i), margin_max min_i (t_max,i − t_i) [N]
    hi_max     max_i t_max,i [N] (sets the absolute tolerances)
    degenerate the feasible set is known to have no interior (polygon point / segment, or a
               cable with t_min = t_max within the band)
    lp_margin  s* of the max-margin LP when it was solved (NaN: not known) [N]

The rule, with tol = BOUND_TOL · max(1, hi_max) and band = VERDICT_BAND · max(1, hi_max):

    non-finite residual or margins          -> SOLVER_ERROR
    lp_margin < −band                       -> INFEASIBLE   (no t within the bounds)
    residual > RESIDUAL_TOL · scale, or a
    margin < −tol                           -> OUT_OF_BOUNDS (this t cannot be applied)
    degenerate or lp_margin ≤ band          -> DEGENERATE   (feasible, no interior)
    otherwise                               -> FEASIBLE

and the action is "none" for FEASIBLE / DEGENERATE, "emergency_stop" for every other status.
An applicable answer (FEASIBLE / DEGENERATE) is then clamped into [t_min, t_max] exactly
(:func:`clamp_applicable`): the verdict accepted t within tol of its bounds, so the clamp moves
no tension by more than tol, and the answer's residual and margins are those of the clamped t
(a gateway may check t_min ≤ t ≤ t_max strictly). Answers with another action are never
clamped: their tensions are diagnostics, not commands (``Distribution.command_tensions``).

Elastic stability (stiffness methods, §2.6) is the second rule owned here
(:func:`stability_verdict`): a point is stable when the symmetric part of K is positive
definite there (:func:`stable_eigenvalue`: its smallest eigenvalue > 0; the kernel decides by
Cholesky); an answer is UNSTABLE, with ``emergency_stop``, when no candidate is stable or the
selected one is not, with one message for each case on every path.

A feasible set that is a single point (every cable fixed, or an LP margin of −2e-12 from
rounding) is therefore DEGENERATE for every method, never INFEASIBLE or SOLVER_ERROR.

:func:`verdict_code` is plain float arithmetic so the compiled kernel compiles this very
function (:mod:`solvers.tension.kernel.compiled`); :func:`verdict_codes` is its vectorised form for
batches (tests check the three agree).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from solvers.tension.result import Action, Status

Array = npt.NDArray[np.float64]

#: relative tolerance for "within bounds" [-] (times max(1, max t_max))
BOUND_TOL = 1e-9
#: relative band [-] (times max(1, max t_max)) in which the feasible set counts as having no
#: interior (LP margin |s*| or a bound range t_max − t_min below it)
VERDICT_BAND = 1e-6
#: relative tolerance [-] on ‖W t + w‖∞ (times the scale of the terms)
RESIDUAL_TOL = 1e-8

#: verdict codes (index into VERDICTS); the kernel reports them as integers
FEASIBLE, DEGENERATE, OUT_OF_BOUNDS, INFEASIBLE, SOLVER_ERROR = 0, 1, 2, 3, 4
VERDICTS = (
    Status.FEASIBLE,
    Status.DEGENERATE,
    Status.OUT_OF_BOUNDS,
    Status.INFEASIBLE,
    Status.SOLVER_ERROR,
)


def bound_tolerance(hi_max: float) -> float:
    """tol [N]: a tension within tol of its bound counts as within it."""
    return BOUND_TOL * max(1.0, hi_max)


def verdict_band(hi_max: float) -> float:
    """band [N]: a feasible set thinner than this has no interior."""
    return VERDICT_BAND * max(1.0, hi_max)


def verdict_code(
    residual: float,
    scale: float,
    margin_min: float,
    margin_max: float,
    hi_max: float,
    degenerate: bool,
    lp_margin: float,
) -> int:
    """The verdict (module doc) as a code into :data:`VERDICTS`; lp_margin NaN = unknown."""
    if not (math.isfinite(residual) and math.isfinite(margin_min) and math.isfinite(margin_max)):
        return SOLVER_ERROR
    s = max(1.0, hi_max)
    if lp_margin < -VERDICT_BAND * s:  # False for NaN
        return INFEASIBLE
    tol = BOUND_TOL * s
    if residual > RESIDUAL_TOL * scale or margin_min < -tol or margin_max < -tol:
        return OUT_OF_BOUNDS
    if degenerate or lp_margin <= VERDICT_BAND * s:
        return DEGENERATE
    return FEASIBLE


def verdict(
    residual: float,
    scale: float,
    margin_min: float,
    margin_max: float,
    hi_max: float,
    *,
    degenerate: bool = False,
    lp_margin: float | None = None,
) -> Status:
    """:func:`verdict_code` as a :class:`Status`."""
    return VERDICTS[
        verdict_code(
            residual,
            scale,
            margin_min,
            margin_max,
            hi_max,
            degenerate,
            math.nan if lp_margin is None else lp_margin,
        )
    ]


def verdict_codes(
    residual: Array,
    scale: Array,
    margin_min: Array,
    margin_max: Array,
    hi_max: float,
    degenerate: npt.ArrayLike,
) -> npt.NDArray[np.int64]:
    """:func:`verdict_code` over N candidates (N,) each (no LP margin) -> codes (N,)."""
    s = max(1.0, hi_max)
    tol = BOUND_TOL * s
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(residual) & np.isfinite(margin_min) & np.isfinite(margin_max)
        bad = (residual > RESIDUAL_TOL * scale) | (margin_min < -tol) | (margin_max < -tol)
    codes = np.where(np.asarray(degenerate, dtype=bool), DEGENERATE, FEASIBLE)
    codes = np.where(bad, OUT_OF_BOUNDS, codes)
    return np.where(finite, codes, SOLVER_ERROR).astype(np.int64)


def has_fixed_cable(lo: Array, hi: Array) -> bool:
    """A cable whose bound range t_max − t_min is below the band (the set has no interior)."""
    return bool(np.min(hi - lo) <= verdict_band(float(np.max(hi)))) if lo.size else False


def clamp_applicable(t: Array, lo: Array, hi: Array) -> Array:
    """t (m,) clamped into [lo, hi] (m,) [N] — for an answer the verdict found applicable,
    so every entry moves by at most :func:`bound_tolerance` (the kernel's loop is the same
    min(max(t, lo), hi) per cable)."""
    return np.minimum(np.maximum(t, lo), hi)


_FEASIBLE, _DEGENERATE = Status.FEASIBLE, Status.DEGENERATE


def action_for(status: Status) -> Action:
    """ "none" when the tensions may be applied, else "emergency_stop" (§4.3.3, §5.4)."""
    return "none" if status is _FEASIBLE or status is _DEGENERATE else "emergency_stop"


def wrench_error_action(error: float, threshold: float) -> Action:
    """The action of a ``wrench_error`` answer (smooth_slack: tensions within their bounds
    that balance the wrench up to ``error`` = ‖W t + w‖∞ [N, N·m]): the caller's rule,
    "none" (continue, the error is known) when error ≤ threshold, else "emergency_stop";
    a non-finite error always stops."""
    return "none" if math.isfinite(error) and error <= threshold else "emergency_stop"


def stable_eigenvalue(eigenvalue: float) -> bool:
    """The elastic-stability test on the smallest eigenvalue of sym K [N/m, N·m/rad]:
    stable when > 0 (False for NaN)."""
    return bool(eigenvalue > 0.0)


def stability_verdict(
    candidates_stable: bool, selection_stable: bool, feasible_set: str = "polygon"
) -> tuple[Status | None, str]:
    """(None, "") for an elastically stable answer, else (UNSTABLE, why): no stable candidate
    on the feasible set ("polygon" / "polytope" / "set"), or the selected tensions not
    stable (module doc; every path's one rule and message)."""
    if candidates_stable and selection_stable:
        return None, ""
    if not candidates_stable:
        return Status.UNSTABLE, (
            f"no elastically stable choice: the symmetric part of K is "
            f"not positive definite at any candidate of the feasible "
            f"{feasible_set}"
        )
    return Status.UNSTABLE, (
        "no elastically stable choice: the symmetric part of K is not "
        "positive definite at the selected tensions"
    )


#: the action of each verdict code (index into VERDICTS), for callers holding the code
VERDICT_ACTIONS: tuple[Action, ...] = tuple(action_for(s) for s in VERDICTS)


__all__ = [
    "BOUND_TOL",
    "DEGENERATE",
    "FEASIBLE",
    "INFEASIBLE",
    "OUT_OF_BOUNDS",
    "RESIDUAL_TOL",
    "SOLVER_ERROR",
    "VERDICTS",
    "VERDICT_ACTIONS",
    "VERDICT_BAND",
    "action_for",
    "bound_tolerance",
    "clamp_applicable",
    "has_fixed_cable",
    "stability_verdict",
    "stable_eigenvalue",
    "verdict",
    "verdict_band",
    "verdict_code",
    "verdict_codes",
    "wrench_error_action",
]
