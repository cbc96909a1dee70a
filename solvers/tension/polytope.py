"""Feasible set of a tension distribution at any redundancy r = m − d.

All solutions of W t = −w (W (d, m) of rank d) are t(λ) = t_p + N λ with N (m, r) a basis of
null(W); the bounds make the feasible set

    P = {λ ∈ ℝʳ | t_min ≤ t_p + N λ ≤ t_max},

a bounded convex polytope (N has full column rank and t lives in a box). At r = 2 it is the
polygon of :mod:`solvers.tension.polygon` (unchanged, the compiled kernel's path); this module
serves r = 1 (an interval) and 3 ≤ r ≤ :data:`MAX_REDUNDANCY`, and is also a second,
independent route at r = 2 that the tests compare with the polygon.

Vertices by enumeration. A vertex of P has r linearly independent active bounds, one per
cable of some r-subset S (both bounds of one cable are parallel). For each of the C(m, r)
subsets the r × r system N_S λ = c is solved for all 2ʳ choices of lower / upper bounds at once
(one batched inverse per subset: the matrix is the same, only the right-hand side changes); the
solutions inside all bounds (within the bound tolerance) are the vertices, deduplicated. The
cost is fixed and finite — C(m, r)·2ʳ candidates, 672 at r = 3 (9 cables), 3360 at r = 4
(10 cables) — with no LP and no iteration; it grows combinatorially above r = 4 (C(11, 5)·2⁵ =
14 784, and qhull's hull in 5–6 dimensions takes tens to hundreds of ms), which is why
larger redundancies are refused (:class:`models.errors.UnsupportedError`, via
:func:`check_redundancy`) and left to the QP / LP methods.

Barycenter = volume centroid, exact: the vertices' affine hull is found by an SVD of the
vertex cloud *in tension space* (t_p + N V: basis independent, so "flat" means the same for
every basis); in the hull's k coordinates qhull (scipy ConvexHull, always triangulated)
returns the boundary as (k − 1)-simplices, and the cones from the vertex mean c₀ to those
simplices triangulate P: centroid = Σ vol_s (c₀ + Σ_{v ∈ s} v)/(k + 1) / Σ vol_s. The weights
are volumes in the hull coordinates but the points combined are the original vertices, so
the barycenter is a convex combination of vertices: inside P up to rounding even when P is a
thin sliver. k = 1 gives the midpoint of the extreme vertices, k = 0 the point. The volume
centroid is affine invariant, so the barycenter's tensions do not depend on t_p or N (tested
with a random invertible change of basis).

Kinds: "empty" (no vertex), "point" (k = 0), "flat" (0 < k < r: e.g. a cable with
t_min = t_max, or a wrench on the workspace boundary; answered as DEGENERATE), "full" (k = r).

Faces for display and for clients that draw the set (:func:`facets`, :func:`active_bounds`):
a bound is active at a vertex when the vertex's tension lies within the bound tolerance of
it; a bound is a facet when the vertices where it is active span a face of dimension
k − 1 (an end point of a segment, an edge of a polygon, a polygon face of a 3-D polytope).
No hull is needed: the labels come from the bounds themselves.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy.spatial import ConvexHull, QhullError

from models.errors import InvalidInputError, UnsupportedError
from solvers.tension.linalg import require_finite, svd
from solvers.tension.verdict import bound_tolerance, verdict_band

Array = npt.NDArray[np.float64]
Kind = Literal["empty", "point", "flat", "full"]

#: largest redundancy served by the polytope methods (vertex enumeration + exact centroid)
MAX_REDUNDANCY = 4


@dataclass(frozen=True, eq=False)
class Polytope:
    """Feasible set {λ | t_min ≤ t_p + N λ ≤ t_max} of a redundancy-r distribution.

    vertices (k, r)          λ at the vertices [null-space coordinates]
    tensions (k, m)          t at the vertices [N]
    dimension                affine dimension of the set (−1 empty, 0 point … r full)
    volume                   its volume in its own affine hull, in λ coordinates (basis
                             dependent; a length at dimension 1, 0 for a point) [N^dimension]
    barycenter (r,)          volume centroid in λ (NaN when empty)
    barycenter_tensions (m,) t at the barycenter [N] (basis independent)
    particular (m,)          t_p with W t_p = −w [N]
    null_basis (m, r)        N, a basis of null(W)
    lower, upper (m,)        the tension bounds t_min, t_max [N]
    kind                     "empty" | "point" | "flat" | "full" (module doc)
    """

    vertices: Array
    tensions: Array
    dimension: int
    volume: float
    barycenter: Array
    barycenter_tensions: Array
    particular: Array
    null_basis: Array
    lower: Array
    upper: Array
    kind: Kind

    @property
    def is_empty(self) -> bool:
        return self.kind == "empty"

    @property
    def redundancy(self) -> int:
        return int(self.null_basis.shape[1])

    def tensions_at(self, lam: npt.ArrayLike) -> Array:
        """t(λ) (..., m) for λ (..., r)."""
        return self.particular + np.asarray(lam, dtype=float) @ self.null_basis.T

    def halfspaces(self) -> tuple[Array, Array]:
        """(A (2m, r), b (2m,)) with P = {λ | A λ ≤ b}: upper bounds, then lower bounds."""
        N, t_p = self.null_basis, self.particular
        return np.vstack([N, -N]), np.concatenate([self.upper - t_p, t_p - self.lower])

    def contains(self, lam: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Points λ (n, r) inside P within the bound tolerance (n,)."""
        T = self.tensions_at(np.atleast_2d(np.asarray(lam, dtype=float)))
        tol = bound_tolerance(float(np.max(np.abs(self.upper))))
        return np.asarray(np.all((self.lower - tol <= T) & (self.upper + tol >= T), axis=1))

    def project(self, lam: Array) -> Array:
        """Closest point of P to λ (r,) in tension space (min ‖N (x − λ)‖₂), λ if inside.

        A dense proxsuite QP in r variables with the m two-sided bounds; its answer is then
        pulled along the segment towards the barycenter until every bound holds exactly.
        """
        if self.is_empty or bool(self.contains(lam)[0]):
            return lam
        import proxsuite  # noqa: PLC0415 - optional or heavy, loaded on first use

        N, t_p = self.null_basis, self.particular
        r = N.shape[1]
        require_finite(lam, what="projection target")
        H = np.ascontiguousarray(N.T @ N)
        qp = proxsuite.proxqp.dense.QP(r, 0, N.shape[0], False)
        try:
            qp.settings.eps_abs = 1e-10
            qp.settings.verbose = False
            qp.init(
                H,
                np.ascontiguousarray(-(H @ lam)),
                None,
                None,
                np.ascontiguousarray(N),
                np.ascontiguousarray(self.lower - t_p),
                np.ascontiguousarray(self.upper - t_p),
            )
            qp.solve()
            x = np.array(qp.results.x, dtype=float)
        finally:
            # not left to a traceback's frame: a proxsuite object alive at interpreter exit
            # is reported by nanobind as a leak
            del qp
        if x.shape != lam.shape or not np.all(np.isfinite(x)):
            return self.barycenter.copy()
        return _pull_inside(*self.halfspaces(), x, self.barycenter)


