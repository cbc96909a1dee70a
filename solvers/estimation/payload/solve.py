"""Solving one information set H θ = f: minimum deviation from the prior, then the bounds.

Bounds: m ≥ ``min_mass`` and the CoM inside the platform box |s_k| ≤ box_k, i.e. the linear
constraints −box_k m ≤ h_k ≤ box_k m. Only when the unconstrained estimate violates them, the
bounded convex QP in θ is solved with CasADi (qpOASES), built once and reused.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from solvers.estimation.payload.linalg import eigh
from solvers.estimation.payload.model import PayloadStatus
from solvers.estimation.payload.uncertainty import (
    ALL_OBSERVABLE,
    OBS_TOL,
    Solved,
    information_scale,
    observability_status,
    observable_components,
    observable_directions,
)

Array = npt.NDArray[np.float64]

_BOUND_TOL = 1e-12  # [kg·m] slack on |h_k| ≤ box_k m


def inside(theta: Array, box: Array, min_mass: float) -> bool:
    """Whether θ (4,) satisfies m ≥ min_mass [kg] and |h_k| ≤ box_k m (box (3,) [m])."""
    m, hx, hy, hz = theta.tolist()
    bx, by, bz = box.tolist()
    tol = _BOUND_TOL
    return (
        m >= min_mass
        and abs(hx) <= bx * m + tol
        and abs(hy) <= by * m + tol
        and abs(hz) <= bz * m + tol
    )


def outside(theta: Array, box: Array, min_mass: float) -> npt.NDArray[np.bool_]:
    """Vectorised ``not inside`` for θ (N, 4) -> (N,) bool."""
    m = theta[:, 0]
    return (m < min_mass) | np.any(
        np.abs(theta[:, 1:]) > box * np.maximum(m, 0)[:, None] + _BOUND_TOL, axis=1
    )


@lru_cache(maxsize=1)
def _bounded_qp() -> ca.Function:
    """Convex QP in θ (4,): min ½θᵀHθ − fᵀθ s.t. lba ≤ A θ (7 rows), built once."""
    H = ca.Sparsity.dense(4, 4)
    A = ca.Sparsity.dense(7, 4)
    opts: dict[str, Any] = {"printLevel": "none", "error_on_fail": False}
    return ca.conic("payload_qp", "qpoases", {"h": H, "a": A}, opts)


def _constraint_matrix(box: Array) -> Array:
    """Rows: m ≥ m_min;  box_k m − h_k ≥ 0;  box_k m + h_k ≥ 0  (7, 4)."""
    A = np.zeros((7, 4))
    A[0, 0] = 1.0
    for k in range(3):
        A[1 + k, 0], A[1 + k, 1 + k] = box[k], -1.0
        A[4 + k, 0], A[4 + k, 1 + k] = box[k], 1.0
    return A


def solve_information(
    H: Array, f: Array, prior: Array, box: Array | None, min_mass: float
) -> Solved:
    """Minimum-deviation-from-prior solution of H θ = f (H (4, 4), f (4,), prior θ (4,)),
    plus the bounds (box (3,) [m] or None, min_mass [kg])."""
    # One scale for all of θ (h = m s per metre of lever is commensurate with m): a near-zero
    # information on h_z stays near zero after scaling (tilt below ~1e-5 rad = unobservable).
    c = information_scale(float(H[0, 0]))
    lam, V = eigh(H * (1.0 / c))
    lo, hi = float(lam[0]), float(lam[-1])
    if lo > OBS_TOL * hi:  # full rank (the common case once orientations vary)
        cov_f = (V / (lam * c)) @ V.T
        theta_f = cov_f @ f
        if box is None or inside(theta_f, box, min_mass):
            return Solved(theta_f, cov_f, ALL_OBSERVABLE, PayloadStatus.OK, 4)
    lam_l = lam.tolist()
    keep_l = observable_directions(lam_l)
    cov = (
        V * np.array([1.0 / (v * c) if k else 0.0 for v, k in zip(lam_l, keep_l, strict=True)])
    ) @ V.T
    theta = cov @ (f - H @ prior)
    theta += prior
    return bound(H, f, theta, cov, V, keep_l, prior, box, min_mass)


def bound(
    H: Array,
    f: Array,
    theta: Array,
    cov: Array,
    V: Array,
    keep: list[bool],
    prior: Array,
    box: Array | None,
    min_mass: float,
) -> Solved:
    """Observability from the null space V[:, ~keep] (V (4, 4) eigenvectors of H, keep (4,)
    its observable directions), then the bounded QP if θ (4,) violates the bounds."""
    rank = sum(keep)
    observable = np.array(observable_components(V, keep))
    status = observability_status(rank == 4)
    if box is None or inside(theta, box, min_mass):
        return Solved(theta, cov, observable, status, rank)
    # Regularise the unobservable directions towards the prior so the QP is strictly convex.
    Vu = V[:, [j for j, k in enumerate(keep) if not k]]
    Hq = H + 1e-8 * max(float(np.trace(H)), 1.0) * (Vu @ Vu.T)
    g = -(f + (Hq - H) @ prior)
    qp = _bounded_qp()
    sol = qp(
        h=Hq,
        g=g,
        a=_constraint_matrix(box),
        lba=np.r_[min_mass, np.zeros(6)],
        uba=np.full(7, np.inf),
        lbx=-np.inf,
        ubx=np.inf,
    )
    if not qp.stats().get("success", False):
        return Solved(theta, cov, observable, PayloadStatus.SOLVER_FAILED, rank)
    theta_b = np.asarray(sol["x"]).ravel()
    return Solved(theta_b, cov, observable, PayloadStatus.BOUNDS_ACTIVE, rank)
