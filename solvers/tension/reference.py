"""Independent reference solvers (cvxpy + clarabel): LP feasibility and the same QPs.

Used by the tests and the benchmark to check the fast solvers; not on the hot path.

LP feasibility with margin (Chebyshev-like): max s subject to W t = −w,
t_min + s ≤ t ≤ t_max − s. The problem is feasible iff s* ≥ 0; s* > 0 means a strictly interior
distribution exists, s* = 0 that the feasible set touches the bounds (degenerate). s is capped
at half the smallest bound range so the LP stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from solvers.tension.linalg import is_finite

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LpResult:
    margin: float  # s* [N]; < 0: infeasible by that much; nan: solver failure
    tensions: Array  # the max-margin tensions (m,) [N]
    status: str


def lp_margin(W: Array, wrench: Array, t_min: Array, t_max: Array) -> LpResult:
    """Largest uniform margin s* over all t with W t = −w (clarabel)."""
    import cvxpy as cp  # noqa: PLC0415 - optional or heavy, loaded on first use

    m = W.shape[1]
    if not is_finite(W, wrench, t_min, t_max):  # cvxpy raises ValueError on inf / NaN data
        return LpResult(float("nan"), np.full(m, np.nan), "non_finite_input")
    t = cp.Variable(m)
    s = cp.Variable()
    cap = 0.5 * float(np.min(t_max - t_min))
    cons = [W @ t == -wrench, t >= t_min + s, t <= t_max - s, s <= cap]
    prob = cp.Problem(cp.Maximize(s), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except (cp.SolverError, ValueError, ArithmeticError):
        return LpResult(float("nan"), np.full(m, np.nan), "solver_error")
    if prob.status not in ("optimal", "optimal_inaccurate") or t.value is None:
        # s is free: an infeasible LP means W t = −w has no solution at all (rank)
        return LpResult(-float("inf"), np.full(m, np.nan), str(prob.status))
    return LpResult(
        float(s.value),  # type: ignore[arg-type]
        np.asarray(t.value, dtype=float),
        str(prob.status),
    )


def qp_reference(
    W: Array, wrench: Array, t_min: Array, t_max: Array, h: Array, r: Array
) -> tuple[Array | None, str]:
    """min ½ Σ h_i (t_i − r_i)² s.t. W t = −w, bounds (clarabel); (t or None, status)."""
    import cvxpy as cp  # noqa: PLC0415 - optional or heavy, loaded on first use

    if not is_finite(W, wrench, t_min, t_max, h, r):  # cvxpy raises ValueError on inf / NaN
        return None, "non_finite_input"
    t = cp.Variable(W.shape[1])
    obj = 0.5 * cp.sum(cp.multiply(h, cp.square(t - r)))  # type: ignore[attr-defined]
    prob = cp.Problem(cp.Minimize(obj), [W @ t == -wrench, t >= t_min, t <= t_max])
    try:
        prob.solve(solver=cp.CLARABEL)
    except (cp.SolverError, ValueError, ArithmeticError):
        return None, "solver_error"
    if t.value is None:
        return None, str(prob.status)
    return np.asarray(t.value, dtype=float), str(prob.status)


class ParametricSelection:
    """A cvxpy problem built once with Parameters for the per-cycle data (W, w, target).

    Selects the feasible tensions closest to a target (e.g. the polygon barycenter) — the
    reference the benchmark times against the polygon path.
    """

    def __init__(self, m: int, n: int) -> None:
        import cvxpy as cp  # noqa: PLC0415 - optional or heavy, loaded on first use

        self._cp = cp
        self.W = cp.Parameter((n, m))
        self.w = cp.Parameter(n)
        self.target = cp.Parameter(m)
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        self.t = cp.Variable(m)
        self.prob = cp.Problem(
            cp.Minimize(cp.sum_squares(self.t - self.target)),  # type: ignore[attr-defined]
            [self.W @ self.t == -self.w, self.t >= self.lo, self.t <= self.hi],
        )

    def solve(self, W: Array, w: Array, target: Array, lo: Array, hi: Array) -> Array | None:
        if not is_finite(W, w, target, lo, hi):
            return None
        self.W.value, self.w.value, self.target.value = W, w, target
        self.lo.value, self.hi.value = lo, hi
        self.prob.solve(solver=self._cp.CLARABEL)
        return None if self.t.value is None else np.asarray(self.t.value, dtype=float)


__all__ = ["LpResult", "ParametricSelection", "lp_margin", "qp_reference"]
