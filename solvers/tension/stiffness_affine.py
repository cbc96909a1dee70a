"""Platform stiffness as an affine function of the polygon coordinates λ (thesis §2.6, §4.3.3).

K(t) = K_p + K_a(t): K_p = W K_l Wᵀ does not depend on the tensions (k_i = E S / l_total with the
dead lengths), K_a(t) = −(dW/dX) t is linear in t. On the feasible polygon t = t_p + N λ, so

    K(λ) = K_0 + λ_1 K_1 + λ_2 K_2,   K_0 = K_p + K_a(t_p),  K_j = K_a(N[:, j]),

and the displacement along the unit direction d under the small wrench δw is
δp_d(λ) = dᵀ K(λ)⁻¹ δw (Eq. 4.13–4.14). Builders:

- :func:`affine_stiffness` (any model, via ``models.stiffness.stiffness_matrix``: three calls);
- :func:`affine_stiffness_point` (model I / point exit points, closed form, one pass) and
  :func:`affine_stiffness_rotated` (the same in fewer numpy calls: the hot path). They use
  the per-cable expression of ``models/stiffness.py`` rewritten with outer products
  (b = R b_i, m = b × u, B = [b]ₓ, s = t / l):
  TL = s (I − u uᵀ), TR = −s (B + u mᵀ), BL = s (B − m uᵀ),
  BR = −t (b uᵀ − (u·b) I) − s (b bᵀ − |b|² I + m mᵀ).
  Tests check both against ``models.stiffness``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.dynamics import gravity_stiffness
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry
from models.robot import Robot
from models.rotation import skew
from models.stiffness import stiffness_matrix
from solvers.tension.linalg import eigvalsh, solve, solve_many

Array = npt.NDArray[np.float64]

#: default SOTDA probe δw_e (6,) [N, N·m]: 1 N along y_b (the ROWC water jet, §4.6)
DEFAULT_DIRECTION: tuple[float, ...] = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class AffineStiffness:
    """K(λ) = K0 + λ1 K1 + λ2 K2 (each (6, 6)); probe δw (6,); unit direction d (6,)."""

    K0: Array
    K1: Array
    K2: Array
    probe: Array
    direction: Array

    def matrix(self, lam: npt.ArrayLike) -> Array:
        """K at λ (..., 2) -> (..., 6, 6)."""
        lam = np.asarray(lam, dtype=float)
        return self.K0 + lam[..., 0, None, None] * self.K1 + lam[..., 1, None, None] * self.K2

    def displacement(self, lam: npt.ArrayLike) -> Array:
        """δp_d(λ) = dᵀ K(λ)⁻¹ δw (...,) [m or rad]."""
        K = self.matrix(lam)
        rhs = np.broadcast_to(self.probe, K.shape[:-1])[..., None]
        x = solve_many(K, rhs)[..., 0]
        return np.asarray(x @ self.direction, dtype=np.float64)

    def stability(self, lam: npt.ArrayLike) -> Array:
        """Smallest eigenvalue of the symmetric part of K(λ) (...,): stable where > 0."""
        K = self.matrix(lam)
        return eigvalsh(0.5 * (K + np.swapaxes(K, -1, -2)))[..., 0]

    def displacement_one(self, lam: Array) -> float:
        """δp_d at one λ (2,) (single LAPACK solve)."""
        K = self.K0 + float(lam[0]) * self.K1 + float(lam[1]) * self.K2
        return float(solve(K, self.probe) @ self.direction)

    def twist(self, lam: npt.ArrayLike) -> Array:
        """δX(λ) = K(λ)⁻¹ δw (..., 6)."""
        K = self.matrix(lam)
        rhs = np.broadcast_to(self.probe, K.shape[:-1])[..., None]
        return solve_many(K, rhs)[..., 0]

    def gradient_hessian(self, lam: npt.ArrayLike) -> tuple[float, Array, Array]:
        """f, ∇f (2,), ∇²f (2, 2) of f(λ) = dᵀ K(λ)⁻¹ δw at one λ."""
        K = self.matrix(lam)
        x = solve(K, self.probe)  # K⁻¹ δw
        y = solve(np.ascontiguousarray(K.T), self.direction)  # K⁻ᵀ d
        Ks = (self.K1, self.K2)
        Kx = [Kj @ x for Kj in Ks]
        g = np.array([-(y @ v) for v in Kx])
        KiKx = [solve(K, v) for v in Kx]
        H = np.empty((2, 2))
        for j in range(2):
            for k in range(2):
                H[j, k] = y @ (Ks[j] @ KiKx[k]) + y @ (Ks[k] @ KiKx[j])
        return float(y @ self.probe), g, H


@dataclass(frozen=True, eq=False)
class AffineStiffnessR:
    """K(λ) = K0 + Σ_j λ_j Ks[j] at any redundancy r: K0 (d, d), Ks (r, d, d); probe δw (d,);
    unit direction d (d,). d = the rows of W (6 rigid platform, 3 point mass)."""

    K0: Array
    Ks: Array
    probe: Array
    direction: Array

    @classmethod
    def from_pair(cls, stiff: AffineStiffness) -> AffineStiffnessR:
        """The r = 2 form as an r-coordinate one (same matrices)."""
        return cls(stiff.K0, np.stack([stiff.K1, stiff.K2]), stiff.probe, stiff.direction)

    def matrix(self, lam: npt.ArrayLike) -> Array:
        """K at λ (..., r) -> (..., d, d)."""
        lam = np.asarray(lam, dtype=float)
        return self.K0 + np.tensordot(lam, self.Ks, axes=(-1, 0))

    def displacement(self, lam: npt.ArrayLike) -> Array:
        """δp_d(λ) = dᵀ K(λ)⁻¹ δw (...,) [m or rad]."""
        K = self.matrix(lam)
        rhs = np.broadcast_to(self.probe, K.shape[:-1])[..., None]
        return np.asarray(solve_many(K, rhs)[..., 0] @ self.direction, dtype=np.float64)

    def stability(self, lam: npt.ArrayLike) -> Array:
        """Smallest eigenvalue of the symmetric part of K(λ) (...,): stable where > 0."""
        K = self.matrix(lam)
        return eigvalsh(0.5 * (K + np.swapaxes(K, -1, -2)))[..., 0]

    def displacement_one(self, lam: Array) -> float:
        """δp_d at one λ (r,) (single LAPACK solve)."""
        return float(solve(self.matrix(lam), self.probe) @ self.direction)

    def gradient_hessian(self, lam: npt.ArrayLike) -> tuple[float, Array, Array]:
        """f, ∇f (r,), ∇²f (r, r) of f(λ) = dᵀ K(λ)⁻¹ δw at one λ (r,).

        With x = K⁻¹ δw and y = K⁻ᵀ d: ∂f/∂λ_j = −yᵀ K_j x and
        ∂²f/∂λ_j∂λ_k = yᵀ K_j K⁻¹ K_k x + yᵀ K_k K⁻¹ K_j x.
        """
        K = self.matrix(lam)
        x = solve(K, self.probe)
        y = solve(np.ascontiguousarray(K.T), self.direction)
        Kx = self.Ks @ x  # (r, d): K_j x
        yK = y @ self.Ks  # (r, d): yᵀ K_j
        KiKx = solve(K, np.ascontiguousarray(Kx.T))  # (d, r): K⁻¹ K_k x
        C = yK @ KiKx  # C_jk = yᵀ K_j K⁻¹ K_k x
        return float(y @ self.probe), -(yK @ x), C + C.T


#: |δw_i| bound of a SOTDA probe direction [N, N·m]; equal to the wire's MAX_WRENCH (a test
#: keeps them equal: api_schemas may not import solvers)
MAX_PROBE = 1e7


def unit_direction(direction: npt.ArrayLike) -> tuple[Array, Array]:
    """(probe δw, unit d) from the user's direction vector (6,): δw = direction as given.

    Raises InvalidInputError (field "direction") unless it is 6 finite values within
    ±MAX_PROBE, not all zero.
    """
    try:
        probe = np.array(direction, dtype=float).reshape(6)
    except (TypeError, ValueError):
        raise InvalidInputError("expected 6 numbers", field="direction") from None
    if not np.all(np.isfinite(probe)):
        raise InvalidInputError("must be finite (no NaN or inf)", field="direction")
    scale = float(np.abs(probe).max())
    if not scale > 0.0:
        raise InvalidInputError("must be non-zero", field="direction")
    if scale > MAX_PROBE:
        # the probe is a wrench: K⁻¹ δw and its squares must stay far from overflow
        raise InvalidInputError(
            f"entries must be within ±{MAX_PROBE:g} (N, N·m)", field="direction"
        )
    unit = probe / scale  # scaled first: the norm of a tiny vector would underflow
    return probe, unit / float(np.linalg.norm(unit))


def affine_stiffness(
    robot: Robot,
    pose: Array,
    t_p: Array,
    N: Array,
    probe: Array,
    direction: Array,
    model: GeometricModel = "I",
) -> AffineStiffness:
    """Affine K(λ) from three calls of ``models.stiffness.stiffness_matrix`` (any model)."""
    S0 = stiffness_matrix(robot, pose, t_p, model)
    Ka1 = stiffness_matrix(robot, pose, N[:, 0], model).K_a
    Ka2 = stiffness_matrix(robot, pose, N[:, 1], model).K_a
    return AffineStiffness(S0.K, Ka1, Ka2, probe, direction)


def stiffness_blocks_point(
    u: Array, b: Array, lengths: Array, k: Array, coeffs: Array
) -> tuple[Array, Array]:
    """K_p (6, 6) and K_a(c) (r, 6, 6) for coefficient vectors coeffs (r, m), model I.

    u (m, 3) unit vectors B→A; b (m, 3) = R b_i; lengths (m,) l_i [m]; k (m,) [N/m].
    """
    m = u.shape[0]
    F = np.empty((m, 9))
    F[:, 0:3] = u
    F[:, 6:9] = b
    bT, uT = b.T, u.T
    F[:, 3] = bT[1] * uT[2] - bT[2] * uT[1]
    F[:, 4] = bT[2] * uT[0] - bT[0] * uT[2]
    F[:, 5] = bT[0] * uT[1] - bT[1] * uT[0]
    s = coeffs / lengths  # (r, m)
    # weighted outer products: rows 0 = k (K_p), 1..r = s, r+1..2r = c
    wts = np.concatenate([k[None, :], s, coeffs], axis=0)
    O = (wts[:, :, None] * F).transpose(0, 2, 1) @ F  # (1 + 2r, 9, 9)
    r = coeffs.shape[0]
    Kp = O[0, :6, :6]
    Os, Oc = O[1 : 1 + r], O[1 + r :]
    sum_s = s.sum(axis=1)  # (r,)
    ub = (u * b).sum(axis=1)
    bb = (b * b).sum(axis=1)
    c_ub = coeffs @ ub
    s_bb = s @ bb
    sb = s @ b  # (r, 3): Σ s b  -> [Σ s b]ₓ
    Bx = skew(sb)
    eye = np.eye(3)
    out = np.empty((r, 6, 6))
    uu = Os[:, 0:3, 0:3]
    um = Os[:, 0:3, 3:6]
    mm = Os[:, 3:6, 3:6]
    bbT = Os[:, 6:9, 6:9]
    buT = Oc[:, 6:9, 0:3]
    out[:, :3, :3] = sum_s[:, None, None] * eye - uu
    out[:, :3, 3:] = -(Bx + um)
    out[:, 3:, :3] = Bx - np.swapaxes(um, 1, 2)
    out[:, 3:, 3:] = -(buT - c_ub[:, None, None] * eye) - (bbT - s_bb[:, None, None] * eye + mm)
    return Kp, out


def platform_blocks(anchor_points: Array) -> Array:
    """Q^p_i = [[I, −[b]ₓ], [[b]ₓ, |b|² I − b bᵀ]] per cable in F_p, flattened (m, 36)."""
    m = anchor_points.shape[0]
    Q = np.zeros((m, 6, 6))
    Bx = skew(anchor_points)
    Q[:, :3, :3] = np.eye(3)
    Q[:, :3, 3:] = -Bx
    Q[:, 3:, :3] = Bx
    bb = (anchor_points * anchor_points).sum(axis=1)
    Q[:, 3:, 3:] = (
        bb[:, None, None] * np.eye(3) - anchor_points[:, :, None] * anchor_points[:, None, :]
    )
    return Q.reshape(m, 36)


_I3 = np.eye(3)


def affine_stiffness_rotated(
    Qp: Array,
    R: Array,
    W: Array,
    u: Array,
    b: Array,
    lengths: Array,
    k: Array,
    t_p: Array,
    N: Array,
    probe: Array,
    direction: Array,
) -> AffineStiffness:
    """Affine K(λ) for point exit points, hot-path form.

    With w_i the wrench column, L_i = [I, −[b_i]ₓ] and Q_i = L_iᵀ L_i = T Q^p_i Tᵀ
    (T = diag(R, R), Q^p_i from :func:`platform_blocks`), the per-cable active stiffness is
    K_a,i = t_i [(Q_i − w_i w_iᵀ) / l_i + diag(0, (u_i·b_i) I − b_i u_iᵀ)] and
    K_p = Σ k_i w_i w_iᵀ (same expression as :func:`stiffness_blocks_point`).
    """
    m = W.shape[1]
    coeffs = np.empty((3, m))
    coeffs[0] = t_p
    coeffs[1:] = N.T
    s = coeffs / lengths
    Wt = W.T
    ww = (Wt[:, :, None] * Wt[:, None, :]).reshape(m, 36)
    T = np.zeros((6, 6))
    T[:3, :3] = R
    T[3:, 3:] = R
    A = T @ (s @ Qp).reshape(3, 6, 6) @ T.T
    A -= (s @ ww).reshape(3, 6, 6)
    cub = coeffs @ (u * b).sum(axis=1)
    A[:, 3:, 3:] += cub[:, None, None] * _I3 - b.T @ (coeffs[:, :, None] * u)
    Kp = (k @ ww).reshape(6, 6)
    return AffineStiffness(Kp + A[0], A[1], A[2], probe, direction)


def affine_stiffness_point(
    u: Array,
    b: Array,
    lengths: Array,
    k: Array,
    t_p: Array,
    N: Array,
    probe: Array,
    direction: Array,
) -> AffineStiffness:
    """Affine K(λ) for point exit points (model I) in one vectorised pass."""
    coeffs = np.stack([t_p, N[:, 0], N[:, 1]])
    Kp, Ka = stiffness_blocks_point(u, b, lengths, k, coeffs)
    return AffineStiffness(Kp + Ka[0], Ka[1], Ka[2], probe, direction)


def probe_in_rows(direction: npt.ArrayLike, rows: npt.NDArray[np.intp]) -> tuple[Array, Array]:
    """(probe δw (d,), unit d (d,)) for the robot's rows (``Robot.wrench_rows``) from the
    user's direction (6,).

    Raises InvalidInputError (field "direction") as :func:`unit_direction`, and when the
    direction has a component the robot cannot take (e.g. a moment on a point mass).
    """
    probe, unit = unit_direction(direction)
    if len(rows) == 6:
        return probe, unit
    outside = np.delete(probe, rows)
    if np.any(outside != 0.0):
        raise InvalidInputError(
            f"this robot's wrench has the rows {rows.tolist()} only: the probe's other "
            "components must be zero",
            field="direction",
        )
    sub = probe[rows]
    return sub, sub / float(np.linalg.norm(sub))


def affine_stiffness_general(
    robot: Robot,
    pose: Array,
    t_p: Array,
    N: Array,
    probe: Array,
    direction: Array,
    model: GeometricModel = "I",
) -> AffineStiffnessR:
    """K(λ) = K0 + Σ_j λ_j K_j (d × d, the robot's rows) for t = t_p + N λ, N (m, r), any r.

    Model I (or no pulleys): :func:`stiffness_blocks_point` in one pass over the r + 1
    coefficient vectors, plus K_g (CoM off P); model II: r + 1 calls of
    ``models.stiffness.stiffness_matrix``. probe, direction (d,) from :func:`probe_in_rows`.
    A point mass has no rotational stiffness: its block is the translational 3 × 3 one
    (K_p = Σ k_i u_i u_iᵀ, K_a = Σ t_i (I − u_i u_iᵀ) / l_i, symmetric).
    """
    rows = robot.wrench_rows
    if model == "I" or not robot.has_pulleys:
        geom = cable_geometry(robot, pose, "I")
        k = robot.stiffness_coefficients / (geom.lengths + robot.dead_lengths)
        coeffs = np.vstack([t_p[None, :], N.T])
        Kp, Ka = stiffness_blocks_point(
            geom.unit_vectors, geom.anchors, geom.free_lengths, k, coeffs
        )
        K0 = Kp + Ka[0]
        if robot.dof == 6:
            K0 = K0 + gravity_stiffness(robot, pose)
        Ks = Ka[1:]
    else:
        K0 = stiffness_matrix(robot, pose, t_p, model).K
        Ks = np.stack(
            [stiffness_matrix(robot, pose, N[:, j], model).K_a for j in range(N.shape[1])]
        )
    ix = np.ix_(rows, rows)
    return AffineStiffnessR(
        np.ascontiguousarray(K0[ix]),
        np.ascontiguousarray(Ks[:, rows][:, :, rows]),
        probe,
        direction,
    )


__all__ = [
    "DEFAULT_DIRECTION",
    "AffineStiffness",
    "AffineStiffnessR",
    "affine_stiffness_general",
    "probe_in_rows",
    "affine_stiffness",
    "affine_stiffness_point",
    "affine_stiffness_rotated",
    "platform_blocks",
    "stiffness_blocks_point",
    "unit_direction",
]
