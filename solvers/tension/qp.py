"""Tension distribution as a QP for any redundancy (proxsuite, built once, warm-started).

    min ½ Σ h_i (t_i − r_i)²   s.t.  W t = −w,  t_min ≤ t ≤ t_max

covers min-norm (h = 1, r = 0), closest-to-reference (h = 1, r = t_ref) and the stiffness
weighted form (h_i = 1 / k_i, r = 0: the elastic energy Σ t_i² / 2 k_i). The QP object is
created once per (m, n) in :class:`TensionQP` and each call updates the data and starts from
the previous result. proxsuite's answer is then *polished*: with the bounds it found active
held fixed, the equality-constrained problem is solved exactly (one KKT solve), which brings
‖W t + w‖ to rounding level; the polished point is kept if it respects the bounds, else the
active set is corrected (a few finite passes) and, failing that, the raw answer is reported.
"""

from __future__ import annotations

import atexit
import weakref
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


# Every live TensionQP, so its proxsuite object can be released before the interpreter
# finalises: one still alive then (held by a context in a thread-local or a module cache) is
# reported by nanobind as a leak at exit.
_LIVE: weakref.WeakSet[TensionQP] = weakref.WeakSet()


@atexit.register
def _release_all() -> None:
    for q in list(_LIVE):
        q.release()


class TensionQP:
    """A proxsuite dense QP with box constraints for m tensions and n equality rows."""

    def __init__(self, m: int, n: int, *, eps_abs: float = 1e-9, max_iter: int = 100,
                 max_iter_in: int = 300) -> None:
        import proxsuite

        self.m, self.n = m, n
        self._px = proxsuite
        self._settings = (eps_abs, max_iter, max_iter_in)
        self._qp: Any = None
        self._build()
        _LIVE.add(self)

    def _build(self) -> None:
        eps_abs, max_iter, max_iter_in = self._settings
        self._qp = self._px.proxqp.dense.QP(self.m, self.n, 0, True)
        s = self._qp.settings
        s.eps_abs = eps_abs
        s.eps_rel = 0.0
        s.max_iter = max_iter
        # bounded work per call (the defaults allow ~10⁶ inner iterations, seconds, on an
        # infeasible pose); a feasible pose converges in a few, an unconverged answer goes to
        # the verdict (LP) and the reference solver
        s.max_iter_in = max_iter_in
        s.verbose = False
        self._initialised = False

    def release(self) -> None:
        """Free the proxsuite object now; a later solve builds a new one."""
        self._qp = None
        self._initialised = False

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
        if self._qp is None:
            self._build()
        if not self._initialised:
            self._qp.settings.initial_guess = px.proxqp.InitialGuess.NO_INITIAL_GUESS
            self._qp.init(H, g, W, b, None, None, None, t_min, t_max)
            self._qp.solve()
            # warm start from the previous result only once a result exists
            self._qp.settings.initial_guess = (
                px.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            )
            self._initialised = True
        else:
            self._qp.update(H, g, W, b, None, None, None, t_min, t_max)
            self._qp.solve()
        res = self._qp.results
        st = res.info.status
        S = px.proxqp.QPSolverOutput
        solved = st in (S.PROXQP_SOLVED, S.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE)
        t = np.array(res.x, dtype=float)
        polished = False
        if solved:
            tp = polish(W, wrench, t_min, t_max, h, r, t)
            if tp is not None:
                t, polished = tp, True
        return QpResult(t, solved, st == S.PROXQP_PRIMAL_INFEASIBLE, int(res.info.iter),
                        str(st).rsplit(".", 1)[-1], polished)


def polish(
    W: Array, wrench: Array, t_min: Array, t_max: Array, h: Array, r: Array, t: Array,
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
