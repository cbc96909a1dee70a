"""Stiffness-oriented tension distribution (SOTDA, Alg. 1, thesis §4.3.3, §4.6–4.7, App. D).

Minimise |δp_d(λ)| = |dᵀ K(λ)⁻¹ δw| over the feasible polygon, K affine in λ
(:mod:`solvers.tension.stiffness_affine`). Three forms:

- grid (study form, §4.6 / App. D): a regular R × R grid over the polygon's bounding box,
  points inside the polygon (and the corners) are evaluated;
- corners (real-time form, §4.3.3): the ≤ 2m polygon corners only;
- exact: the global minimum over the polygon. On each edge λ(s) = λ_a + s (λ_b − λ_a),
  K(s) = K_a + s K_d and with the eigen-decomposition K_a⁻¹ K_d = V diag(μ) V⁻¹,
  f(s) = Σ_j c_j / (1 + s μ_j) exactly, so the stationary points and zeros of f on the edge are
  the real roots in [0, 1] of polynomials of degree ≤ 2·6 (numpy.roots): the boundary minimum
  is exact. Interior candidates are stationary points of f (|f| has an interior local minimum
  only where ∇f = 0 or f = 0, and an interior zero of f with f ≠ 0 on the boundary is again
  a stationary point); they are searched by damped Newton from the barycenter, the best
  corner and the best grid point, and kept if inside with ‖∇f‖ small. Since K ≈ K_p ≻ 0 and
  f(λ) = δwᵀ K(λ)⁻¹ δw / |δw| is convex for symmetric K (matrix-fractional function), the
  stationary point, if any, is unique and Newton finds it.

Elastic stability (§2.6): with long dead lengths K_a can outweigh K_p and K(λ) loses definiteness;
such a point is no "stiffest" choice (its displacement may even be negative). Every form
minimises |δp_d| over the stable candidates only (smallest eigenvalue of (K + Kᵀ)/2 > 0); the
stable set is convex (that eigenvalue is concave in λ). No stable candidate: ``stable`` False.

The intermediate solution IS = BM + ν (SO − BM) is on the segment between two points of a
convex polygon, hence feasible for ν ∈ [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from solvers.tension.linalg import eig, solve, solve_many
from solvers.tension.result import Polygon
from solvers.tension.stiffness_affine import AffineStiffness

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SotdaResult:
    """Selected λ (2,), its displacement δp_d [m] and the number of evaluated candidates.

    Only elastically stable candidates (smallest eigenvalue of sym K(λ) > 0) are eligible;
    ``stable`` is False when none is (λ is then the smallest |δp_d| of all, for reporting),
    ``stability`` the smallest eigenvalue at λ [N/m, N·m/rad].
    """

    lam: Array
    displacement: float
    evaluations: int
    form: str
    info: dict[str, object]
    stable: bool = True
    stability: float = math.nan


def best_stable(values: Array, eigenvalues: Array) -> tuple[int, bool]:
    """Index of the smallest |value| among stable candidates (eigenvalue > 0; ties: first),
    and whether one was stable (else the smallest |value| of all)."""
    ok = eigenvalues > 0.0
    if bool(ok.any()):
        return int(np.argmin(np.where(ok, np.abs(values), np.inf))), True
    return int(np.argmin(np.abs(values))), False


def corners(poly: Polygon, stiff: AffineStiffness) -> SotdaResult:
    """Best stable polygon corner (ties: first); info also carries the barycenter's value."""
    V = poly.vertices
    n = V.shape[0]
    pts = np.empty((n + 1, 2))
    pts[:n] = V
    pts[n] = poly.barycenter
    fa = stiff.displacement(pts)
    ev = stiff.stability(V)
    f = fa[:n]
    k, stable = best_stable(f, ev)
    return SotdaResult(
        V[k].copy(),
        float(f[k]),
        n,
        "corners",
        {"corner": k, "corner_values": f, "bm_value": float(fa[n]), "corner_stability": ev},
        stable,
        float(ev[k]),
    )


def inside_mask(poly: Polygon, pts: Array, tol: float = 0.0) -> npt.NDArray[np.bool_]:
    """Points (n, 2) inside the (counter-clockwise) polygon, within tol."""
    V = poly.vertices
    n = V.shape[0]
    ok = np.ones(pts.shape[0], dtype=bool)
    if n < 3:
        return ok & False
    for k in range(n):
        a, b = V[k], V[(k + 1) % n]
        e = b - a
        cross = e[0] * (pts[:, 1] - a[1]) - e[1] * (pts[:, 0] - a[0])
        ok &= cross >= -tol * math.hypot(e[0], e[1])
    return ok


def grid(poly: Polygon, stiff: AffineStiffness, resolution: int = 100) -> SotdaResult:
    """R × R grid over the bounding box of the polygon (thesis Tab. 4.6: R_res = 100)."""
    V = poly.vertices
    lo, hi = V.min(axis=0), V.max(axis=0)
    g1 = np.linspace(lo[0], hi[0], resolution)
    g2 = np.linspace(lo[1], hi[1], resolution)
    G = np.stack(np.meshgrid(g1, g2), axis=-1).reshape(-1, 2)
    span = float(np.max(hi - lo)) if V.shape[0] > 1 else 1.0
    pts = G[inside_mask(poly, G, tol=1e-12 * span)]
    if pts.shape[0] == 0:
        pts = V
    f = stiff.displacement(pts)
    ev = stiff.stability(pts)
    k, stable = best_stable(f, ev)
    return SotdaResult(
        pts[k].copy(),
        float(f[k]),
        pts.shape[0],
        "grid",
        {"points": pts, "values": f},
        stable,
        float(ev[k]),
    )


