"""Compiled (numba) margins of redundancy-2 robots: geometry, basis solve and candidates per pose.

The same computation as the numpy path of :mod:`solvers.workspace.feasibility`
(``models.kinematics`` geometry → ``_solution_space`` LU fast path → ``_candidates_r2`` /
``_candidates_r2_closure``), fused into one loop over poses so that nothing of size
(N, 6, m) or (56, N) is ever written to memory:

1. the cable directions u_i and W's columns [u_i ; (R b_i) × u_i] at the pose (model I from the
   differences A_i − p − R b_i; model II the swivel-pulley tangent point, as
   ``models.kinematics._pulley_geometry``, its tangent angle by the angle-sum formulas, no
   trigonometric call), restricted to the robot's wrench rows;
2. W_B X = [W_N, b, G] for the first d cables as basis (Gaussian elimination with partial
   pivoting, d × d), null-space rows n_i = [−X_i ; I_2] and t_p = [X_b ; 0];
3. the C(m, 3) dual candidates in the symmetric form (finite t_max) or the one-sided form
   (t_max = ∞), in the order and grouping of the numpy path.

A pose the numpy path would treat differently is not decided here but flagged
(``fallback[k] = True``): a cable shorter than the short-cable tolerance
(``models.kinematics.short_cable_tolerance``) or, in model II, an anchor on a swivel axis;
anything non-finite; a singular or poorly conditioned basis (|X| ≥ ``BASIS_GROWTH``). The caller
evaluates those poses with the reference path (QR basis, per-pose LP), so the margins agree with
it to rounding (≈ 1e-12 relative; the feasible sets are the same).

Shapes: points (n, 3) [m] (pose k: see ``outer`` in :func:`margins_r2`); Rb (K, m, 3) [m] the
rotated anchors R b_i of each orientation row; bw (K, d) [N, N·m] and G (K, d, g) the wrench set
of each orientation row (gravity, boxes: they depend on the orientation only); A (m, 3) exit
points, axes (m, 3) swivel axes, radius (m,) [m]; rows (d,) the wrench rows; lo, hi (m,) [N].

All functions are ``@njit(cache=True, nogil=True)`` with IEEE semantics (``fastmath`` off);
compiled code is cached in ``__pycache__`` (:func:`warmup` loads it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
F = TypeVar("F", bound=Callable[..., Any])

BASIS_GROWTH = 1e6  # as feasibility.BASIS_GROWTH (checked equal in the tests)
MIN_CABLE_LENGTH = 1e-6  # as models.kinematics (checked equal in the tests)
LENGTH_REL_TOL = 1e-9
AXIS_TOL = 1e-12  # model II: |B − A| off the swivel axis below this -> reference path


def jit(fn: F) -> F:
    return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)  # type: ignore[return-value]


@jit
def _columns(
    p0: float,
    p1: float,
    p2: float,
    Rb: Array,
    A: Array,
    axes: Array,
    radius: Array,
    pulleys: bool,
    rows: Any,
    W6: Array,
    W: Array,
    tol: float,
) -> bool:
    """W (d, m) at position p and rotated anchors Rb (m, 3); W6 (6,) scratch. False: a cable
    shorter than ``tol``, an anchor on a swivel axis or a non-finite entry (reference path)."""
    m = A.shape[0]
    d = rows.shape[0]
    for i in range(m):
        b0, b1, b2 = Rb[i, 0], Rb[i, 1], Rb[i, 2]
        if not pulleys:
            n0 = A[i, 0] - p0 - b0
            n1 = A[i, 1] - p1 - b1
            n2 = A[i, 2] - p2 - b2
            length = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            if not length > tol:
                return False
            u0, u1, u2 = n0 / length, n1 / length, n2 / length
        else:
            w0, w1, w2 = axes[i, 0], axes[i, 1], axes[i, 2]
            r = radius[i]
            B0, B1, B2 = p0 + b0, p1 + b1, p2 + b2
            d0, d1, d2 = B0 - A[i, 0], B1 - A[i, 1], B2 - A[i, 2]
            dw = d0 * w0 + d1 * w1 + d2 * w2
            q0, q1, q2 = d0 - dw * w0, d1 - dw * w1, d2 - dw * w2
            h = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if not h > AXIS_TOL:
                return False
            x0, x1, x2 = q0 / h, q1 / h, q2 / h
            du = h - r
            D2 = du * du + dw * dw
            free = math.sqrt(max(D2 - r * r, 0.0))
            if not free > tol:
                return False
            # φ = atan2(d_w, d_u) + arccos(r / D), by the angle sum (no trigonometric call):
            # cos φ = (d_u r − d_w f) / D², sin φ = (d_w r + d_u f) / D², f = √(D² − r²)
            cphi = (du * r - dw * free) / D2
            sphi = (dw * r + du * free) / D2
            t0 = (A[i, 0] + r * x0) + r * (cphi * x0 + sphi * w0)
            t1 = (A[i, 1] + r * x1) + r * (cphi * x1 + sphi * w1)
            t2 = (A[i, 2] + r * x2) + r * (cphi * x2 + sphi * w2)
            u0, u1, u2 = (t0 - B0) / free, (t1 - B1) / free, (t2 - B2) / free
        W6[0], W6[1], W6[2] = u0, u1, u2
        W6[3] = b1 * u2 - b2 * u1
        W6[4] = b2 * u0 - b0 * u2
        W6[5] = b0 * u1 - b1 * u0
        for k in range(d):
            v = W6[rows[k]]
            if not math.isfinite(v):
                return False
            W[k, i] = v
    return True


@jit
def _basis_solve(W: Array, bw: Array, G: Array, M: Array, X: Array) -> bool:
    """X (d, 2 + 1 + g) = W_B⁻¹ [W_N, b, G] with W_B = W[:, :d]; M (d, d) scratch. False if
    W_B is singular or the solution exceeds BASIS_GROWTH (the reference path decides)."""
    d, m = W.shape
    r = m - d
    g = G.shape[1]
    k = X.shape[1]
    for i in range(d):
        for j in range(d):
            M[i, j] = W[i, j]
        for j in range(r):
            X[i, j] = W[i, d + j]
        X[i, r] = bw[i]
        for j in range(g):
            X[i, r + 1 + j] = G[i, j]
    for c in range(d):
        p = c
        big = abs(M[c, c])
        for q in range(c + 1, d):
            v = abs(M[q, c])
            if v > big:
                big = v
                p = q
        if not big > 0.0:
            return False
        if p != c:
            for j in range(d):
                M[c, j], M[p, j] = M[p, j], M[c, j]
            for j in range(k):
                X[c, j], X[p, j] = X[p, j], X[c, j]
        piv = M[c, c]
        for q in range(c + 1, d):
            f = M[q, c] / piv
            if f != 0.0:
                for j in range(c + 1, d):
                    M[q, j] -= f * M[c, j]
                for j in range(k):
                    X[q, j] -= f * X[c, j]
    for c in range(d - 1, -1, -1):
        piv = M[c, c]
        for j in range(k):
            s = X[c, j]
            for q in range(c + 1, d):
                s -= M[c, q] * X[q, j]
            X[c, j] = s / piv
    for i in range(d):
        for j in range(k):
            if not abs(X[i, j]) < BASIS_GROWTH:  # also False for NaN
                return False
    return True


@jit
def _margin_symmetric(
    X: Array,
    m: int,
    lo: Array,
    hi: Array,
    uniform: bool,
    n0: Array,
    n1: Array,
    u: Array,
    pg: Array,
    cross: Array,
    S: Array,
    num: Array,
) -> float:
    """s* of one pose, finite t_max (``feasibility._candidates_r2`` for one column)."""
    d = X.shape[0]
    g = pg.shape[1]
    for i in range(m):
        if i < d:
            n0[i], n1[i] = -X[i, 0], -X[i, 1]
            tp = X[i, 2]
            for j in range(g):
                pg[i, j] = X[i, 3 + j]
        else:
            n0[i] = 1.0 if i == d else 0.0
            n1[i] = 1.0 if i == d + 1 else 0.0
            tp = 0.0
            for j in range(g):
                pg[i, j] = 0.0
        u[i] = tp - 0.5 * (lo[i] + hi[i])
    for i in range(m):
        for j in range(i + 1, m):
            cross[i, j] = n0[i] * n1[j] - n1[i] * n0[j]
    rho0 = hi[0] - lo[0]
    c = 0
    top = 0.0
    for i in range(m):
        for j in range(i + 1, m):
            for L in range(j + 1, m):
                a0, b0, c0 = cross[j, L], cross[i, L], cross[i, j]
                dev = a0 * u[i]
                dev -= b0 * u[j]
                dev += c0 * u[L]
                dev = abs(dev)
                wa, wb, wc = abs(a0), abs(b0), abs(c0)
                s = wa + wb
                s += wc
                if uniform:
                    v = s * (0.5 * rho0)
                else:
                    v = wa * (0.5 * (hi[i] - lo[i]))
                    v += wb * (0.5 * (hi[j] - lo[j]))
                    v += wc * (0.5 * (hi[L] - lo[L]))
                v -= dev
                for q in range(g):
                    grad = a0 * pg[i, q]
                    grad -= b0 * pg[j, q]
                    grad += c0 * pg[L, q]
                    v -= abs(grad)
                S[c] = s
                num[c] = v
                top = max(top, s)
                c += 1
    best = math.inf
    for k in range(c):
        if top * 1e-12 < S[k]:
            best = min(best, num[k] / S[k])
    half = math.inf
    for i in range(m):
        half = min(half, hi[i] - lo[i])
    return min(best, half / 2.0)


@jit
def _margin_closure(
    X: Array,
    m: int,
    lo: Array,
    n0: Array,
    n1: Array,
    u: Array,
    pg: Array,
    cross: Array,
    S: Array,
    num: Array,
) -> float:
    """s* of one pose, t_max = ∞ (``feasibility._candidates_r2_closure`` for one column)."""
    d = X.shape[0]
    g = pg.shape[1]
    for i in range(m):
        if i < d:
            n0[i], n1[i] = -X[i, 0], -X[i, 1]
            tp = X[i, 2]
            for j in range(g):
                pg[i, j] = X[i, 3 + j]
        else:
            n0[i] = 1.0 if i == d else 0.0
            n1[i] = 1.0 if i == d + 1 else 0.0
            tp = 0.0
            for j in range(g):
                pg[i, j] = 0.0
        u[i] = tp - lo[i]
    for i in range(m):
        for j in range(i + 1, m):
            cross[i, j] = n0[i] * n1[j] - n1[i] * n0[j]
    c = 0
    top = 0.0
    for i in range(m):
        for j in range(i + 1, m):
            for L in range(j + 1, m):
                a0, b0, c0 = cross[j, L], -cross[i, L], cross[i, j]
                s = abs(a0) + abs(b0) + abs(c0)
                top = max(top, s)
                pos = a0 >= 0 and b0 >= 0 and c0 >= 0
                neg = a0 <= 0 and b0 <= 0 and c0 <= 0
                if pos or neg:
                    v = a0 * u[i] + b0 * u[j] + c0 * u[L]
                    if neg:
                        v = -v
                    for q in range(g):
                        v -= abs(a0 * pg[i, q] + b0 * pg[j, q] + c0 * pg[L, q])
                    S[c] = s
                else:
                    v = math.inf
                    S[c] = -1.0  # not a dual-feasible support
                num[c] = v
                c += 1
    best = math.inf
    for k in range(c):
        if top * 1e-12 < S[k]:
            best = min(best, num[k] / S[k])
    return best


@jit
def margins_r2(
    points: Array,
    outer: bool,
    Rb: Array,
    bw: Array,
    G: Array,
    A: Array,
    axes: Array,
    radius: Array,
    pulleys: bool,
    rows: Any,
    lo: Array,
    hi: Array,
    closure: bool,
    margin: Array,
    fallback: Any,
) -> int:
    """Fill margin (N,) [N] and fallback (N,) bool (module docstring); returns the number of
    fallback poses (their margin is left NaN). ``outer``: pose k is point k % n at orientation
    row k // n (N = n K, orientation-major); else pose k is point k at orientation row k
    (N = n = K)."""
    n = points.shape[0]
    N = n * Rb.shape[0] if outer else n
    m = A.shape[0]
    d = rows.shape[0]
    g = G.shape[2]
    ext = 0.0
    for i in range(m):
        for c in range(3):
            ext = max(ext, abs(A[i, c]))
    uniform = True
    for i in range(m):
        if hi[i] - lo[i] != hi[0] - lo[0]:
            uniform = False
    W6 = np.empty(6)
    W = np.empty((d, m))
    M = np.empty((d, d))
    X = np.empty((d, m - d + 1 + g))
    n0, n1, u = np.empty(m), np.empty(m), np.empty(m)
    pg = np.empty((m, g))
    cross = np.empty((m, m))
    n_sub = m * (m - 1) * (m - 2) // 6
    S, num = np.empty(n_sub), np.empty(n_sub)
    bad = 0
    for k in range(N):
        if outer:
            o, pt = k // n, k % n
        else:
            o, pt = k, k
        p0, p1, p2 = points[pt, 0], points[pt, 1], points[pt, 2]
        tol = MIN_CABLE_LENGTH + LENGTH_REL_TOL * max(ext, max(abs(p0), abs(p1), abs(p2)))
        ok = (
            math.isfinite(p0)
            and math.isfinite(p1)
            and math.isfinite(p2)
            and _columns(p0, p1, p2, Rb[o], A, axes, radius, pulleys, rows, W6, W, tol)
        )
        if ok:
            for i in range(d):
                if not math.isfinite(bw[o, i]):
                    ok = False
                for j in range(g):
                    if not math.isfinite(G[o, i, j]):
                        ok = False
        if ok:
            ok = _basis_solve(W, bw[o], G[o], M, X)
        if not ok:
            fallback[k] = True
            margin[k] = math.nan
            bad += 1
            continue
        fallback[k] = False
        if closure:
            margin[k] = _margin_closure(X, m, lo, n0, n1, u, pg, cross, S, num)
        else:
            margin[k] = _margin_symmetric(X, m, lo, hi, uniform, n0, n1, u, pg, cross, S, num)
    return bad


def warmup() -> None:
    """Compile (or load from the cache) :func:`margins_r2` for both models and both forms."""
    A = np.array(
        [
            [1.0, 1, 1],
            [-1, 1, 1],
            [-1, -1, 1],
            [1, -1, 1],
            [1, 1, -1],
            [-1, 1, -1],
            [-1, -1, -1],
            [1, -1, -1],
        ]
    )
    Rb = np.zeros((1, 8, 3))
    rows = np.arange(6, dtype=np.intp)
    out, flags = np.empty(1), np.zeros(1, dtype=np.bool_)
    for pulleys in (False, True):
        for closure in (False, True):
            margins_r2(
                np.zeros((1, 3)),
                True,
                Rb,
                np.zeros((1, 6)),
                np.zeros((1, 6, 0)),
                A,
                np.tile([0.0, 0.0, 1.0], (8, 1)),
                np.zeros(8),
                pulleys,
                rows,
                np.zeros(8),
                np.full(8, np.inf if closure else 1.0),
                closure,
                out,
                flags,
            )


__all__ = ["BASIS_GROWTH", "margins_r2", "warmup"]
