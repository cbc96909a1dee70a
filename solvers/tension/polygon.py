"""Feasible polygon of a redundancy-2 tension distribution (Eq. 4.11–4.12, Gouttefarde 2015).

All solutions of W t = −w are t(λ) = t_p + N λ with t_p a particular solution and N (m, 2) a
basis of null(W). The bounds t_min ≤ t(λ) ≤ t_max are 2m half-planes in λ; their intersection
is the feasible polygon. It is computed by clipping a box that strictly contains the polygon
with each half-plane in turn (Sutherland–Hodgman): exactly 2m clipping passes, each linear in
the current number of corners (≤ 2m), so the time is finite and bounded, with no iteration cap.

Each edge carries the label of the bound that created it, so each corner knows its two
active bounds. The 2-D work is plain Python floats (the arrays are tiny; numpy call overhead
would dominate). The barycenter is the area centroid (shoelace formula), which is affine
invariant: its tensions do not depend on the choice of t_p or N.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from solvers.tension.linalg import cond, numerical_rank, solve, svd
from solvers.tension.result import Polygon

Array = npt.NDArray[np.float64]

BOX_LABEL = 1 << 30  # label of the initial box edges (never survives for a bounded polygon)


def null_space(W: Array) -> tuple[Array, Array, Array, int]:
    """SVD of W (6, m): returns (U, s, Vt, rank)."""
    U, s, Vt = svd(W)
    return U, s, Vt, numerical_rank(s)


def particular_and_basis(W: Array, wrench: Array) -> tuple[Array, Array, int]:
    """Minimum-norm particular solution t_p = −W⁺ w and an orthonormal null basis (m, m − rank)."""
    U, s, Vt, rank = null_space(W)
    coeff = (U[:, :rank].T @ wrench) / s[:rank]
    t_p = -(Vt[:rank].T @ coeff)
    return t_p, Vt[rank:].T.copy(), rank


def clip_polygon(
    a1: list[float],
    a2: list[float],
    b: list[float],
    labels: list[int],
    bound: float,
    tol: float,
    box: tuple[float, float, float, float, list[int]] | None = None,
) -> tuple[list[float], list[float], list[int]]:
    """Intersect the box [−bound, bound]² (or ``box`` = (x0, x1, y0, y1, edge labels)) with
    the half-planes a1 x + a2 y ≤ b.

    Returns the corners (xs, ys) counter-clockwise and, for each corner k, the label of the
    edge leaving it (k → k+1). Points within ``tol`` of a line count as inside.
    """
    if box is None:
        xs = [-bound, bound, bound, -bound]
        ys = [-bound, -bound, bound, bound]
        ls = [BOX_LABEL, BOX_LABEL, BOX_LABEL, BOX_LABEL]
    else:
        x0, x1, y0, y1, ls = box
        if x0 > x1 + tol or y0 > y1 + tol:
            return [], [], []
        xs = [x0, x1, x1, x0]
        ys = [y0, y0, y1, y1]
        ls = list(ls)
    for c1, c2, cb, lab in zip(a1, a2, b, labels):
        if not xs:
            break
        s = [c1 * x + c2 * y - cb for x, y in zip(xs, ys)]
        if max(s) <= tol:
            continue  # the whole polygon satisfies this bound
        nx: list[float] = []
        ny: list[float] = []
        nl: list[int] = []
        for x, y, lk, sc, xn, yn, sn in zip(
            xs, ys, ls, s, xs[1:] + xs[:1], ys[1:] + ys[:1], s[1:] + s[:1]
        ):
            if sc <= tol:
                nx.append(x)
                ny.append(y)
                if sn > tol:
                    if sc < 0.0:
                        tau = sc / (sc - sn)
                        nl.append(lk)
                        nx.append(x + tau * (xn - x))
                        ny.append(y + tau * (yn - y))
                    nl.append(lab)
                else:
                    nl.append(lk)
            elif sn < 0.0:  # entering: sc > tol ≥ 0 > sn
                tau = sc / (sc - sn)
                nx.append(x + tau * (xn - x))
                ny.append(y + tau * (yn - y))
                nl.append(lk)
        xs, ys, ls = nx, ny, nl
    return _dedupe(xs, ys, ls, tol)


def _dedupe(
    xs: list[float], ys: list[float], ls: list[int], tol: float
) -> tuple[list[float], list[float], list[int]]:
    """Merge consecutive corners closer than tol (a corner keeps the label of its last copy)."""
    n = len(xs)
    if n <= 1:
        return xs, ys, ls
    ox: list[float] = []
    oy: list[float] = []
    ol: list[int] = []
    for k in range(n):
        if ox and abs(xs[k] - ox[-1]) <= tol and abs(ys[k] - oy[-1]) <= tol:
            ol[-1] = ls[k]
            continue
        ox.append(xs[k])
        oy.append(ys[k])
        ol.append(ls[k])
    while len(ox) > 1 and abs(ox[0] - ox[-1]) <= tol and abs(oy[0] - oy[-1]) <= tol:
        ox.pop()
        oy.pop()
        ol[0] = ol.pop() if len(ol) > 1 else ol[0]
    return ox, oy, ol


def centroid(xs: list[float], ys: list[float]) -> tuple[float, float, float]:
    """Area and area centroid (shoelace) of a simple polygon; for area 0, the midpoint of the
    two extreme corners. Plain loops over indices: the kernel compiles this very function."""
    n = len(xs)
    if n == 0:
        return 0.0, math.nan, math.nan
    x0, y0 = xs[0], ys[0]  # shift for accuracy
    a2 = cx = cy = 0.0
    xmin = xmax = x0
    ymin = ymax = y0
    for k in range(n):
        k1 = k + 1 if k + 1 < n else 0
        xk, yk = xs[k] - x0, ys[k] - y0
        xn, yn = xs[k1] - x0, ys[k1] - y0
        cr = xk * yn - xn * yk
        a2 += cr
        cx += (xk + xn) * cr
        cy += (yk + yn) * cr
        xmin, xmax = min(xmin, xs[k]), max(xmax, xs[k])
        ymin, ymax = min(ymin, ys[k]), max(ymax, ys[k])
    span = max(xmax - xmin, ymax - ymin)
    if abs(a2) <= 1e-14 * max(span * span, 1e-300) or n < 3:
        # point or segment: midpoint of the extreme corners (the first farthest corner from
        # corner 0, then the first farthest from that one)
        i = 0
        best = -1.0
        for k in range(n):
            dd = (xs[k] - x0) ** 2 + (ys[k] - y0) ** 2
            if dd > best:
                best, i = dd, k
        j = 0
        best = -1.0
        for k in range(n):
            dd = (xs[k] - xs[i]) ** 2 + (ys[k] - ys[i]) ** 2
            if dd > best:
                best, j = dd, k
        return 0.0, 0.5 * (xs[i] + xs[j]), 0.5 * (ys[i] + ys[j])
    return 0.5 * abs(a2), x0 + cx / (3.0 * a2), y0 + cy / (3.0 * a2)


def polygon_from_parametrisation(
    t_p: Array, N: Array, t_min: Array, t_max: Array, *, rel_tol: float = 1e-12
) -> Polygon:
    """Feasible polygon {λ | t_min ≤ t_p + N λ ≤ t_max} for a full-rank N (m, 2)."""
    m = t_p.shape[0]
    lo = (t_min - t_p).tolist()
    hi = (t_max - t_p).tolist()
    n1 = N[:, 0].tolist()
    n2 = N[:, 1].tolist()
    scale = max(1.0, float(np.max(np.abs(t_max))), float(np.max(np.abs(t_p))))
    tol = rel_tol * scale
    # |λ| ≤ ‖t − t_p‖₂ / σ_min(N) for any t in the box
    g11, g12, g22 = (
        sum(x * x for x in n1),
        sum(x * y for x, y in zip(n1, n2)),
        sum(y * y for y in n2),
    )
    tr, det = g11 + g22, g11 * g22 - g12 * g12
    smin2 = 0.5 * (tr - math.sqrt(max(tr * tr - 4.0 * det, 0.0)))
    if smin2 <= 1e-24 * max(tr, 1e-300):
        raise InvalidInputError("null-space basis is rank deficient", field="null_basis")
    reach = math.sqrt(sum(max(abs(a), abs(c)) ** 2 for a, c in zip(lo, hi)))
    bound = 2.0 * reach / math.sqrt(smin2) + 1.0
    a1: list[float] = []
    a2: list[float] = []
    b: list[float] = []
    labels: list[int] = []
    for i in range(m):
        # upper: N_i λ ≤ t_max − t_p ; lower: −N_i λ ≤ t_p − t_min
        a1 += [n1[i], -n1[i]]
        a2 += [n2[i], -n2[i]]
        b += [hi[i], -lo[i]]
        labels += [~i, i]
    xs, ys, ls = clip_polygon(a1, a2, b, labels, bound, tol)
    return _assemble(xs, ys, ls, t_p, N, tol)


def polygon_from_partition(
    t_p: Array,
    N: Array,
    t_min: Array,
    t_max: Array,
    free: tuple[int, int],
    *,
    rel_tol: float = 1e-12,
) -> Polygon:
    """Polygon for a parametrisation whose λ are the tensions of the cables ``free``
    (N[free] = I, t_p[free] = 0): the box of their bounds is the starting polygon, so only
    the other 2(m − 2) bounds are clipped."""
    j1, j2 = free
    lo_a = t_min - t_p
    hi_a = t_max - t_p
    lo = lo_a.tolist()
    hi = hi_a.tolist()
    scale = max(1.0, float(t_max.max()), float(np.abs(t_p).max()))
    tol = rel_tol * scale
    x0, x1, y0, y1 = lo[j1], hi[j1], lo[j2], hi[j2]
    # range of N_i λ over the box: a bound the whole box satisfies can never cut the polygon,
    # so only the others are clipped, deepest cut first
    n1, n2 = N[:, 0], N[:, 1]
    vmin = np.minimum(n1 * x0, n1 * x1) + np.minimum(n2 * y0, n2 * y1)
    vmax = np.maximum(n1 * x0, n1 * x1) + np.maximum(n2 * y0, n2 * y1)
    cut_hi = (vmax - hi_a).tolist()
    cut_lo = (lo_a - vmin).tolist()
    n1l, n2l = n1.tolist(), n2.tolist()
    cand: list[tuple[float, int, bool]] = []
    for i in range(len(lo)):
        if i in (j1, j2):
            continue
        if cut_hi[i] > tol:
            cand.append((cut_hi[i], i, True))
        if cut_lo[i] > tol:
            cand.append((cut_lo[i], i, False))
    cand.sort(reverse=True)
    a1: list[float] = []
    a2: list[float] = []
    b: list[float] = []
    labels: list[int] = []
    for _, i, upper in cand:
        if upper:
            a1.append(n1l[i])
            a2.append(n2l[i])
            b.append(hi[i])
            labels.append(~i)
        else:
            a1.append(-n1l[i])
            a2.append(-n2l[i])
            b.append(-lo[i])
            labels.append(i)
    box = (x0, x1, y0, y1, [j2, ~j1, ~j2, j1])
    xs, ys, ls = clip_polygon(a1, a2, b, labels, 0.0, tol, box)
    return _assemble(xs, ys, ls, t_p, N, tol)


def partition_parametrisation(
    W: Array, wrench: Array, free: tuple[int, int], basic: npt.NDArray[np.int64]
) -> tuple[Array, Array] | None:
    """t = t_p + N λ with λ = (t_free1, t_free2): one 6×6 solve (None if ill-conditioned)."""
    m = W.shape[1]
    WB = W[:, basic]
    rhs = np.empty((W.shape[0], 3))
    rhs[:, 0] = wrench
    rhs[:, 1] = W[:, free[0]]
    rhs[:, 2] = W[:, free[1]]
    try:
        sol = solve(WB, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.abs(sol[:, 1:]) < 1e3):  # ill-conditioned: let the SVD path decide
        return None
    t_p = np.zeros(m)
    N = np.zeros((m, 2))
    t_p[basic] = -sol[:, 0]
    N[basic] = -sol[:, 1:]
    N[free[0], 0] = 1.0
    N[free[1], 1] = 1.0
    return t_p, N


def choose_free_pair(W: Array) -> tuple[tuple[int, int], npt.NDArray[np.int64]]:
    """The two cables whose removal leaves the best-conditioned square W_B (at a typical pose).

    A symmetric robot has pairs of equal condition number, which rounding (the BLAS build, the
    CPU) would rank either way; the first pair (in index order) within ``PAIR_TIE`` of the
    best is taken, so every machine chooses the same coordinates λ = (t_j1, t_j2).
    """
    m = W.shape[1]
    conds: list[tuple[float, int, int]] = []
    for i in range(m):
        for j in range(i + 1, m):
            keep = [k for k in range(m) if k != i and k != j]
            conds.append((cond(W[:, keep]), i, j))
    best = min(c for c, _, _ in conds)
    _, i, j = next(t for t in conds if t[0] <= best * (1.0 + PAIR_TIE))
    return (i, j), np.array([k for k in range(m) if k != i and k != j], dtype=np.int64)


#: relative condition-number difference below which two free pairs are a tie
PAIR_TIE = 1e-9


def _assemble(
    xs: list[float], ys: list[float], ls: list[int], t_p: Array, N: Array, tol: float
) -> Polygon:
    n = len(xs)
    m = t_p.shape[0]
    if n == 0:
        nan2 = np.full(2, np.nan)
        return Polygon(
            vertices=np.zeros((0, 2)),
            tensions=np.zeros((0, m)),
            active=np.zeros((0, 2), dtype=np.int64),
            area=0.0,
            barycenter=nan2,
            barycenter_tensions=np.full(m, np.nan),
            particular=t_p,
            null_basis=N,
            kind="empty",
        )
    area, cx, cy = centroid(xs, ys)
    V = np.array([xs, ys]).T
    active = np.array([[ls[k - 1], ls[k]] for k in range(n)], dtype=np.int64)
    kind: Literal["empty", "point", "segment", "polygon"]
    if n == 1:
        kind = "point"
    elif area == 0.0:
        kind = "segment"
    else:
        kind = "polygon"
    bc = np.array([cx, cy])
    return Polygon(
        vertices=V,
        tensions=t_p + V @ N.T,
        active=active,
        area=area,
        barycenter=bc,
        barycenter_tensions=t_p + N @ bc,
        particular=t_p,
        null_basis=N,
        kind=kind,
    )


def feasible_polygon(
    W: npt.ArrayLike,
    wrench: npt.ArrayLike,
    t_min: npt.ArrayLike,
    t_max: npt.ArrayLike,
    *,
    null_basis: npt.ArrayLike | None = None,
    particular: npt.ArrayLike | None = None,
) -> Polygon:
    """Feasible set of redundancy-2 tension distributions (Gouttefarde 2015).

    Args:
        W: (n, m) wrench matrix of rank n = m − 2 (columns [u_i; (R b_i) × u_i]).
        wrench: (n,) wrench to balance w [N, N·m]; solutions satisfy W t = −w.
        t_min, t_max: (m,) or scalar tension bounds [N].
        null_basis: optional (m, 2) basis of null(W) (default: orthonormal, from the SVD).
        particular: optional (m,) particular solution (default: −W⁺ w).
    Returns:
        :class:`Polygon` (kind "empty" if no feasible tension exists).
    Raises:
        InvalidInputError: wrong shapes, non-finite values, or rank(W) ≠ m − 2.
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(wrench, dtype=float)
    if W.ndim != 2 or w.shape != (W.shape[0],):
        raise InvalidInputError(f"W {W.shape} and wrench {w.shape} do not match", field="wrench")
    m = W.shape[1]
    lo = np.broadcast_to(np.asarray(t_min, dtype=float), (m,)).astype(float)
    hi = np.broadcast_to(np.asarray(t_max, dtype=float), (m,)).astype(float)
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(w))):
        raise InvalidInputError("must be finite", field="wrench")
    if np.any(lo > hi):
        raise InvalidInputError("t_min must not exceed t_max", field="t_min")
    if null_basis is None or particular is None:
        t_p, N, rank = particular_and_basis(W, w)
        if rank != m - 2:
            raise InvalidInputError(
                f"feasible polygon needs rank(W) = m − 2 = {m - 2}, got {rank}", field="W"
            )
    if particular is not None:
        t_p = np.asarray(particular, dtype=float)
    if null_basis is not None:
        N = np.asarray(null_basis, dtype=float)
        if N.shape != (m, 2):
            raise InvalidInputError(f"expected (m, 2) = ({m}, 2), got {N.shape}", "null_basis")
    return polygon_from_parametrisation(t_p, N, lo, hi)