def _edge_candidates(stiff: AffineStiffness, a: Array, b: Array) -> list[float]:
    """Parameters s ∈ (0, 1) where f'(s) = 0 or f(s) = 0 along a → b (exact, partial fractions)."""
    d = b - a
    return segment_candidates(
        stiff.matrix(a), d[0] * stiff.K1 + d[1] * stiff.K2, stiff.probe, stiff.direction
    )


def segment_candidates(Ka: Array, Kd: Array, probe: Array, direction: Array) -> list[float]:
    """Parameters s ∈ (0, 1) where f'(s) = 0 or f(s) = 0 for f(s) = dᵀ (K_a + s K_d)⁻¹ δw
    (any size d × d; exact, partial fractions, module doc)."""
    M = solve(Ka, Kd)
    mu, V = eig(M)
    x = solve(Ka, probe)  # f(s) = dᵀ (I + s M)⁻¹ x
    coef = (direction @ V) * solve_many(V, x.astype(complex))  # c_j
    # f(s) = Σ c_j / (1 + s μ_j); numerator of f and of f' as polynomials in s
    one = np.array([1.0 + 0j])
    lin = [np.array([m, 1.0 + 0j]) for m in mu]  # 1 + μ s (highest power first)
    num_f = np.zeros(1, dtype=complex)
    num_g = np.zeros(1, dtype=complex)
    for j in range(len(mu)):
        p_f = one * coef[j]
        p_g = one * (-coef[j] * mu[j])
        for i in range(len(mu)):
            if i != j:
                p_f = np.polymul(p_f, lin[i])
                p_g = np.polymul(p_g, np.polymul(lin[i], lin[i]))
        num_f = np.polyadd(num_f, p_f)
        num_g = np.polyadd(num_g, p_g)
    out: list[float] = []
    for poly_c in (num_f, num_g):
        c = np.real_if_close(poly_c, tol=1e6)
        c = np.real(c)
        nz = np.flatnonzero(np.abs(c) > 1e-14 * max(np.abs(c).max(), 1e-300))
        if nz.size == 0:
            continue
        c = c[nz[0] :]
        if c.size < 2:
            continue
        for r in np.roots(c):
            if abs(r.imag) <= 1e-9 * max(1.0, abs(r.real)) and 0.0 < r.real < 1.0:
                out.append(float(r.real))
    return out


def exact(poly: Polygon, stiff: AffineStiffness, grid_resolution: int = 25) -> SotdaResult:
    """Global minimum of |δp_d| over the polygon (boundary exact, interior by Newton)."""
    V = poly.vertices
    n = V.shape[0]
    cands = [V[k] for k in range(n)]
    if n >= 2:
        edges = range(n) if n >= 3 else range(1)
        for k in edges:
            a, b = V[k], V[(k + 1) % n]
            for s in _edge_candidates(stiff, a, b):
                cands.append(a + s * (b - a))
    interior: list[dict[str, object]] = []
    if n >= 3:
        starts = [poly.barycenter]
        fv = stiff.displacement(V)
        starts.append(V[int(np.argmin(np.abs(fv)))])
        gr = grid(poly, stiff, grid_resolution)
        starts.append(gr.lam)
        span = float(np.max(V.max(axis=0) - V.min(axis=0)))
        for lam0 in starts:
            lam = np.array(lam0, dtype=float)
            for _ in range(30):
                f, g, H = stiff.gradient_hessian(lam)
                try:
                    step = solve(H, g)
                except np.linalg.LinAlgError:
                    break
                lam = lam - step
                if float(np.linalg.norm(step)) <= 1e-13 * max(span, 1.0):
                    break
                if float(np.linalg.norm(lam - poly.barycenter)) > 10.0 * span:
                    break
            f0, g, _ = stiff.gradient_hessian(lam)
            gnorm = float(np.linalg.norm(g)) * span
            ok = bool(inside_mask(poly, lam[None, :])[0]) and gnorm <= 1e-9 * max(abs(f0), 1e-300)
            interior.append({"lam": lam, "inside_stationary": ok})
            if ok:
                cands.append(lam)
    C = np.array(cands)
    fc = stiff.displacement(C)
    ev = stiff.stability(C)
    k, stable = best_stable(fc, ev)
    kc, _ = best_stable(fc[:n], ev[:n])
    return SotdaResult(
        C[k].copy(),
        float(fc[k]),
        C.shape[0],
        "exact",
        {
            "corner_value": float(fc[kc]),
            "corner_gap": float(abs(fc[kc]) - abs(fc[k])),
            "candidates": C,
            "values": fc,
            "interior_search": interior,
            "on_boundary": k < n or not any(bool(i["inside_stationary"]) for i in interior),
        },
        stable,
        float(ev[k]),
    )


def intermediate(bm: Array, so: Array, nu: float) -> Array:
    """IS = BM + ν (SO − BM) (Fig. 4.9)."""
    return bm + nu * (so - bm)


__all__ = [
    "SotdaResult",
    "best_stable",
    "corners",
    "exact",
    "grid",
    "inside_mask",
    "intermediate",
    "segment_candidates",
]
