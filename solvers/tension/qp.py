"""Tension distribution as a QP for any redundancy (proxsuite).

    min ½ Σ h_i (t_i − r_i)²   s.t.  W t = −w,  t_min ≤ t ≤ t_max

covers min-norm (h = 1, r = 0), closest-to-reference (h = 1, r = t_ref) and the stiffness
weighted form (h_i = 1 / k_i, r = 0: the elastic energy Σ t_i² / 2 k_i).

:class:`TensionQP` holds the sizes and settings per (m, n); each call solves on a fresh
proxsuite object, started from the request's own equality-constrained minimiser (proxsuite's
EQUALITY_CONSTRAINED_INITIAL_GUESS), never from an earlier request's result: the answer and its
iteration count are a pure function of the request, the same bit for bit whatever was solved
before (tests/service/test_service_reply_rule.py replays requests in shuffled orders). A
warm start carried between requests would save a few iterations and change the last digits.

proxsuite's answer is then *polished*: with the bounds it found active held fixed, the
equality-constrained problem is solved exactly (one KKT solve), which brings ‖W t + w‖ to
rounding level; the polished point is kept if it respects the bounds, else the active set is
corrected (a few finite passes) and, failing that, the raw answer is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from solvers.tension.linalg import lstsq, require_finite
from solvers.tension.verdict import RESIDUAL_TOL

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class QpResult:
    tensions: Array
    solved: bool  # proxsuite reports SOLVED (or closest primal feasible)
    primal_infeasible: bool
    iterations: int
    status: str
    polished: bool


class TensionQP:
    """A proxsuite dense QP with box constraints for m tensions and n equality rows."""

    def __init__(
        self, m: int, n: int, *, eps_abs: float = 1e-9, max_iter: int = 100, max_iter_in: int = 300
    ) -> None:
        import proxsuite  # noqa: PLC0415 - optional or heavy, loaded on first use

        self.m, self.n = m, n
        self._px = proxsuite
        self._settings = (eps_abs, max_iter, max_iter_in)

    def _fresh(self) -> object:
        """A new proxsuite QP with this object's settings: proxsuite keeps internal state
        (proximal parameters) across ``init`` calls on one object, so the same data solved on
        a used object can differ in the last digits; a fresh one per solve cannot."""
        eps_abs, max_iter, max_iter_in = self._settings
        qp = self._px.proxqp.dense.QP(self.m, self.n, 0, True)
        s = qp.settings
        s.eps_abs = eps_abs
        s.eps_rel = 0.0
        s.max_iter = max_iter
        # bounded work per call (the defaults allow ~10⁶ inner iterations, seconds, on an
        # infeasible pose); a feasible pose converges in a few, an unconverged answer goes to
        # the verdict (LP) and the reference solver
        s.max_iter_in = max_iter_in
        s.verbose = False
        s.initial_guess = self._px.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        return qp

    def solve(
        self, W: Array, wrench: Array, t_min: Array, t_max: Array, h: Array, r: Array
    ) -> QpResult:
        px = self._px
        # bounds, weights and reference come validated from distribute(); W and w are the
        # per-pose data
        require_finite(W, wrench, what="QP data")
        H = np.ascontiguousarray(np.diag(h))
        g = np.ascontiguousarray(-h * r)
        b = np.ascontiguousarray(-wrench)
        W = np.ascontiguousarray(W)
        t_min = np.ascontiguousarray(t_min)
        t_max = np.ascontiguousarray(t_max)
        # every solve starts from the same point for the same data (the equality-constrained
        # minimiser of this request), on a fresh proxsuite object: a guess or proximal state
        # carried over from an earlier request made the answer depend on what came before
        qp: Any = self._fresh()
        qp.init(H, g, W, b, None, None, None, t_min, t_max)
        qp.solve()
        res = qp.results
        st = res.info.status
        S = px.proxqp.QPSolverOutput
        solved = st in (S.PROXQP_SOLVED, S.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE)
        t = np.array(res.x, dtype=float)
        polished = False
        if solved:
            tp = polish(W, wrench, t_min, t_max, h, r, t)
            if tp is not None:
                t, polished = tp, True
        return QpResult(
            t,
            solved,
            st == S.PROXQP_PRIMAL_INFEASIBLE,
            int(res.info.iter),
            str(st).rsplit(".", 1)[-1],
            polished,
        )


def polish(
    W: Array,
    wrench: Array,
    t_min: Array,
    t_max: Array,
    h: Array,
    r: Array,
    t: Array,
    passes: int = 4,
) -> Array | None:
    """Exact KKT solve with the active bounds of t fixed; None if no consistent active set."""
    span = float(np.max(t_max - t_min))
    tol = 1e-7 * max(span, 1.0)
    at_lo = t <= t_min + tol
    at_hi = t >= t_max - tol
    for _ in range(passes):
        fixed = at_lo | at_hi
        free = ~fixed
        tf = np.where(at_lo, t_min, np.where(at_hi, t_max, 0.0))
        Wf = W[:, free]
        if Wf.shape[1] == 0:
            return None
        hinv = 1.0 / h[free]
        rhs = Wf @ r[free] + wrench + W[:, fixed] @ tf[fixed]
        M = (Wf * hinv) @ Wf.T
        mu = lstsq(M, rhs)
        out = tf.copy()
        out[free] = r[free] - hinv * (Wf.T @ mu)
        if np.abs(W @ out + wrench).max() > RESIDUAL_TOL * max(1.0, float(np.abs(wrench).max())):
            return None
        lo_v = out < t_min - 1e-12 * span
        hi_v = out > t_max + 1e-12 * span
        if not (lo_v.any() or hi_v.any()):
            return out
        at_lo |= lo_v
        at_hi |= hi_v
    return None


__all__ = ["QpResult", "TensionQP", "polish"]
