"""Batched tension feasibility along a trajectory, and minimal holding tensions.

``distribute_batch`` solves W t = b (b = the wrench the cables must produce, models.dynamics
convention) for N samples at once. Parametrise t = t_p + N λ with t_p = W⁺ b and N (m, r) an
orthonormal null-space basis (one batched complete QR of Wᵀ).

Redundancy r = 2 (both presets): the feasible polygon {λ : t_min ≤ t_p + N λ ≤ t_max} is built
by intersecting every pair of bound lines of two different cables (4·C(m, 2) candidates, 112
for m = 8) and keeping the candidates inside all bounds; the selected tensions are at the
polygon's area centroid (barycenter method, Gouttefarde et al. 2015 — continuous along a path).
Margin: min_i min(t_i − t_min,i, t_max,i − t_i) of the selected tensions (≥ 0 when feasible);
when infeasible, the best (largest) such value over all candidate corners (< 0): how many newtons
the bounds miss by at the least-violating corner.

Other redundancies: per-sample LP (SciPy HiGHS) for the max-uniform-slack point
max s s.t. W t = b, t_min + s ≤ t ≤ t_max − s; its t is the selection and s the margin.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import numpy.typing as npt
from scipy.optimize import linprog

from models.robot import Robot
from solvers.tension.verdict import clamp_applicable
from solvers.trajectory.types import Array, HoldTensions, SampleStatus

_CHUNK = 1024


def particular_and_null(W: Array, b: Array) -> tuple[Array, Array]:
    """t_p = W⁺ b (N, m) and an orthonormal null basis (N, m, m − rank) for full-row-rank W."""
    Wt = np.swapaxes(W, -1, -2)  # (N, m, d)
    d = W.shape[-2]
    Q, R = np.linalg.qr(Wt, mode="complete")  # Q (N, m, m), R (N, m, d)
    Rd = R[:, :d, :]  # (N, d, d) upper triangular
    y = np.linalg.solve(np.swapaxes(Rd, -1, -2), b[..., None])[..., 0]  # Rᵀ y = b
    t_p = np.einsum("nij,nj->ni", Q[:, :, :d], y)
    return t_p, Q[:, :, d:]


def least_norm(W: Array, b: Array) -> Array:
    """t = W⁺ b = Wᵀ (W Wᵀ)⁻¹ b (N, m) for full-row-rank W (N, d, m), b (N, d); rank-deficient
    samples get the SVD pseudo-inverse, non-finite ones NaN."""
    G = np.einsum("nim,njm->nij", W, W)
    try:
        y = np.linalg.solve(G, b[..., None])[..., 0]
        return np.einsum("nim,ni->nm", W, y)
    except np.linalg.LinAlgError:
        out = np.full((W.shape[0], W.shape[2]), np.nan)
        for k in range(W.shape[0]):
            if np.isfinite(W[k]).all() and np.isfinite(b[k]).all():
                out[k] = np.linalg.pinv(W[k]) @ b[k]
        return out


def _pairs(m: int) -> tuple[Array, Array, Array, Array]:
    I, K, BI, BK = [], [], [], []
    for i, k in combinations(range(m), 2):
        for bi in (0, 1):
            for bk in (0, 1):
                I.append(i)
                K.append(k)
                BI.append(bi)
                BK.append(bk)
    return (np.array(I), np.array(K), np.array(BI), np.array(BK))


def _polygon_chunk(
    t_p: Array, Nb: Array, lo: Array, hi: Array, tol: float
) -> tuple[Array, Array, Array, Array]:
    n, m = t_p.shape
    I, K, BI, BK = _pairs(m)
    bounds = np.stack([lo, hi])  # (2, m)
    ni, nk = Nb[:, I, :], Nb[:, K, :]  # (n, P, 2)
    ri = bounds[BI, I] - t_p[:, I]
    rk = bounds[BK, K] - t_p[:, K]
    det = ni[..., 0] * nk[..., 1] - ni[..., 1] * nk[..., 0]
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    lam = np.stack(
        [(ri * nk[..., 1] - rk * ni[..., 1]) / det, (ni[..., 0] * rk - nk[..., 0] * ri) / det],
        axis=-1,
    )  # (n, P, 2)
    mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    dev = t_p - mid  # (n, m)
    # slack_c = min_i (half_i − |t_i − mid_i|), accumulated cable by cable on (n, P) arrays
    l0, l1 = lam[..., 0], lam[..., 1]
    slack = np.full(l0.shape, np.inf)
    which = np.zeros(l0.shape, dtype=np.intp)  # the cable limiting each candidate corner
    for i in range(m):
        ti = l0 * Nb[:, i, 0:1]
        ti += l1 * Nb[:, i, 1:2]
        ti += dev[:, i : i + 1]
        np.abs(ti, out=ti)
        np.subtract(half[i], ti, out=ti)
        which[ti < slack] = i
        np.minimum(slack, ti, out=slack)
    slack[~ok] = -np.inf
    valid = slack >= -tol
    count = valid.sum(axis=1)
    feasible = count > 0
    # the valid corners first (every one of them: a vertex where several bound lines meet is
    # found once per pair, so the count can exceed the 2m edges), then the area centroid
    keep = max(1, int(count.max())) if count.size else 1
    sel = np.argsort(~valid, axis=1, kind="stable")[:, :keep]
    lam = np.take_along_axis(lam, sel[..., None], axis=1)
    valid = np.take_along_axis(valid, sel, axis=1)
    w = valid.astype(float)
    cnt = np.maximum(count, 1)[:, None]
    mean = (lam * w[..., None]).sum(axis=1) / cnt  # inside the (convex) polygon
    ang = np.arctan2(lam[..., 1] - mean[:, 1:2], lam[..., 0] - mean[:, 0:1])
    ang = np.where(valid, ang, np.inf)
    order = np.argsort(ang, axis=1)
    ls = np.take_along_axis(lam, order[..., None], axis=1)
    vs = np.take_along_axis(valid, order, axis=1)
    P = lam.shape[1]
    j = np.arange(P)[None, :]
    nxt = np.where(j + 1 < count[:, None], j + 1, 0)
    ln = np.take_along_axis(ls, nxt[..., None], axis=1)
    x0 = np.where(vs, ls[..., 0] - mean[:, :1], 0.0)
    y0 = np.where(vs, ls[..., 1] - mean[:, 1:], 0.0)
    x1 = np.where(vs, ln[..., 0] - mean[:, :1], 0.0)
    y1 = np.where(vs, ln[..., 1] - mean[:, 1:], 0.0)
    cross = x0 * y1 - x1 * y0
    area = 0.5 * cross.sum(axis=1)
    cx = ((x0 + x1) * cross).sum(axis=1)
    cy = ((y0 + y1) * cross).sum(axis=1)
    # a polygon of (numerically) zero area is a segment or a point: the mean of its corners;
    # the size is taken over the valid corners only (invalid ones may lie arbitrarily far)
    size = (np.abs(x0) + np.abs(y0)).max(axis=1)
    big = np.abs(area) > 1e-9 * np.maximum(1.0, size) ** 2
    safe = np.where(big, area, 1.0)
    centre = mean + np.where(big[:, None], np.stack([cx, cy], axis=1) / (6.0 * safe[:, None]), 0.0)
    tens = t_p + np.einsum("nmr,nr->nm", Nb, centre)
    slacks = np.minimum(tens - lo, hi - tens)
    best = np.argmax(slack, axis=1)
    margin = np.where(feasible, slacks.min(axis=1), slack.max(axis=1))
    cable = np.where(
        feasible, np.argmin(slacks, axis=1), np.take_along_axis(which, best[:, None], axis=1)[:, 0]
    )
    tens = np.where(feasible[:, None], tens, np.nan)
    return tens, feasible, margin, cable


def _lp_max_margin(W: Array, b: Array, lo: Array, hi: Array) -> tuple[Array, bool, float, int]:
    m = W.shape[1]
    # variables [t (m), s]; maximise s
    c = np.zeros(m + 1)
    c[-1] = -1.0
    A_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
    b_ub = np.concatenate([-lo, hi])
    A_eq = np.hstack([W, np.zeros((W.shape[0], 1))])
    res = linprog(
        c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b, bounds=[(None, None)] * (m + 1), method="highs"
    )
    if res.status != 0:
        return np.full(m, np.nan), False, -np.inf, -1
    s = float(res.x[-1])
    t = res.x[:m]
    cable = int(np.argmin(np.minimum(t - lo, hi - t)))
    return (t if s >= -1e-9 else np.full(m, np.nan)), s >= -1e-9, s, cable


def distribute_batch(
    robot: Robot, W: Array, b: Array
) -> tuple[Array, npt.NDArray[np.int8], Array, str]:
    """Tensions (N, m) [N] (NaN where infeasible), status (N,) int8 SampleStatus,
    margins (N,) [N], method name; W (N, d, m), b (N, d) with W t = b (d = robot.dof)."""
    tens, status, marg, method, _ = distribute_batch_detailed(robot, W, b)
    return tens, status, marg, method


def distribute_batch_detailed(
    robot: Robot, W: Array, b: Array
) -> tuple[Array, npt.NDArray[np.int8], Array, str, npt.NDArray[np.intp]]:
    """``distribute_batch`` plus the limiting cable (N,) of each sample: the cable with the
    smallest slack at the selection (feasible) or at the least-violating corner / LP point
    (infeasible); −1 when unknown. Non-finite W or b give infeasible samples (margin −inf)."""
    n, d, m = W.shape
    lo, hi = robot.t_min, robot.t_max
    tens = np.full((n, m), np.nan)
    feas = np.zeros(n, dtype=bool)
    marg = np.full(n, -np.inf)
    cable = np.full(n, -1, dtype=np.intp)
    finite = np.isfinite(W).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)
    idx = np.flatnonzero(finite)
    if m - d == 2:
        tol = 1e-7 * float(np.max(hi))
        for s in range(0, idx.size, _CHUNK):
            chunk = idx[s : s + _CHUNK]
            try:
                parts = [(chunk, particular_and_null(W[chunk], b[chunk]))]
            except np.linalg.LinAlgError:  # a singular pose in the chunk: one by one
                parts = []
                for k in chunk:
                    try:
                        parts.append(
                            (np.array([k]), particular_and_null(W[k : k + 1], b[k : k + 1]))
                        )
                    except np.linalg.LinAlgError:
                        continue  # rank-deficient W: stays infeasible
            for sl, (t_p, Nb) in parts:
                tens[sl], feas[sl], marg[sl], cable[sl] = _polygon_chunk(t_p, Nb, lo, hi, tol)
        method = "barycenter"
    else:
        for k in idx:
            tens[k], feas[k], marg[k], cable[k] = _lp_max_margin(W[k], b[k], lo, hi)
        method = "lp_max_margin"
    # the reply rule: a feasible sample's tensions lie inside [t_min, t_max] exactly (within
    # the check's tolerance before: clamped), an infeasible one's are NaN (null on the wire)
    tens[feas] = clamp_applicable(tens[feas], lo, hi)
    tens[~feas] = np.nan
    marg[feas] = np.maximum(marg[feas], 0.0)
    status = np.where(feas, SampleStatus.FEASIBLE, SampleStatus.INFEASIBLE).astype(np.int8)
    return tens, status, marg, method, cable


def hold_tensions(W: Array, b: Array, lo: Array, hi: Array) -> HoldTensions:
    """Minimal holding tensions: min Σ t s.t. W t = b, lo ≤ t ≤ hi (LP, HiGHS)."""
    m = W.shape[1]
    res = linprog(np.ones(m), A_eq=W, b_eq=b, bounds=list(zip(lo, hi)), method="highs")
    if res.status != 0:
        return HoldTensions(False, np.full(m, np.nan), float("inf"))
    t = clamp_applicable(np.asarray(res.x, dtype=float), lo, hi)  # HiGHS' tolerance: exact
    return HoldTensions(True, t, float(np.abs(W @ t - b).max()))