def project_onto_polygon(poly: Polygon, lam: Array) -> Array:
    """Closest point of the polygon to λ (Euclidean in λ); λ itself if inside."""
    V = poly.vertices
    n = V.shape[0]
    if n == 0:
        return np.full(2, np.nan)
    if n == 1:
        return V[0].copy()
    x, y = float(lam[0]), float(lam[1])
    inside = n >= 3
    best = (math.inf, x, y)
    for k in range(n):
        ax, ay = V[k]
        bx, by = V[(k + 1) % n]
        ex, ey = bx - ax, by - ay
        if (ex * (y - ay) - ey * (x - ax)) < 0.0:
            inside = False
        ee = ex * ex + ey * ey
        tau = 0.0 if ee == 0.0 else min(1.0, max(0.0, ((x - ax) * ex + (y - ay) * ey) / ee))
        px, py = ax + tau * ex, ay + tau * ey
        d2 = (px - x) ** 2 + (py - y) ** 2
        if d2 < best[0]:
            best = (d2, px, py)
    if inside:
        return np.array([x, y])
    return np.array([best[1], best[2]])


__all__ = [
    "centroid",
    "choose_free_pair",
    "partition_parametrisation",
    "polygon_from_partition",
    "clip_polygon",
    "feasible_polygon",
    "particular_and_basis",
    "polygon_from_parametrisation",
    "project_onto_polygon",
]
