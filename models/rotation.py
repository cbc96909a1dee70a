"""Orientation conventions (design §3).

On the wire, orientation is XYZ Euler angles φ = [φx, φy, φz] with R = Rz(φz)·Ry(φy)·Rx(φx)
(thesis Eq. 3.2). Inside, rotation matrices; derivatives use the small-rotation twist
δX = [δp, δθ] with δθ the rotation vector expressed in the base frame F_b.
All functions accept a single item or a leading batch dimension.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def euler_xyz_to_matrix(phi: npt.ArrayLike) -> Array:
    """R = Rz·Ry·Rx from angles φ (..., 3) [rad] -> (..., 3, 3)."""
    phi = np.asarray(phi, dtype=float)
    cx, cy, cz = np.cos(phi[..., 0]), np.cos(phi[..., 1]), np.cos(phi[..., 2])
    sx, sy, sz = np.sin(phi[..., 0]), np.sin(phi[..., 1]), np.sin(phi[..., 2])
    R = np.empty(phi.shape[:-1] + (3, 3))
    R[..., 0, 0] = cz * cy
    R[..., 0, 1] = cz * sy * sx - sz * cx
    R[..., 0, 2] = cz * sy * cx + sz * sx
    R[..., 1, 0] = sz * cy
    R[..., 1, 1] = sz * sy * sx + cz * cx
    R[..., 1, 2] = sz * sy * cx - cz * sx
    R[..., 2, 0] = -sy
    R[..., 2, 1] = cy * sx
    R[..., 2, 2] = cy * cx
    return R


def rotation_tuple(ax: float, ay: float, az: float) -> tuple[float, ...]:
    """R = Rz(az)·Ry(ay)·Rx(ax) row-major as 9 plain floats [rad] -> (r00, r01, …, r22).

    The scalar form of :func:`euler_xyz_to_matrix` for per-cycle code (no numpy call); the
    compiled copy in ``solvers.tension.kernel.compiled`` is tested against it.
    """
    cx, sx, cy, sy = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay)
    cz, sz = math.cos(az), math.sin(az)
    return (
        cz * cy,
        cz * sy * sx - sz * cx,
        cz * sy * cx + sz * sx,
        sz * cy,
        sz * sy * sx + cz * cx,
        sz * sy * cx - cz * sx,
        -sy,
        cy * sx,
        cy * cx,
    )


def matrix_to_euler_xyz(R: npt.ArrayLike) -> Array:
    """Inverse of :func:`euler_xyz_to_matrix` (..., 3, 3) -> (..., 3) [rad], φy in [-π/2, π/2]."""
    R = np.asarray(R, dtype=float)
    phi = np.empty(R.shape[:-2] + (3,))
    phi[..., 1] = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    phi[..., 0] = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    phi[..., 2] = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return phi


def skew(v: npt.ArrayLike) -> Array:
    """Skew-symmetric matrix [v]x with [v]x w = v × w; v (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1] = -v[..., 2]
    S[..., 0, 2] = v[..., 1]
    S[..., 1, 0] = v[..., 2]
    S[..., 1, 2] = -v[..., 0]
    S[..., 2, 0] = -v[..., 1]
    S[..., 2, 1] = v[..., 0]
    return S


def rotation_vector_to_matrix(theta: npt.ArrayLike) -> Array:
    """Rodrigues: rotation vector θ (3,) [rad] -> R (3, 3)."""
    theta = np.asarray(theta, dtype=float)
    angle = float(np.linalg.norm(theta))
    K = skew(theta)
    if angle < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + np.sin(angle) / angle * K + (1.0 - np.cos(angle)) / angle**2 * (K @ K)


def euler_rates_to_omega_matrix(phi: npt.ArrayLike) -> Array:
    """E(φ) with ω = E(φ) φ̇ for R = Rz·Ry·Rx; φ (3,) -> (3, 3).

    ω = φ̇z z + φ̇y Rz y + φ̇x Rz Ry x, all in the base frame.
    """
    phi = np.asarray(phi, dtype=float)
    cy, sy = np.cos(phi[1]), np.sin(phi[1])
    cz, sz = np.cos(phi[2]), np.sin(phi[2])
    return np.array([[cz * cy, -sz, 0.0], [sz * cy, cz, 0.0], [-sy, 0.0, 1.0]])


def perturb_pose(pose: npt.ArrayLike, twist: npt.ArrayLike) -> Array:
    """Apply a twist δX = [δp, δθ] (δθ rotation vector in F_b) to pose [p, φ] -> new pose (6,)."""
    pose = np.asarray(pose, dtype=float)
    twist = np.asarray(twist, dtype=float)
    R = rotation_vector_to_matrix(twist[3:]) @ euler_xyz_to_matrix(pose[3:])
    return np.concatenate([pose[:3] + twist[:3], matrix_to_euler_xyz(R)])
