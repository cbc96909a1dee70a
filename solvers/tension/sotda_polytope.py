"""SOTDA over a feasible polytope at redundancy r ≠ 2.

f(λ) = dᵀ K(λ)⁻¹ δw with K affine in λ (:class:`AffineStiffnessR`); minimise |f| over the
polytope P among the elastically stable points (smallest eigenvalue of sym K > 0). Forms:

- corners (real-time): the vertices of P;
- grid (study): a regular grid over P's bounding box, the points inside P (and the vertices);
  R points per axis capped so that at most :data:`GRID_POINTS` are evaluated;
- exact: the global minimum over P.
  * P of dimension 1 (r = 1, or a flat set): on the segment a → b, K(s) = K(a) + s (K(b) − K(a))
    and f(s) = Σ_j c_j / (1 + s μ_j) exactly (:func:`solvers.tension.sotda.segment_candidates`):
    the candidates are the ends and the real roots of f' and f in (0, 1) — exact.
  * dimension ≥ 2: on the stable set f = xᵀ sym(K) x > 0 with x = K⁻¹ δw, so |f| = f; for a
    symmetric K (a point mass, or a rigid platform whose K_a happens to be symmetric) f is
    convex there (matrix-fractional function of an affine K), so a point satisfying the KKT
    conditions over P is the global minimum. It is found by SLSQP (scipy, analytic gradient,
    the 2m bound rows as linear constraints, variables and objective scaled) started from the
    barycenter and from the best vertex, then compared with every vertex. The KKT residual
    (non-negative multipliers of the active bounds by NNLS) and the smallest eigenvalue of
    ∇²f at the answer are reported (``kkt_residual``, ``hessian_min``): a small residual with
    ∇²f ⪰ 0 certifies a local minimum, global where f is convex. A rigid platform's K is not
    symmetric in general; the tests compare the answer with a dense sampling of P.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize, nnls

from solvers.tension.linalg import eigvalsh
from solvers.tension.polytope import Polytope
from solvers.tension.sotda import SotdaResult, best_stable, segment_candidates
from solvers.tension.stiffness_affine import AffineStiffnessR
from solvers.tension.verdict import bound_tolerance

Array = npt.NDArray[np.float64]

#: most grid points the grid form evaluates (R per axis is reduced to stay below it)
GRID_POINTS = 20_000


def _pick(
    points: Array,
    stiff: AffineStiffnessR,
    form: str,
    info: dict[str, object],
    evaluations: int | None = None,
) -> SotdaResult:
    """The best stable candidate among points (n, r)."""
    f = stiff.displacement(points)
    ev = stiff.stability(points)
    k, stable = best_stable(f, ev)
    info.setdefault("values", f)
    return SotdaResult(
        points[k].copy(),
        float(f[k]),
        evaluations or points.shape[0],
        form,
        info,
        stable,
        float(ev[k]),
    )


def corners(poly: Polytope, stiff: AffineStiffnessR) -> SotdaResult:
    """Best stable vertex (ties: first); info also carries the barycenter's value."""
    V = poly.vertices
    pts = np.vstack([V, poly.barycenter[None, :]])
    fa = stiff.displacement(pts)
    ev = stiff.stability(V)
    k, stable = best_stable(fa[:-1], ev)
    return SotdaResult(
        V[k].copy(),
        float(fa[k]),
        V.shape[0],
        "corners",
        {"corner": k, "corner_values": fa[:-1], "bm_value": float(fa[-1]), "corner_stability": ev},
        stable,
        float(ev[k]),
    )


def grid(poly: Polytope, stiff: AffineStiffnessR, resolution: int = 100) -> SotdaResult:
    """Regular grid over the bounding box of P (≤ GRID_POINTS points), inside P, + vertices."""
    V = poly.vertices
    r = V.shape[1]
    per_axis = max(2, min(int(resolution), int(GRID_POINTS ** (1.0 / r))))
    lo, hi = V.min(axis=0), V.max(axis=0)
    axes = [np.linspace(lo[j], hi[j], per_axis) for j in range(r)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, r)
    pts = np.vstack([G[poly.contains(G)], V])
    return _pick(pts, stiff, "grid", {"points": pts, "resolution": per_axis})


