"""Euler-rate <-> angular-velocity maps for R = Rz·Ry·Rx, batched.

ω = E(φ) φ̇ with E = [[cz cy, −sz, 0], [sz cy, cz, 0], [−sy, 0, 1]] (F_b). Differentiating,
ω̇ = E φ̈ + Ė φ̇ and ω̈ = E φ⃛ + 2 Ė φ̈ + Ë φ̇, where E depends on φy, φz only:
Ė = E_y φ̇y + E_z φ̇z, Ë = E_y φ̈y + E_z φ̈z + E_yy φ̇y² + 2 E_yz φ̇y φ̇z + E_zz φ̇z².
"""

from __future__ import annotations

import numpy as np

from solvers.trajectory.types import Array


def _E_parts(phi: Array) -> tuple[Array, Array, Array, Array, Array, Array]:
    """E, ∂E/∂φy, ∂E/∂φz, ∂²E/∂φy², ∂²E/∂φy∂φz, ∂²E/∂φz² for φ (N, 3) -> each (N, 3, 3)."""
    cy, sy = np.cos(phi[:, 1]), np.sin(phi[:, 1])
    cz, sz = np.cos(phi[:, 2]), np.sin(phi[:, 2])
    n = phi.shape[0]
    E, Ey, Ez, Eyy, Eyz, Ezz = (np.zeros((n, 3, 3)) for _ in range(6))
    E[:, 0, 0], E[:, 0, 1] = cz * cy, -sz
    E[:, 1, 0], E[:, 1, 1] = sz * cy, cz
    E[:, 2, 0], E[:, 2, 2] = -sy, 1.0
    Ey[:, 0, 0], Ey[:, 1, 0], Ey[:, 2, 0] = -cz * sy, -sz * sy, -cy
    Ez[:, 0, 0], Ez[:, 0, 1] = -sz * cy, -cz
    Ez[:, 1, 0], Ez[:, 1, 1] = cz * cy, -sz
    Eyy[:, 0, 0], Eyy[:, 1, 0], Eyy[:, 2, 0] = -cz * cy, -sz * cy, sy
    Eyz[:, 0, 0], Eyz[:, 1, 0] = sz * sy, -cz * sy
    Ezz[:, 0, 0], Ezz[:, 0, 1] = -cz * cy, sz
    Ezz[:, 1, 0], Ezz[:, 1, 1] = -sz * cy, -cz
    return E, Ey, Ez, Eyy, Eyz, Ezz


def _mv(M: Array, x: Array) -> Array:
    return np.einsum("nij,nj->ni", M, x)


def euler_to_body_rates(X: Array, Xd: Array, Xdd: Array, Xddd: Array) -> tuple[Array, Array, Array]:
    """Pose-coordinate derivatives (N, 6) -> twist [ṗ, ω], accel [p̈, ω̇], jerk [p⃛, ω̈] (N, 6)."""
    phi, d1, d2, d3 = X[:, 3:], Xd[:, 3:], Xdd[:, 3:], Xddd[:, 3:]
    E, Ey, Ez, Eyy, Eyz, Ezz = _E_parts(phi)
    dy, dz = d1[:, 1, None, None], d1[:, 2, None, None]
    Ed = Ey * dy + Ez * dz
    Edd = (
        Ey * d2[:, 1, None, None]
        + Ez * d2[:, 2, None, None]
        + Eyy * dy**2
        + 2.0 * Eyz * dy * dz
        + Ezz * dz**2
    )
    w = _mv(E, d1)
    wd = _mv(E, d2) + _mv(Ed, d1)
    wdd = _mv(E, d3) + 2.0 * _mv(Ed, d2) + _mv(Edd, d1)
    twist = np.concatenate([Xd[:, :3], w], axis=1)
    accel = np.concatenate([Xdd[:, :3], wd], axis=1)
    jerk = np.concatenate([Xddd[:, :3], wdd], axis=1)
    return twist, accel, jerk


def body_to_euler_rates(pose: Array, twist: Array, accel: Array) -> tuple[Array, Array]:
    """One state: twist [ṗ, ω], accel [p̈, ω̇] (6,) -> Ẋ, Ẍ in pose coordinates (6,).

    φ̇ = E⁻¹ ω, φ̈ = E⁻¹ (ω̇ − Ė φ̇). Singular at φy = ±π/2 (gimbal lock).
    """
    if not (np.any(twist[3:]) or np.any(accel[3:])):
        return twist.copy(), accel.copy()
    E, Ey, Ez, *_ = _E_parts(pose[None, 3:])
    phid = np.linalg.solve(E[0], twist[3:])
    Ed = Ey[0] * phid[1] + Ez[0] * phid[2]
    phidd = np.linalg.solve(E[0], accel[3:] - Ed @ phid)
    return (np.concatenate([twist[:3], phid]), np.concatenate([accel[:3], phidd]))
