"""Rigid-platform dynamics (thesis §2.3, Eq. 2.18–2.24).

Dynamic equilibrium (Eq. 2.18, design §3)::

    W t − 𝕀_p v̇ − C v + w_e + w_g = 0      ⇔      W t = 𝕀_p v̇ + C v − w_g − w_e

with v = [ṗ, ω] the platform twist (velocity of the origin P of F_p and angular velocity, both in
F_b) and v̇ = [p̈, ω̇] its time derivative. With MS_p = R m s_p the first moment of the platform
about P in F_b (s_p the CoM in F_p) and [·]x the skew matrix:

    𝕀_p = [[m I₃, −[MS_p]x], [[MS_p]x, I_P]]                      (Eq. 2.21)
    I_P = R I_G Rᵀ − [MS_p]x [MS_p]x / m    (Huygens–Steiner, about P; Eq. 2.22)
    C v = [ω × (ω × MS_p) ;  ω × (I_P ω)]                          (Eq. 2.23)

This is Newton–Euler about the (moving) body point P: f = m a_G and n_P = Ḣ_G + (G − P) × f.
:func:`dynamic_wrench` returns the right-hand side, the wrench the cables must produce, so a
tension distribution solves ``W t = dynamic_wrench(...)``; at rest it reduces to −(w_g + w_e).

Every function accepts one pose (6,) or a batch (N, 6) (and matching twists/accelerations);
shapes below write (...,) for the optional batch dimension.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.kinematics import as_poses, check_planar_rates
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix, skew
from models.statics import gravity_wrench

Array = npt.NDArray[np.float64]
SpatialInertia = Array  # (..., 6, 6) [kg, kg·m, kg·m²]


def _mass_com(robot: Robot, mass: float | None, com: npt.ArrayLike | None) -> tuple[float, Array]:
    m = float(robot.platform.mass if mass is None else mass)
    s = np.asarray(robot.platform.com if com is None else com, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise InvalidInputError("expected a finite vector (3,) [m]", field="com")
    if not np.isfinite(m) or m <= 0:
        raise InvalidInputError("must be > 0 [kg]", field="mass")
    return m, s


def _inertia_about_com(robot: Robot, mass: float) -> Array:
    """I_G in F_p; scaled with the mass when a different mass is asked for (same shape of body)."""
    p = robot.platform
    scale = mass / p.mass if p.mass > 0 else 1.0
    return np.asarray(p.inertia, dtype=float) * scale


def _vectors(value: npt.ArrayLike | None, shape: tuple[int, ...], name: str) -> Array:
    return np.zeros(shape) if value is None else argcheck.rows(value, 6, name)


def first_moment(
    robot: Robot, pose: npt.ArrayLike, mass: float | None = None, com: npt.ArrayLike | None = None
) -> Array:
    """MS_p = R m s_p (..., 3) [kg·m]: first moment of the platform about P, in F_b (Eq. 2.19)."""
    X = as_poses(pose)
    m, s = _mass_com(robot, mass, com)
    R = euler_xyz_to_matrix(X[..., 3:])
    return m * np.einsum("...ij,j->...i", R, s)


def _mass_moments(
    robot: Robot, X: Array, mass: float | None, com: npt.ArrayLike | None
) -> tuple[float, Array, Array, Array]:
    """(m [kg], MS_p (..., 3) [kg·m], [MS_p]ₓ (..., 3, 3), I_P (..., 3, 3) [kg·m²]) at the
    validated poses X (..., 6): the first moment and the inertia tensor about P in F_b,
    I_P = R I_G Rᵀ − [MS]ₓ[MS]ₓ / m (parallel-axis theorem, Eq. 2.21–2.22)."""
    m, s = _mass_com(robot, mass, com)
    R = euler_xyz_to_matrix(X[..., 3:])
    MS = m * np.einsum("...ij,j->...i", R, s)
    S = skew(MS)
    I_G = _inertia_about_com(robot, m)
    I_P = np.einsum("...ij,jk,...lk->...il", R, I_G, R) - S @ S / m
    return m, MS, S, I_P


def spatial_inertia(
    robot: Robot, pose: npt.ArrayLike, mass: float | None = None, com: npt.ArrayLike | None = None
) -> SpatialInertia:
    """𝕀_p (..., 6, 6) about P in F_b (Eq. 2.21–2.22).

    Args: pose (6,) or (N, 6); mass [kg] and com s_p (3,) in F_p [m] default to the platform's
    (a different mass scales the inertia tensor I_G, keeping the body's shape).
    Returns: [[m I₃, −[MS]x], [[MS]x, R I_G Rᵀ − [MS]x[MS]x/m]].
    """
    X = as_poses(pose)
    m, MS, S, I_P = _mass_moments(robot, X, mass, com)
    out = np.zeros(X.shape[:-1] + (6, 6))
    out[..., :3, :3] = m * np.eye(3)
    out[..., :3, 3:] = -S
    out[..., 3:, :3] = S
    out[..., 3:, 3:] = I_P
    return out


def coriolis_wrench(
    robot: Robot,
    pose: npt.ArrayLike,
    twist: npt.ArrayLike,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> Array:
    """C v (..., 6) [N, N·m]: centrifugal and Coriolis wrench (Eq. 2.23).

    twist v = [ṗ, ω] (..., 6) [m/s, rad/s], both in F_b. Only ω enters:
    C v = [ω × (ω × MS_p) ; ω × (I_P ω)].
    """
    X = as_poses(pose)
    v = _vectors(twist, X.shape, "twist")
    m, MS, S, I_P = _mass_moments(robot, X, mass, com)
    omega = np.broadcast_to(v[..., 3:], MS.shape)
    force = np.cross(omega, np.cross(omega, MS))
    moment = np.cross(omega, np.einsum("...ij,...j->...i", I_P, omega))
    return np.concatenate([force, moment], axis=-1)


def gravity_stiffness(
    robot: Robot,
    pose: npt.ArrayLike,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    gravity: float | None = None,
) -> Array:
    """K_g = −d w_g / dX (..., 6, 6) [N/m, N, N·m/rad] for the twist δX = [δp, δθ] (δθ in F_b).

    The gravity moment MS_p × g turns with the platform: d(MS × g) = (δθ × MS) × g
    = [g]x [MS]x δθ, so only the lower-right block is non-zero: K_g[3:, 3:] = −[g]x [MS]x.
    Zero when the CoM is at P. Add it to K when the gravity wrench is part of
    the load (δw_ext = (K + K_g) δX). g is ``robot.gravity``; ``gravity`` [m/s²] overrides
    its magnitude along −z_b.
    """
    MS = first_moment(robot, pose, mass, com)
    g = (
        np.asarray(robot.gravity, dtype=float)
        if gravity is None
        else np.array([0.0, 0.0, -gravity])
    )
    out = np.zeros(MS.shape[:-1] + (6, 6))
    out[..., 3:, 3:] = -skew(g) @ skew(MS)
    return out


def dynamic_wrench(
    robot: Robot,
    pose: npt.ArrayLike,
    twist: npt.ArrayLike | None = None,
    accel: npt.ArrayLike | None = None,
    external: npt.ArrayLike | None = None,
    *,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    coriolis: bool = True,
) -> Array:
    """The wrench the cables must produce, (..., 6) [N, N·m]: W t = 𝕀_p v̇ + C v − w_g − w_e.

    Args:
        pose (6,) or (N, 6); twist v = [ṗ, ω] and accel v̇ = [p̈, ω̇] (same batch shape or (6,);
        None = 0) [m/s, rad/s, m/s², rad/s²], in F_b.
        external: w_e (6,) or (N, 6) [N, N·m] applied to the platform at P (None = 0).
        mass, com: override the platform's (e.g. platform plus payload).
        coriolis: include C v (the thesis' feedforward Eq. 4.1 omits it; it is exact to keep it).
    Returns (..., dof): the rows ``robot.wrench_rows`` (all six; the force for a point mass;
    fx, fy, mz for a planar robot, whose twist and accel must stay in its plane), matching W.
    """
    X = as_poses(pose)
    a = _vectors(accel, X.shape, "accel")
    check_planar_rates(robot, a, "accel")
    if twist is not None:
        check_planar_rates(robot, _vectors(twist, X.shape, "twist"), "twist")
    I = spatial_inertia(robot, X, mass, com)
    out = np.einsum("...ij,...j->...i", I, np.broadcast_to(a, X.shape))
    if coriolis and twist is not None:
        out = out + coriolis_wrench(robot, X, twist, mass, com)
    out = out - gravity_wrench(robot, X, mass, com)
    if external is not None:
        out = out - _vectors(external, X.shape, "external")
    return robot.rows_of(out)


__all__ = [
    "SpatialInertia",
    "coriolis_wrench",
    "dynamic_wrench",
    "first_moment",
    "gravity_stiffness",
    "spatial_inertia",
]