def check_redundancy(r: int, method: str) -> None:
    """UnsupportedError unless 1 ≤ r ≤ MAX_REDUNDANCY (r = 2 is the polygon's)."""
    if r < 1:
        raise UnsupportedError(
            f"method '{method}' selects within the set of redundant tensions, but redundancy "
            f"is {r}: there is at most one solution (use pseudo_inverse, a QP or "
            "lp_feasibility)",
            field="method",
        )
    if r > MAX_REDUNDANCY:
        raise UnsupportedError(
            f"method '{method}' needs the vertices of the feasible polytope; at redundancy {r} "
            f"their enumeration (C(m, r)·2^r candidates) and the exact centroid leave the "
            f"control cycle (served up to redundancy {MAX_REDUNDANCY}): use qp_min_norm, "
            "qp_reference, qp_stiffness or lp_feasibility",
            field="method",
        )


@functools.cache
def _subsets(m: int, r: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """All r-subsets of the m cables (C, r) and all 2ʳ lower/upper patterns (2ʳ, r)."""
    subsets = np.array(list(itertools.combinations(range(m), r)), dtype=np.int64)
    patterns = np.array(list(itertools.product((0, 1), repeat=r)), dtype=np.int64)
    return subsets.reshape(-1, r), patterns.reshape(-1, r)


def enumerate_vertices(t_p: Array, N: Array, lo: Array, hi: Array) -> Array:
    """Vertices (k, r) of {λ | lo ≤ t_p + N λ ≤ hi}, deduplicated (module doc); (0, r) if empty.

    t_p (m,) [N]; N (m, r) full column rank; lo, hi (m,) [N].
    """
    m, r = N.shape
    require_finite(t_p, N, lo, hi, what="polytope data")
    subsets, patterns = _subsets(m, r)
    M = N[subsets]  # (C, r, r): the rows of the cables in each subset
    # skip (near-)singular subsets: |det| small against the product of the row norms
    row_norm = np.linalg.norm(N, axis=1)
    det = np.linalg.det(M)
    regular = np.abs(det) > 1e-12 * np.prod(row_norm[subsets], axis=1)
    if not bool(regular.any()):
        raise InvalidInputError("null-space basis is rank deficient", field="null_basis")
    bounds = np.stack([lo - t_p, hi - t_p])  # (2, m): c = bound − t_p per cable
    S = subsets[regular]
    rhs = bounds[patterns.T[None, :, :], S[:, :, None]]  # (C', r, 2ʳ)
    lam = np.linalg.inv(M[regular]) @ rhs  # (C', r, 2ʳ): one inverse per subset
    hi_max = float(np.max(np.abs(hi)))
    tol = bound_tolerance(hi_max)
    # |t − mid| ≤ half range + tol, with t − mid = (t_p − mid) + N λ: (C', m, 2ʳ)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) + tol
    inside = np.all(np.abs((t_p - mid)[None, :, None] + N @ lam) <= half[None, :, None], axis=1)
    lam = lam.transpose(0, 2, 1)[inside]  # (k, r)
    return _dedupe(lam, N, 0.1 * verdict_band(hi_max))


def _dedupe(lam: Array, N: Array, quantum: float) -> Array:
    """Drop vertices whose tensions coincide on a grid of ``quantum`` [N] (a degenerate vertex
    is found once per active subset); O(k log k). Two copies that straddle a grid line may
    both survive: harmless, the hull and the centroid ignore a repeated point."""
    if lam.shape[0] <= 1:
        return lam
    keys = np.round((lam @ N.T) / quantum)
    order = np.lexsort(keys.T)  # equal keys become neighbours
    ranked = keys[order]
    first = np.ones(order.shape[0], dtype=bool)
    first[1:] = np.any(ranked[1:] != ranked[:-1], axis=1)
    return lam[np.sort(order[first])]


def volume_centroid(V: Array, N: Array, band: float) -> tuple[int, float, Array]:
    """(dimension, volume, centroid (r,)) of conv(V) for vertices V (k, r) (module doc).

    The affine hull is measured in tension space (N V): a spread below ``band`` [N] counts as
    none. Raises np.linalg.LinAlgError if qhull fails on the (full-dimensional) hull.
    """
    c0 = V.mean(axis=0)
    D = V - c0
    if V.shape[0] == 1:
        return 0, 0.0, c0
    _, s, Vt = svd(D @ N.T, full_matrices=False)  # spread of the vertices in tension space
    dim = int(np.sum(s > band))
    if dim == 0:
        return 0, 0.0, c0
    # coordinates of the vertices in their affine hull (dim principal directions of t)
    basis_t = Vt[:dim]  # (dim, m), orthonormal in tension space
    Y = D @ N.T @ basis_t.T  # (k, dim) [N]
    if dim == 1:
        i, j = int(np.argmin(Y[:, 0])), int(np.argmax(Y[:, 0]))
        return 1, float(np.linalg.norm(V[j] - V[i])), 0.5 * (V[i] + V[j])
    try:
        hull = ConvexHull(Y)
    except QhullError:
        # a sliver qhull's precision checks refuse: joggled hull ("QJ") for the weights only,
        # the points combined stay the exact vertices (so the answer stays inside P)
        try:
            hull = ConvexHull(Y, qhull_options="QJ")
        except QhullError as err:
            raise np.linalg.LinAlgError(f"qhull failed on the feasible polytope: {err}") from None
    simp = hull.simplices  # (n_s, dim) triangulated boundary facets
    # cone from the vertex mean (Y = 0) to each facet simplex: |det| / dim!
    vols = np.abs(np.linalg.det(Y[simp])) / math.factorial(dim)
    total = float(vols.sum())
    if not total > 0.0:
        raise np.linalg.LinAlgError("feasible polytope has zero volume in its affine hull")
    # same weights, original vertices: a convex combination of vertices
    cone_centroids = (c0 + V[simp].sum(axis=1)) / (dim + 1)
    centroid = (vols @ cone_centroids) / total
    # volume in λ coordinates: the tension-space volume over the dim-volume scale of N
    if dim == N.shape[1]:
        total_lam = total / math.sqrt(max(float(np.linalg.det(N.T @ N)), 1e-300))
    else:
        total_lam = math.nan  # a flat set's λ-volume depends on its embedding; not needed
    return dim, total_lam, centroid


def polytope_from_parametrisation(t_p: Array, N: Array, lo: Array, hi: Array) -> Polytope:
    """Feasible polytope for t = t_p + N λ (m,), N (m, r) of full column rank; bounds (m,)."""
    m, r = N.shape
    V = enumerate_vertices(t_p, N, lo, hi)
    if V.shape[0] == 0:
        return Polytope(
            np.zeros((0, r)),
            np.zeros((0, m)),
            -1,
            0.0,
            np.full(r, np.nan),
            np.full(m, np.nan),
            t_p,
            N,
            lo,
            hi,
            "empty",
        )
    dim, volume, bc = volume_centroid(V, N, verdict_band(float(np.max(np.abs(hi)))))
    kind: Kind = "full" if dim == r else ("point" if dim == 0 else "flat")
    return Polytope(V, t_p + V @ N.T, dim, volume, bc, t_p + N @ bc, t_p, N, lo, hi, kind)


@dataclass(frozen=True)
class Facet:
    """A face of dimension k − 1 of a k-dimensional feasible set, made by one tension bound.

    bound        the bound's code: cable index i (0-based) for its lower bound, ~i (= −i − 1)
                 for its upper bound (the convention of :class:`solvers.tension.result.Polygon`)
    normal (r,)  n with n·λ ≤ offset on the set (N_i for an upper bound, −N_i for a lower one)
    offset       the right-hand side [N]
    vertices     indices of the set's vertices on the face, ascending
    """

    bound: int
    normal: Array
    offset: float
    vertices: tuple[int, ...]


def bound_label(code: int) -> str:
    """'t3=min' for code 2, 't3=max' for code ~2 (1-based cable numbers)."""
    return f"t{code + 1}=min" if code >= 0 else f"t{-code}=max"


def _active_matrix(poly: Polytope) -> npt.NDArray[np.bool_]:
    """(k, 2m) which bounds hold with equality at each vertex: upper bounds, then lower."""
    tol = bound_tolerance(float(np.max(np.abs(poly.upper))))
    T = poly.tensions
    return np.hstack([np.abs(T - poly.upper) <= tol, np.abs(T - poly.lower) <= tol])


def _code(j: int, m: int) -> int:
    """Column j of :func:`_active_matrix` as a bound code (upper bounds first)."""
    return ~j if j < m else j - m


def active_bounds(poly: Polytope) -> list[list[int]]:
    """The bound codes active at each vertex (see :class:`Facet`), in cable order."""
    m = poly.particular.shape[0]
    act = _active_matrix(poly)
    out = []
    for row in act:
        cols = [int(j) for j in np.flatnonzero(row)]
        out.append(sorted((_code(j, m) for j in cols), key=lambda c: (c if c >= 0 else ~c, c < 0)))
    return out


def facets(poly: Polytope) -> list[Facet]:
    """The facets of the set (module doc), one per distinct vertex set; [] when the set is
    empty or a point. A bound whose active vertices span less than a (k − 1)-face (it only
    touches the set at an edge or a vertex) is not a facet."""
    k = poly.dimension
    if poly.is_empty or k < 1:
        return []
    m = poly.particular.shape[0]
    A, b = poly.halfspaces()
    act = _active_matrix(poly)
    band = verdict_band(float(np.max(np.abs(poly.upper))))
    seen: set[tuple[int, ...]] = set()
    out: list[Facet] = []
    for j in range(2 * m):
        idx = tuple(int(i) for i in np.flatnonzero(act[:, j]))
        if len(idx) < k or idx in seen:
            continue
        T = poly.tensions[list(idx)]
        spread = svd(T - T.mean(axis=0), full_matrices=False)[1] if len(idx) > 1 else np.zeros(0)
        if int(np.sum(spread > band)) != k - 1:
            continue
        seen.add(idx)
        out.append(Facet(_code(j, m), A[j].copy(), float(b[j]), idx))
    return out


def _pull_inside(A: Array, b: Array, lam: Array, centre: Array) -> Array:
    """The point of the segment centre → λ closest to λ inside {A x ≤ b} (centre inside)."""
    d = lam - centre
    slack = b - A @ centre
    rate = A @ d
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = np.where(rate > 0.0, slack / rate, np.inf)
    frac = min(1.0, float(lim.min())) if lim.size else 1.0
    return np.asarray(centre + max(frac, 0.0) * d, dtype=np.float64)


__all__ = [
    "MAX_REDUNDANCY",
    "Facet",
    "Polytope",
    "active_bounds",
    "bound_label",
    "check_redundancy",
    "enumerate_vertices",
    "facets",
    "polytope_from_parametrisation",
    "volume_centroid",
]