def exact(poly: Polytope, stiff: AffineStiffnessR) -> SotdaResult:
    """Global minimum of |δp_d| over P (module doc); info: corner_value, corner_gap,
    on_boundary, kkt_residual, hessian_min."""
    V = poly.vertices
    cands = [V[k] for k in range(V.shape[0])]
    info: dict[str, Any] = {}
    if poly.dimension == 1:
        a, b = _extremes(V, poly.null_basis)
        Ka, Kb = stiff.matrix(a), stiff.matrix(b)
        for s in segment_candidates(Ka, Kb - Ka, stiff.probe, stiff.direction):
            cands.append(a + s * (b - a))
    elif poly.dimension >= 2:
        fv = stiff.displacement(V)
        ev = stiff.stability(V)
        k_best, _ = best_stable(fv, ev)
        for start in (poly.barycenter, V[k_best]):
            lam = _local_minimum(poly, stiff, start)
            if lam is not None:
                cands.append(lam)
    C = np.array(cands)
    fc = stiff.displacement(C)
    ev_c = stiff.stability(C)
    k, stable = best_stable(fc, ev_c)
    n_v = V.shape[0]
    kc, _ = best_stable(fc[:n_v], ev_c[:n_v])
    lam = C[k].copy()
    kkt, hmin, active = _kkt(poly, stiff, lam)
    info.update(
        corner_value=float(fc[kc]),
        corner_gap=float(abs(fc[kc]) - abs(fc[k])),
        candidates=C,
        values=fc,
        on_boundary=bool(k < n_v or active > 0),
        kkt_residual=kkt,
        hessian_min=hmin,
    )
    return SotdaResult(lam, float(fc[k]), C.shape[0], "exact", info, stable, float(ev_c[k]))


def _extremes(V: Array, N: Array) -> tuple[Array, Array]:
    """The two vertices farthest apart in tension space (the ends of a 1-D set)."""
    T = V @ N.T
    i = int(np.argmax(np.linalg.norm(T - T[0], axis=1)))
    j = int(np.argmax(np.linalg.norm(T - T[i], axis=1)))
    return V[i], V[j]


def _local_minimum(poly: Polytope, stiff: AffineStiffnessR, start: Array) -> Array | None:
    """SLSQP from ``start`` over P in scaled variables z = (λ − start) / span; None on failure."""
    A, b = poly.halfspaces()
    span = max(float(np.max(np.ptp(poly.vertices, axis=0))), 1e-12)
    f0 = abs(float(stiff.displacement(start)))
    if not (math.isfinite(f0) and f0 > 0.0):
        return None
    b_scale = max(1.0, float(np.max(np.abs(b))))

    def objective(z: Array) -> tuple[float, Array]:
        f, g, _ = stiff.gradient_hessian(start + span * z)
        return f / f0, g * (span / f0)

    cons = {
        "type": "ineq",
        "fun": lambda z: (b - A @ (start + span * z)) / b_scale,
        "jac": lambda z: -A * (span / b_scale),
    }
    try:
        res = minimize(
            objective,
            np.zeros(start.shape[0]),
            jac=True,
            method="SLSQP",
            constraints=[cons],
            options={"maxiter": 100, "ftol": 1e-15},
        )
    except (np.linalg.LinAlgError, ValueError, ArithmeticError):
        return None
    lam = start + span * np.asarray(res.x, dtype=float)
    if not (np.all(np.isfinite(lam)) and bool(poly.contains(lam)[0])):
        return None
    return np.asarray(lam, dtype=np.float64)


def _kkt(poly: Polytope, stiff: AffineStiffnessR, lam: Array) -> tuple[float, float, int]:
    """(KKT residual, smallest eigenvalue of ∇²f, number of active bound rows) at λ.

    The residual is ‖∇f + A_Jᵀ μ‖ (μ ≥ 0 by NNLS over the active rows J) in units of the
    natural gradient scale |f| / span of P: ~1e-8 or less at a KKT point.
    """
    try:
        f, g, H = stiff.gradient_hessian(lam)
    except np.linalg.LinAlgError:
        return math.nan, math.nan, 0
    A, b = poly.halfspaces()
    tol = 1e3 * bound_tolerance(float(np.max(np.abs(poly.upper))))
    J = (b - A @ lam) <= tol
    span = max(float(np.max(np.ptp(poly.vertices, axis=0))), 1e-12)
    unit = max(abs(f), 1e-300) / span
    hmin = float(eigvalsh(0.5 * (H + H.T))[0])
    if not bool(J.any()):
        return float(np.linalg.norm(g)) / unit, hmin, 0
    _, res = nnls(A[J].T, -g)
    return float(res) / unit, hmin, int(J.sum())


__all__ = ["GRID_POINTS", "corners", "exact", "grid"]
