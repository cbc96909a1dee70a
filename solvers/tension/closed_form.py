"""Bound-unaware and closed-form distributions (thesis §4.3.2).

- pseudo-inverse t = −W⁺ w (Eq. 4.7): ignores the bounds;
- closed form (Pott 2014, Eq. 4.9–4.10): t = t_m − W⁺ (W t_m + w), t_m = (t_min + t_max) / 2;
- improved closed form (Pott 2014): while a tension violates its bound, fix the cable with the
  largest relative violation at that bound and re-solve the closed form for the remaining
  cables (at most m − n passes: finite). Fails when fewer than n cables remain free.

All return tensions satisfying W t = −w (to rounding) and let the caller judge the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from solvers.tension.linalg import pinv
from solvers.tension.verdict import bound_tolerance

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ClosedFormResult:
    tensions: Array
    within_bounds: bool
    clamped: tuple[int, ...]  # cables fixed at a bound (improved closed form), in order
    passes: int


def pseudo_inverse(W: Array, wrench: Array) -> Array:
    """t = −W⁺ w (m,) [N]."""
    return -(pinv(W) @ wrench)


def _within(t: Array, t_min: Array, t_max: Array, tol: float) -> bool:
    return bool(np.all(t >= t_min - tol) and np.all(t <= t_max + tol))


def closed_form(W: Array, wrench: Array, t_min: Array, t_max: Array) -> ClosedFormResult:
    """Pott's closed form around the median t_m (Eq. 4.10)."""
    t_m = 0.5 * (t_min + t_max)
    t = t_m - pinv(W) @ (W @ t_m + wrench)
    tol = bound_tolerance(float(np.max(t_max)))
    return ClosedFormResult(t, _within(t, t_min, t_max, tol), (), 1)


def closed_form_improved(W: Array, wrench: Array, t_min: Array, t_max: Array) -> ClosedFormResult:
    """Improved closed form: clamp the worst violating cable, re-solve (≤ m − n passes)."""
    n, m = W.shape
    free = np.ones(m, dtype=bool)
    t = np.empty(m)
    fixed_val = np.zeros(m)
    clamped: list[int] = []
    tol = bound_tolerance(float(np.max(t_max)))
    passes = 0
    while True:
        passes += 1
        Wf = W[:, free]
        rhs = wrench + W[:, ~free] @ fixed_val[~free]
        t_m = 0.5 * (t_min[free] + t_max[free])
        tf = t_m - pinv(Wf) @ (Wf @ t_m + rhs)
        t[free] = tf
        t[~free] = fixed_val[~free]
        half = 0.5 * (t_max - t_min)
        viol = np.maximum(t_min - t, t - t_max) / np.where(half > 0, half, 1.0)
        viol[~free] = -np.inf
        k = int(np.argmax(viol))
        if viol[k] <= tol / max(float(np.min(half)), 1e-300) or int(free.sum()) <= n:
            break
        fixed_val[k] = t_min[k] if t[k] < t_min[k] else t_max[k]
        free[k] = False
        clamped.append(k)
    return ClosedFormResult(t.copy(), _within(t, t_min, t_max, tol), tuple(clamped), passes)


__all__ = ["ClosedFormResult", "closed_form", "closed_form_improved", "pseudo_inverse"]
