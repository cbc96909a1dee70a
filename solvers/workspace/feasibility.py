"""Batch wrench-feasibility margins over N poses at once (numpy over a leading pose axis).

The question at one pose: with W (d, m) the wrench matrix and b (d,) the wrench the cables must
produce (W t = b, b = 𝕀_p v̇ − w_g − w_e, design §3), is there a tension vector with
t_min ≤ t ≤ t_max? We answer it with a number, the **margin** [N]:

    s* = max { s :  W t = b,  t_min + s ≤ t ≤ t_max − s }                      (LP in (t, s))

the largest uniform slack every cable keeps from both of its limits. s* ≥ 0 ⇔ feasible;
s* < 0 says by how many newtons the limits would have to be widened to become feasible;
s* ≤ min_i (t_max,i − t_min,i)/2. ``t_max = inf`` (wrench closure) is allowed; s* may then be
+inf (a fully constrained robot can add any amount of internal tension). s* = −inf when W t = b
has no solution at all (rank-deficient W with b outside its range; only on the LP path).

Method (exact, vectorised, no iterative solver). Parametrise the solutions of W t = b as
t = t_p + N λ (N (m, r) a null-space basis, t_p a particular solution: one batched LU with the
first d cables as basis, a QR of Wᵀ where that basis is poor). With n_i ∈ R^r the rows of N, the
LP in (λ, s) has the 2m constraints s − σ n_i·λ ≤ c_i^σ, c_i^+ = t_p,i − t_min,i,
c_i^− = t_max,i − t_p,i. Its dual is min Σ μ_k c_k over μ ≥ 0, Σ μ = 1, Σ μ_k d_k = 0
(d_k = ±n_i), whose vertices have supports of at most r + 1 constraints. A support of r + 1
distinct cables S carries the (unique, generic) linear dependency Σ_{i∈S} α_i n_i = 0 with
α_i = (−1)^k det(n_S without row k) (for r = 2 the three 2-D cross products); μ ∝ |α| is dual
feasible with the signs σ_i = ±sign α_i. Two antipodal constraints of one cable give the bound
(t_max,i − t_min,i)/2. By LP duality, with u = t_p − (t_min + t_max)/2 and ρ = t_max − t_min
(both sign patterns of a support folded into one value)

    s* = min( min_S (Σ_S |α_i| ρ_i/2 − |Σ_S α_i u_i|) / Σ_S |α_i|,   min_i ρ_i / 2 ),

C(m, r + 1) supports per pose (56 for m = 8). Every candidate is a dual-feasible value, so it
bounds s* from above; the minimum equals s* exactly unless the null-space rows are degenerate in a
way that hides a dual vertex (measure zero; covered by the LP comparison tests). The values are
invariant to the choice of null-space basis and particular solution (Σ_S α_i t_i is the same for
every solution t). With t_max = ∞ the one-sided candidates (only σ = + allowed) are used.

Sets of wrenches. For b = b_c + G ξ, ξ ∈ [−1, 1]^g (a box of external wrenches and/or a box of
accelerations mapped through 𝕀_p: a zonotope), the robust margin min_ξ s*(b) is the minimum of a
concave function over a zonotope, reached at a vertex; we evaluate it in closed form: each
candidate is affine in b with gradient ±Σ μ_i σ_i P_i (t_p = P b), so its minimum over the
zonotope is its value at b_c minus Σ_j |Σ_i μ_i σ_i (P G)_ij| — the 2^g vertex checks without
enumerating them.

Poses where W is rank-deficient (relative pivot < 1e-10), the redundancy makes the subset count too
large (> ``MAX_SUBSETS``), or anything is non-finite fall back to a per-pose LP (SciPy HiGHS) over
the vertices of the wrench set; their count is reported. Non-finite geometry (a cable of zero
length) gives −inf.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog

from models.dynamics import spatial_inertia
from models.kinematics import GeometricModel, as_robot_poses, wrench_matrix
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix
from models.statics import gravity_wrench

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

MAX_SUBSETS = 3000  # C(m, r + 1) above this -> per-pose LP
RANK_TOL = 1e-10  # relative pivot of the QR of Wᵀ below this -> per-pose LP


@dataclass(frozen=True, eq=False)
class BatchMargins:
    """Margins of a batch. margin (N,) [N]; lp_mask (N,) True where the per-pose LP was used."""

    margin: Array
    lp_mask: BoolArray


@cache
def _subsets(m: int, size: int) -> npt.NDArray[np.intp]:
    """All size-subsets of range(m) in lexicographic order, (C, size)."""
    return np.array(list(itertools.combinations(range(m), size)), dtype=np.intp).reshape(-1, size)


def _dependencies(n_sub: Array) -> Array:
    """Linear dependency α (..., r + 1) of r + 1 vectors in R^r given as rows n_sub (..., r + 1, r).

    α_k = (−1)^k det(n_sub without row k), so Σ_k α_k n_sub[k] = 0 (generalised cross product).
    """
    r = n_sub.shape[-1]
    if r == 1:
        return np.stack([n_sub[..., 1, 0], -n_sub[..., 0, 0]], axis=-1)
    if r == 2:
        x, y = n_sub[..., 0], n_sub[..., 1]
        return np.stack(
            [
                x[..., 1] * y[..., 2] - y[..., 1] * x[..., 2],
                x[..., 2] * y[..., 0] - y[..., 2] * x[..., 0],
                x[..., 0] * y[..., 1] - y[..., 0] * x[..., 1],
            ],
            axis=-1,
        )
    rows = np.arange(r + 1)
    minors = np.stack([n_sub[..., rows != k, :] for k in range(r + 1)], axis=-3)
    signs = (-1.0) ** rows
    return np.linalg.det(minors) * signs


def wrench_margins(
    W: Array,
    b: Array,
    t_min: Array,
    t_max: Array,
    generators: Array | None = None,
) -> BatchMargins:
    """Robust margins s* (N,) [N] for N poses at once.

    Args:
        W: (N, d, m) wrench matrices (d = 6, or 3 for point-mass robots).
        b: (N, d) wrench the cables must produce at the centre of the wrench set (W t = b).
        t_min, t_max: (m,) tension limits [N]; t_max may be +inf (wrench closure).
        generators: optional (N, d, g) half-extent generators: the wrench set is
            {b + G ξ : ξ ∈ [−1, 1]^g}; None = the single wrench b.
    Returns: BatchMargins(margin, lp_mask); see the module docstring for the meaning.
    """
    N, d, m = W.shape
    r = m - d
    margin = np.full(N, np.nan)
    lp_mask = np.zeros(N, dtype=bool)
    lo = np.asarray(t_min, dtype=float)
    hi = np.asarray(t_max, dtype=float)
    if N == 0:
        return BatchMargins(margin, lp_mask)
    if r < 0 or len(_subsets(m, r + 1)) > MAX_SUBSETS:
        lp_mask[:] = True
    else:
        ok = np.all(np.isfinite(W), axis=(1, 2)) & np.all(np.isfinite(b), axis=1)
        if generators is not None:
            ok &= np.all(np.isfinite(generators), axis=(1, 2))
        Wf = np.where(ok[:, None, None], W, 0.0)
        bf = np.where(ok[:, None], b, 0.0)
        Gf = None if generators is None else np.where(ok[:, None, None], generators, 0.0)
        null, t_p, PG, solved = _solution_space(Wf, bf, Gf)
        ok &= solved
        if ok.all():
            margin[:] = _candidates(null, t_p, lo, hi, PG)
        elif ok.any():
            margin[ok] = _candidates(null[ok], t_p[ok], lo, hi, None if PG is None else PG[ok])
        lp_mask = ~ok
    if lp_mask.any():
        for k in np.flatnonzero(lp_mask):
            G = None if generators is None else generators[k]
            margin[k] = lp_margin(W[k], b[k], lo, hi, G)
    return BatchMargins(margin, lp_mask)


BASIS_GROWTH = 1e6  # |W_B⁻¹ [W_N, b]| above this: the first d columns are a poor basis -> QR


def _solution_space(
    W: Array, b: Array, G: Array | None
) -> tuple[Array, Array, Array | None, BoolArray]:
    """Solutions of W t = b as t_p + N λ, plus P G for the generators.

    Fast path: one batched LU with the first d cables as basis, N = [−W_B⁻¹ W_N; I_r],
    t_p = [W_B⁻¹ b; 0] (neither orthonormal nor minimal-norm: the dual candidates are invariant
    to the choice of basis and of particular solution). Poses where W_B is (nearly) singular get
    an orthonormal basis from a QR of Wᵀ; rank-deficient W is flagged (solved = False).
    Returns null (N, m, r), t_p (N, m), PG (N, m, g) | None, solved (N,).
    """
    N, d, m = W.shape
    r = m - d
    rhs = [W[:, :, d:], b[:, :, None]] + ([] if G is None else [G])
    R = np.concatenate(rhs, axis=2)
    try:
        X = np.linalg.solve(W[:, :, :d], R)
        good = np.all(np.abs(X) < BASIS_GROWTH, axis=(1, 2)) & np.all(np.isfinite(X), axis=(1, 2))
    except np.linalg.LinAlgError:
        X = np.zeros((N, d, R.shape[2]))
        good = np.zeros(N, dtype=bool)
    null = np.empty((N, m, r))
    null[:, :d, :] = -X[:, :, :r]
    null[:, d:, :] = np.eye(r)
    t_p = np.zeros((N, m))
    t_p[:, :d] = X[:, :, r]
    PG = None
    if G is not None:
        PG = np.zeros((N, m, G.shape[2]))
        PG[:, :d, :] = X[:, :, r + 1 :]
    solved = good.copy()
    bad = np.flatnonzero(~good)
    if bad.size:
        Wb = W[bad]
        Q, Rq = np.linalg.qr(np.swapaxes(Wb, 1, 2), mode="complete")  # Wᵀ = Q R
        diag = np.abs(np.diagonal(Rq[:, :d, :], axis1=1, axis2=2))
        rank_ok = diag.min(axis=1) > RANK_TOL * np.maximum(diag.max(axis=1), 1e-300)
        R1 = np.where(rank_ok[:, None, None], Rq[:, :d, :], np.eye(d))
        # W⁺ = Q1 R1⁻ᵀ; its transpose R1⁻¹ Q1ᵀ (d, m).
        Pt = np.linalg.solve(R1, np.swapaxes(Q[:, :, :d], 1, 2))
        null[bad] = Q[:, :, d:]
        t_p[bad] = np.einsum("ndm,nd->nm", Pt, b[bad])
        if PG is not None and G is not None:
            PG[bad] = np.einsum("ndm,ndg->nmg", Pt, G[bad])
        solved[bad] = rank_ok
    return null, t_p, PG, solved


def _candidates(null: Array, t_p: Array, lo: Array, hi: Array, PG: Array | None) -> Array:
    """Dispatch: finite t_max -> the symmetric form (r = 2: the (C, N) kernel), else general."""
    if null.shape[2] == 2:
        if bool(np.all(np.isfinite(hi))):
            return _candidates_r2(null, t_p, lo, hi, PG)
        if bool(np.all(np.isinf(hi))):
            return _candidates_r2_closure(null, t_p, lo, PG)
    if not bool(np.all(np.isfinite(hi))):
        return _dual_candidates(null, t_p, lo, hi, PG)
    return _symmetric_candidates(null, t_p, lo, hi, PG)


@cache
def _r2_tables(m: int) -> tuple[npt.NDArray[np.intp], ...]:
    """Index tables for r = 2: pairs (i < j); per triple (i, j, l) the pair rows of (j, l),
    (i, l), (i, j); and the cables I, J, L of each triple."""
    pairs = _subsets(m, 2)
    row = {(int(i), int(j)): k for k, (i, j) in enumerate(pairs)}
    tri = _subsets(m, 3)
    jl = np.array([row[(int(j), int(l))] for _, j, l in tri], dtype=np.intp)
    il = np.array([row[(int(i), int(l))] for i, _, l in tri], dtype=np.intp)
    ij = np.array([row[(int(i), int(j))] for i, j, _ in tri], dtype=np.intp)
    return (
        pairs[:, 0].copy(),
        pairs[:, 1].copy(),
        jl,
        il,
        ij,
        tri[:, 0].copy(),
        tri[:, 1].copy(),
        tri[:, 2].copy(),
    )


def _candidates_r2(null: Array, t_p: Array, lo: Array, hi: Array, PG: Array | None) -> Array:
    """r = 2, finite t_max: the hot path, on contiguous (C, N) rows.

    Both sign patterns of a subset combine into one value (the symmetric form): with
    u = t_p − (t_min + t_max)/2, ρ = t_max − t_min and α the dependency of the subset,
    min(candidate⁺, candidate⁻) = (Σ |α_i| ρ_i / 2 − |Σ α_i u_i| − Σ_g |Σ α_i (P G)_ig|) / Σ |α_i|.
    """
    N, m, _ = null.shape
    pi, pj, jl, il, ij, I, J, L = _r2_tables(m)
    n0 = np.ascontiguousarray(null[:, :, 0].T)  # (m, N)
    n1 = np.ascontiguousarray(null[:, :, 1].T)
    cross = n0[pi] * n1[pj] - n1[pi] * n0[pj]  # (P, N): cross(n_i, n_j) for pairs i < j
    a0 = cross[jl]  # cross(n_j, n_l)
    b0 = cross[il]  # cross(n_i, n_l) = −cross(n_l, n_i): sign folded into the sums below
    c0 = cross[ij]  # cross(n_i, n_j)
    u = np.ascontiguousarray((t_p - 0.5 * (lo + hi)).T)  # (m, N)
    dev = a0 * u[I]
    dev -= b0 * u[J]
    dev += c0 * u[L]
    np.abs(dev, out=dev)
    wa, wb, wc = np.abs(a0), np.abs(b0), np.abs(c0)
    S = wa + wb
    S += wc
    rho = hi - lo
    if np.all(rho == rho[0]):
        num = S * (0.5 * rho[0])
    else:
        half = 0.5 * rho[:, None]
        num = wa * half[I]
        num += wb * half[J]
        num += wc * half[L]
    num -= dev
    if PG is not None:
        for g in range(PG.shape[2]):
            pg = np.ascontiguousarray(PG[:, :, g].T)
            grad = a0 * pg[I]
            grad -= b0 * pg[J]
            grad += c0 * pg[L]
            num -= np.abs(grad)
    valid = np.max(S, axis=0) * 1e-12 < S
    value = np.where(valid, num / np.where(valid, S, 1.0), np.inf)
    return np.minimum(value.min(axis=0), float(np.min(rho)) / 2.0)


def _candidates_r2_closure(null: Array, t_p: Array, lo: Array, PG: Array | None) -> Array:
    """r = 2, t_max = ∞ (wrench closure): only all-lower-bound supports are dual feasible.

    A support counts when its dependency α has one sign (zeros allowed); its value is
    (ς Σ α_i (t_p,i − t_min,i) − Σ_g |Σ α_i (P G)_ig|) / Σ |α_i| with ς that sign. No support
    -> +inf (the LP is unbounded).
    """
    N, m, _ = null.shape
    pi, pj, jl, il, ij, I, J, L = _r2_tables(m)
    n0 = np.ascontiguousarray(null[:, :, 0].T)
    n1 = np.ascontiguousarray(null[:, :, 1].T)
    cross = n0[pi] * n1[pj] - n1[pi] * n0[pj]
    a0, b0, c0 = cross[jl], -cross[il], cross[ij]  # the dependency α of (i, j, l)
    cp = np.ascontiguousarray((t_p - lo).T)
    S = np.abs(a0) + np.abs(b0) + np.abs(c0)
    valid = np.max(S, axis=0) * 1e-12 < S
    pos = (a0 >= 0) & (b0 >= 0) & (c0 >= 0)
    neg = (a0 <= 0) & (b0 <= 0) & (c0 <= 0)
    num = a0 * cp[I] + b0 * cp[J] + c0 * cp[L]
    num = np.where(neg, -num, num)
    if PG is not None:
        for g in range(PG.shape[2]):
            pg = np.ascontiguousarray(PG[:, :, g].T)
            num -= np.abs(a0 * pg[I] + b0 * pg[J] + c0 * pg[L])
    ok = valid & (pos | neg)
    value = np.where(ok, num / np.where(ok, S, 1.0), np.inf)
    return value.min(axis=0)


def _symmetric_candidates(null: Array, t_p: Array, lo: Array, hi: Array, PG: Array | None) -> Array:
    """Finite t_max, any r: the symmetric form of :func:`_candidates_r2` with gathers."""
    N, m, r = null.shape
    rho = hi - lo
    u = t_p - 0.5 * (lo + hi)
    if r == 0:
        cand = 0.5 * rho - np.abs(u)
        if PG is not None:
            cand = cand - np.abs(PG).sum(axis=2)
        return np.minimum(cand.min(axis=1), float(np.min(rho)) / 2.0)
    idx = _subsets(m, r + 1)
    alpha = _dependencies(null[:, idx, :])  # (N, C, r + 1)
    weight = np.abs(alpha)
    S = weight.sum(axis=-1)
    num = np.einsum("ncj,cj->nc", weight, (0.5 * rho)[idx])
    num = num - np.abs(np.einsum("ncj,ncj->nc", alpha, u[:, idx]))
    if PG is not None:
        num = num - np.abs(np.einsum("ncj,ncjg->ncg", alpha, PG[:, idx, :])).sum(axis=-1)
    valid = np.max(S, axis=1, keepdims=True) * 1e-12 < S
    value = np.where(valid, num / np.where(valid, S, 1.0), np.inf)
    return np.minimum(value.min(axis=1), float(np.min(rho)) / 2.0)


def _dual_candidates(null: Array, t_p: Array, lo: Array, hi: Array, PG: Array | None) -> Array:
    """min over dual-vertex candidates (see module docstring). null (N, m, r), t_p (N, m)."""
    N, m, r = null.shape
    half_range = float(np.min((hi - lo) / 2.0))
    if r == 0:
        cand = np.minimum(t_p - lo, hi - t_p)
        if PG is not None:
            cand = cand - np.abs(PG).sum(axis=2)
        return np.minimum(cand.min(axis=1), half_range)
    idx = _subsets(m, r + 1)  # (C, r + 1)
    alpha = _dependencies(null[:, idx, :])  # (N, C, r + 1)
    weight = np.abs(alpha)
    total = weight.sum(axis=-1)
    valid = total > 1e-12 * np.maximum(total.max(axis=1, keepdims=True), 1e-300)
    inv_total = np.where(valid, 1.0 / np.where(valid, total, 1.0), 0.0)
    cp = (t_p - lo)[:, idx]  # (N, C, r + 1): slack to t_min
    pos = alpha > 0
    neg = alpha < 0
    finite_hi = bool(np.all(np.isfinite(hi)))
    if finite_hi:
        cm = (hi - t_p)[:, idx]
        a_val = np.einsum("ncj,ncj->nc", weight, np.where(pos, cp, cm)) * inv_total
        # Flipped signs: Σ μ (c⁺ + c⁻) = Σ μ (t_max − t_min) is pose-independent up to μ.
        b_val = np.einsum("ncj,cj->nc", weight, (hi - lo)[idx]) * inv_total - a_val
    else:
        cm = (hi - t_p)[:, idx]
        zero = np.zeros_like(cp)
        with np.errstate(invalid="ignore"):
            va = np.where(pos, cp, np.where(neg, cm, zero))
            vb = np.where(neg, cp, np.where(pos, cm, zero))
            a_val = (weight * va).sum(axis=-1) * inv_total
            b_val = (weight * vb).sum(axis=-1) * inv_total
    if PG is not None:
        # dA/db = Σ μ_i σ_i P_i; penalty = Σ_j |(dA/db) · G_j| (same for the flipped candidate).
        signed = alpha * inv_total[..., None]  # μ_i σ_i  (N, C, r + 1)
        grad = np.einsum("ncj,ncjg->ncg", signed, PG[:, idx, :])
        penalty = np.abs(grad).sum(axis=-1)
        a_val = a_val - penalty
        b_val = b_val - penalty
    a_val = np.where(valid, a_val, np.inf)
    b_val = np.where(valid, b_val, np.inf)
    best = np.minimum(a_val.min(axis=1), b_val.min(axis=1))
    return np.minimum(best, half_range)


def lp_margin(
    W: Array, b: Array, t_min: Array, t_max: Array, generators: Array | None = None
) -> float:
    """Margin s* [N] at one pose by linear programming (SciPy HiGHS), one LP per vertex.

    W (d, m); b (d,); generators (d, g) or None. Vertices of the zonotope b + G ξ are enumerated
    (2^g LPs for g non-zero generators): the reference and the fallback, not the fast path.
    """
    d, m = W.shape
    lo = np.asarray(t_min, dtype=float)
    hi = np.asarray(t_max, dtype=float)
    if not (
        np.all(np.isfinite(W))
        and np.all(np.isfinite(b))
        and (generators is None or np.all(np.isfinite(generators)))
    ):
        return -np.inf  # degenerate geometry (e.g. a zero-length cable): not wrench-feasible
    if generators is None or generators.shape[1] == 0:
        vertices = b[None, :]
    else:
        G = generators[:, np.any(generators != 0.0, axis=0)]
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=G.shape[1])))
        vertices = b[None, :] + signs @ G.T
    c = np.zeros(m + 1)
    c[-1] = -1.0  # maximise s
    A_eq = np.hstack([W, np.zeros((d, 1))])
    finite = np.isfinite(hi)
    eye = np.eye(m)
    A_ub = np.vstack(
        [
            np.hstack([-eye, np.ones((m, 1))]),
            np.hstack([eye[finite], np.ones((int(finite.sum()), 1))]),
        ]
    )
    b_ub = np.concatenate([-lo, hi[finite]])
    bounds = [(None, None)] * (m + 1)
    worst = np.inf
    for v in vertices:
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=v, bounds=bounds, method="highs")
        if res.status == 2:  # infeasible: W t = b has no solution
            return -np.inf
        if res.status == 3:  # unbounded
            value = np.inf
        elif res.status == 0:
            value = float(-res.fun)
        else:  # pragma: no cover - numerical trouble; be conservative
            value = -np.inf
        worst = min(worst, value)
    return float(min(worst, float(np.min((hi - lo) / 2.0))))


def wrench_set(
    robot: Robot,
    poses: Array,
    external_wrench_box: tuple[Array, Array] | None = None,
    acceleration_box: tuple[Array, Array] | None = None,
) -> tuple[Array, Array | None]:
    """Centre b_c (N, d) and generators G (N, d, g) of the wrenches the cables must produce.

    b = 𝕀_p a − w_g − w_e (models.dynamics, zero twist) for w_e in the external-wrench box and a
    in the acceleration box; both boxes are (lo (6,), hi (6,)). Zero-width box axes give no
    generator; G is None when both boxes are absent or degenerate.
    """
    d = robot.wrench_rows  # the rows the cables balance (models.robot.MOTION_ROWS)
    b = -robot.rows_of(gravity_wrench(robot, poses))
    gens: list[Array] = []
    if external_wrench_box is not None:
        lo, hi = external_wrench_box
        b = b - 0.5 * (lo + hi)[d]
        half = 0.5 * (hi - lo)[d]
        for j in np.flatnonzero(half > 0):
            g = np.zeros((poses.shape[0], d.size))
            g[:, j] = half[j]
            gens.append(g)
    if acceleration_box is not None:
        lo, hi = acceleration_box
        half = 0.5 * (hi - lo)
        centre = 0.5 * (lo + hi)
        if np.any(centre != 0.0) or np.any(half > 0):
            M = robot.rows_of(robot.rows_of(spatial_inertia(robot, poses), -1), -2)
            b = b + np.einsum("nij,j->ni", M, centre[d])
            for j in np.flatnonzero(half[d] > 0):
                gens.append(M[:, :, j] * half[j])
    G = np.stack(gens, axis=-1) if gens else None
    return b, G


def compiled_case(robot: Robot, model: str, wrench_closure: bool) -> bool:
    """True when the compiled kernel (:mod:`solvers.workspace._kernel`) evaluates this robot's
    margins: redundancy 2 (C(m, 3) candidates), model I or II, and t_max either finite for every
    cable or dropped (``wrench_closure``); other cases take the numpy path."""
    if robot.m - robot.dof != 2 or model not in ("I", "II"):
        return False
    hi = np.asarray(robot.t_max, dtype=float)
    return bool(wrench_closure or np.all(np.isfinite(hi)) or np.all(np.isinf(hi)))


def _compiled(
    robot: Robot,
    points: Array,
    outer: bool,
    R: Array,
    b: Array,
    G: Array | None,
    model: GeometricModel,
    wrench_closure: bool,
) -> tuple[Array, BoolArray]:
    """Margins (N,) [N] and the fallback mask (N,) from the compiled kernel; points (n, 3),
    R (K, 3, 3), b (K, d), G (K, d, g) | None (see ``_kernel.margins_r2`` for ``outer``)."""
    from solvers.workspace import _kernel  # noqa: PLC0415 - loads numba on first use

    n, K, d = points.shape[0], R.shape[0], robot.dof
    N = n * K if outer else n
    Rb = np.ascontiguousarray(np.einsum("...jk,ik->...ij", R, robot.anchor_points))
    Gk = np.zeros((K, d, 0)) if G is None else np.ascontiguousarray(G, dtype=float)
    # writeable copies: the kernel has one compiled signature (a read-only array is another)
    lo = np.array(robot.t_min, dtype=float)
    hi = np.full(robot.m, np.inf) if wrench_closure else np.array(robot.t_max, dtype=float)
    margin = np.empty(N)
    fallback = np.empty(N, dtype=np.bool_)
    _kernel.margins_r2(
        np.array(points, dtype=float, order="C"),
        outer,
        Rb,
        np.ascontiguousarray(b, dtype=float),
        Gk,
        np.array(robot.exit_points, dtype=float),
        np.array(robot.pulley_axis, dtype=float),
        np.array(robot.pulley_radius, dtype=float),
        model == "II" and robot.has_pulleys,
        np.array(robot.wrench_rows, dtype=np.intp),
        lo,
        hi,
        bool(np.all(np.isinf(hi))),
        margin,
        fallback,
    )
    return margin, fallback


def pose_margins(
    robot: Robot,
    poses: Array,
    *,
    model: GeometricModel = "I",
    external_wrench_box: tuple[Array, Array] | None = None,
    acceleration_box: tuple[Array, Array] | None = None,
    wrench_closure: bool = False,
) -> BatchMargins:
    """Margins (N,) [N] at poses (N, 6) for gravity + a wrench box + an acceleration box.

    ``wrench_closure`` drops the upper tension limit (t_max → ∞, t_min kept). Redundancy-2
    robots go through the compiled kernel (:func:`compiled_case`); the poses it flags, and every
    other robot, through :func:`reference_pose_margins` (the answers agree to rounding).
    """
    if not compiled_case(robot, model, wrench_closure):
        return reference_pose_margins(
            robot,
            poses,
            model=model,
            external_wrench_box=external_wrench_box,
            acceleration_box=acceleration_box,
            wrench_closure=wrench_closure,
        )
    X = as_robot_poses(robot, poses)
    if X.ndim != 2:
        X = X.reshape(-1, 6)
    b, G = wrench_set(robot, X, external_wrench_box, acceleration_box)
    margin, fallback = _compiled(
        robot, X[:, :3], False, euler_xyz_to_matrix(X[:, 3:]), b, G, model, wrench_closure
    )
    return _finish(
        robot, X, margin, fallback, model, external_wrench_box, acceleration_box, wrench_closure
    )


def orientation_margins(
    robot: Robot,
    points: Array,
    orientations: Array | None,
    *,
    model: GeometricModel = "I",
    external_wrench_box: tuple[Array, Array] | None = None,
    acceleration_box: tuple[Array, Array] | None = None,
    wrench_closure: bool = False,
) -> BatchMargins:
    """Margins (K n,) [N] of every position (n, 3) [m] at every orientation (K, 3) (XYZ Euler
    [rad]; None = upright, K = 1), orientation-major (entry j n + i: position i, orientation j):
    :func:`pose_margins` of those K n poses without building them. The wrench set (gravity and
    the boxes, zero twist) depends on the orientation only, so it is computed K times, not K n.
    """
    O = np.zeros((1, 3)) if orientations is None else np.asarray(orientations, dtype=float)
    n, K = points.shape[0], O.shape[0]
    if not compiled_case(robot, model, wrench_closure):
        poses = np.concatenate([np.hstack([points, np.broadcast_to(o, (n, 3))]) for o in O])
        return reference_pose_margins(
            robot,
            poses,
            model=model,
            external_wrench_box=external_wrench_box,
            acceleration_box=acceleration_box,
            wrench_closure=wrench_closure,
        )
    at = np.hstack([np.zeros((K, 3)), O])
    b, G = wrench_set(robot, at, external_wrench_box, acceleration_box)
    margin, fallback = _compiled(
        robot, points, True, euler_xyz_to_matrix(O), b, G, model, wrench_closure
    )
    if not fallback.any():
        return BatchMargins(margin, fallback)
    k = np.flatnonzero(fallback)
    poses = np.hstack([points[k % n], O[k // n]])
    return _finish(
        robot,
        poses,
        margin,
        fallback,
        model,
        external_wrench_box,
        acceleration_box,
        wrench_closure,
        k,
    )


def _finish(
    robot: Robot,
    poses: Array,
    margin: Array,
    fallback: BoolArray,
    model: GeometricModel,
    ebox: tuple[Array, Array] | None,
    abox: tuple[Array, Array] | None,
    closure: bool,
    where: npt.NDArray[np.intp] | None = None,
) -> BatchMargins:
    """The kernel's flagged poses through the reference path: ``poses`` are all N poses
    (``where`` None) or only the flagged ones at indices ``where``. lp_mask: the reference's."""
    k = np.flatnonzero(fallback) if where is None else where
    lp_mask = np.zeros(margin.shape[0], dtype=bool)
    if k.size:
        ref = reference_pose_margins(
            robot,
            poses[k] if where is None else poses,
            model=model,
            external_wrench_box=ebox,
            acceleration_box=abox,
            wrench_closure=closure,
        )
        margin[k] = ref.margin
        lp_mask[k] = ref.lp_mask
    return BatchMargins(margin, lp_mask)


def reference_pose_margins(
    robot: Robot,
    poses: Array,
    *,
    model: GeometricModel = "I",
    external_wrench_box: tuple[Array, Array] | None = None,
    acceleration_box: tuple[Array, Array] | None = None,
    wrench_closure: bool = False,
) -> BatchMargins:
    """:func:`pose_margins` in numpy: ``models.kinematics`` geometry and
    :func:`wrench_margins` (LU basis, QR where it is poor, per-pose LP fallback)."""
    W = wrench_matrix(robot, poses, model)
    b, G = wrench_set(robot, poses, external_wrench_box, acceleration_box)
    t_max = np.full(robot.m, np.inf) if wrench_closure else np.asarray(robot.t_max, dtype=float)
    return wrench_margins(W, b, np.asarray(robot.t_min, dtype=float), t_max, G)


__all__ = [
    "MAX_SUBSETS",
    "BatchMargins",
    "compiled_case",
    "lp_margin",
    "orientation_margins",
    "pose_margins",
    "reference_pose_margins",
    "wrench_margins",
    "wrench_set",
]
