"""Inverse geometric and kinematic models (thesis §2.1–2.2, design §3, §5).

Model I: point exit points A_i. Model II: 2-DoF swivel pulleys (§2.1.3): the sheave turns about
its swivel axis so that its plane contains B_i; the cable arrives along the axis, touches the
sheave at A_i, wraps it and leaves at the tangent point A'_i towards B_i, so
l_i = l_c,i + l_p,i (Eq. 2.7) with l_p,i = r_p · wrap angle. W_II uses the unit vector from B_i
to A'_i (Eq. 2.13–2.15): by the envelope theorem d l_i / dX = −W_iᵀ for both models.

Geometry of model II, in the sheave plane spanned by x_p (horizontal unit vector from the axis
towards B_i) and w (the axis, the cable's direction of arrival): the sheave centre is
o = A + r x_p; with d = B − o = (d_u, d_w), D = |d|, the tangent point is at angle
φ = atan2(d_w, d_u) + arccos(r / D) on the circle and the wrap angle is π − φ (mod 2π).
r → 0 gives model I exactly.

Every function takes one pose (6,) or a batch (N, 6): pose = [x, y, z, φx, φy, φz] with
R = Rz·Ry·Rx. Shapes below write (...,) for the optional batch dimension.

Geometry is computed from differences, l_i = A_i − p − R b_i, never from expanded squares
(|A|² + |p|² − 2 A·p … loses every digit far from the origin and near zero length). A cable
shorter than :func:`short_cable_tolerance` has no direction: its column of W is undefined
(non-finite here, no warning); solvers treat such a pose as singular (:func:`short_cables`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix

Array = npt.NDArray[np.float64]
GeometricModel = argcheck.GeometricModel
WrenchMatrix = Array  # (..., 6, m): columns [u_i ; (R b_i) × u_i]

#: a cable shorter than this [m] (plus LENGTH_REL_TOL × the coordinate magnitude) has no
#: usable direction: its W column is undefined or dominated by rounding
MIN_CABLE_LENGTH = 1e-6
#: relative part [-]: coordinates of size c carry a rounding error of ~1e-16 c in A − p − R b
LENGTH_REL_TOL = 1e-9


def short_cable_tolerance(exit_extent: float, position_extent: float) -> float:
    """Length [m] below which a cable counts as zero: MIN_CABLE_LENGTH + LENGTH_REL_TOL ·
    max(exit_extent, position_extent), the extents being max |coordinate| of the exit points
    and of the platform position [m]. Plain floats (the compiled kernel compiles it)."""
    return MIN_CABLE_LENGTH + LENGTH_REL_TOL * max(exit_extent, position_extent)


def short_cables(robot: Robot, pose: npt.ArrayLike, lengths: npt.ArrayLike) -> bool:
    """True if any length (m,) at pose (6,) is below the tolerance or not finite."""
    X = np.asarray(pose, dtype=float)
    ln = np.asarray(lengths, dtype=float)
    tol = short_cable_tolerance(
        float(np.max(np.abs(robot.exit_points))), float(np.max(np.abs(X[:3])))
    )
    return not bool(np.all(ln > tol))  # False for NaN too


@dataclass(frozen=True, eq=False)
class CableGeometry:
    """Cable geometry at one pose or a batch of poses.

    lengths (..., m)          l_i = l_c,i + l_p,i, exit point to anchor [m] (no dead length)
    free_lengths (..., m)     l_c,i, straight part A'_i -> B_i [m]
    wrap_lengths (..., m)     l_p,i, part wound on the sheave [m] (0 for model I)
    unit_vectors (..., m, 3)  u_i from B_i towards A'_i in F_b (direction of the cable's pull)
    exit_points (..., m, 3)   effective exit points A'_i in F_b [m]
    anchors (..., m, 3)       R b_i in F_b [m] (P -> B_i)
    rotation (..., 3, 3)      R of the platform
    """

    lengths: Array
    free_lengths: Array
    wrap_lengths: Array
    unit_vectors: Array
    exit_points: Array
    anchors: Array
    rotation: Array


def as_poses(pose: npt.ArrayLike, name: str = "pose") -> Array:
    """Validate a pose (6,) or batch (N, 6): finite floats. A non-finite entry k of a batch is
    reported on ``name[k]``."""
    return argcheck.rows(pose, 6, name)


def _entry(name: str, X: Array, bad: npt.NDArray[np.bool_]) -> str:
    """``name`` for one pose (6,), ``name[k]`` for the first offending entry k of a batch."""
    return f"{name}[{int(np.argmax(bad))}]" if X.ndim == 2 else name


#: a planar robot's poses and rates may leave its plane by this much (absolute, SI units, times
#: max(1, |z0|) for z) — rounding of the callers' arithmetic, nothing physical
PLANE_TOL = 1e-9


def _planar_offenders(robot: Robot, values: Array, reference: Array) -> Array:
    """Per entry (...,): True where the out-of-plane components (z, φx, φy — rows 2, 3, 4)
    differ from ``reference`` (3,) by more than PLANE_TOL."""
    tol = PLANE_TOL * np.array([max(1.0, abs(float(reference[0]))), 1.0, 1.0])
    return np.any(np.abs(values[..., 2:5] - reference) > tol, axis=-1)


def on_plane(robot: Robot, X: Array, name: str = "pose", *, per_entry: bool = False) -> Array:
    """X (6,) or (N, 6), validated poses, unchanged; for a planar robot they must lie on its
    plane: z = z0 and φx = φy = 0 (within PLANE_TOL), else InvalidInputError(field=name), or
    ``name[k]`` for entry k of a batch the caller sent as such (``per_entry``). Other robots
    take any pose (and return at once: cheap on the hot path)."""
    if robot.motion != "planar":
        return X
    bad = _planar_offenders(robot, X, np.array([robot.plane_height, 0.0, 0.0]))
    if np.any(bad):
        k = int(np.argmax(np.atleast_1d(bad)))
        raise InvalidInputError(
            f"{np.atleast_2d(X)[k].tolist()} is off the plane of this planar robot: it moves "
            f"in x, y, θ only, so a pose must have z = {robot.plane_height:g} m and "
            "φx = φy = 0",
            field=_entry(name, X, np.atleast_1d(bad)) if per_entry else name,
        )
    return X


def as_robot_poses(robot: Robot, pose: npt.ArrayLike, name: str = "pose") -> Array:
    """:func:`as_poses` then :func:`on_plane`: validated poses (6,) or (N, 6) this robot can
    take."""
    return on_plane(robot, as_poses(pose, name), name, per_entry=True)


def check_planar_rates(robot: Robot, rates: npt.ArrayLike, name: str) -> None:
    """A planar robot's twists / accelerations (..., 6) must have zero vz, ωx, ωy (within
    PLANE_TOL), else InvalidInputError(field=name): it cannot move out of its plane."""
    if robot.motion != "planar":
        return
    if np.any(_planar_offenders(robot, np.asarray(rates, dtype=float), np.zeros(3))):
        raise InvalidInputError(
            "a planar robot moves in x, y, θ only: the z, ωx and ωy components must be zero",
            field=name,
        )


def check_planar_state(
    robot: Robot, pose: Array, twist: Array, acceleration: Array, name: str
) -> None:
    """A planar robot's motion state — pose (6,), twist (6,), acceleration (6,) — must lie on
    its plane (pose z = z0, φx = φy = 0; no vz, ωx, ωy): InvalidInputError naming
    ``{name}.pose`` / ``{name}.twist`` / ``{name}.acceleration`` otherwise. Nothing to check
    for other robots."""
    on_plane(robot, pose, f"{name}.pose")
    check_planar_rates(robot, twist, f"{name}.twist")
    check_planar_rates(robot, acceleration, f"{name}.acceleration")


def cable_geometry(
    robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I", *, name: str = "pose"
) -> CableGeometry:
    """IGM I or II at one pose (6,) or a batch (N, 6) (a planar robot's on its plane); an
    invalid pose is reported on ``name`` (``name[k]`` for entry k of a batch)."""
    X = as_robot_poses(robot, pose, name)
    R = euler_xyz_to_matrix(X[..., 3:])
    anchors = np.einsum("...jk,ik->...ij", R, robot.anchor_points)  # (..., m, 3)
    B = X[..., None, :3] + anchors
    A = robot.exit_points
    if model == "I" or not robot.has_pulleys:
        vec = A - X[..., None, :3] - anchors  # differences, never expanded squares
        lengths = np.sqrt(np.einsum("...ij,...ij->...i", vec, vec))
        u = _unit(vec, lengths)
        exit_points = np.broadcast_to(A, B.shape)
        return CableGeometry(lengths, lengths, np.zeros_like(lengths), u, exit_points, anchors, R)
    if model != "II":
        raise InvalidInputError(f"unknown geometric model '{model}', expected 'I' or 'II'", "model")
    with np.errstate(divide="ignore", invalid="ignore"):  # B at a sheave: undefined column
        return _pulley_geometry(robot, B, anchors, R)


def _pulley_geometry(robot: Robot, B: Array, anchors: Array, R: Array) -> CableGeometry:
    A = robot.exit_points
    w = robot.pulley_axis  # (m, 3)
    r = robot.pulley_radius  # (m,)
    d = B - A
    d_w = np.einsum("...ij,ij->...i", d, w)
    d_perp = d - d_w[..., None] * w
    h = np.sqrt(np.einsum("...ij,...ij->...i", d_perp, d_perp))
    # Swivel direction x_p; when B lies on the swivel axis pick any perpendicular (a singular pose).
    fallback = np.cross(w, np.where(np.abs(w[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    fallback /= np.linalg.norm(fallback, axis=1, keepdims=True)
    safe = h > 1e-12
    x_p = np.where(safe[..., None], d_perp / np.where(safe, h, 1.0)[..., None], fallback)
    d_u = h - r
    D = np.sqrt(d_u * d_u + d_w * d_w)
    phi = np.arctan2(d_w, d_u) + np.arccos(np.clip(r / D, -1.0, 1.0))
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    centre = A + r[:, None] * x_p
    tangent = centre + r[:, None] * (cos_phi[..., None] * x_p + sin_phi[..., None] * w)
    free = np.sqrt(np.maximum(D * D - r * r, 0.0))
    wrap = r * np.mod(np.pi - phi, 2.0 * np.pi)
    vec = tangent - B
    u = _unit(vec, free)
    return CableGeometry(free + wrap, free, wrap, u, tangent, anchors, R)


def _unit(vec: Array, length: Array) -> Array:
    """vec / length (..., m, 3); NaN where the length is 0 (an anchor on its exit point or, in
    model II, on its sheave: the column is undefined), never ±inf, so what is computed from
    it (W's moments) stays NaN without an invalid operation on infinities."""
    ok = length > 0.0
    return np.where(ok[..., None], vec / np.where(ok, length, 1.0)[..., None], np.nan)


def wrench_from_geometry(geom: CableGeometry) -> WrenchMatrix:
    """W (..., 6, m) with columns [u_i ; (R b_i) × u_i] (Eq. 2.5 / 2.13). A cable of ~zero
    length has no direction: its column is non-finite (no RuntimeWarning), which the callers
    report as a singular pose."""
    u = geom.unit_vectors
    with np.errstate(invalid="ignore", over="ignore"):
        moment = np.cross(geom.anchors, u)
    return np.concatenate([np.swapaxes(u, -1, -2), np.swapaxes(moment, -1, -2)], axis=-2)


def wrench_matrix(robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I") -> WrenchMatrix:
    """W at one pose (dof, m) or a batch (N, dof, m): the rows ``robot.wrench_rows`` of the
    6-row matrix (all six; fx fy fz for a point mass; fx fy mz for a planar robot)."""
    W = wrench_from_geometry(cable_geometry(robot, pose, model))
    return robot.rows_of(W, axis=-2)


def cable_lengths(
    robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I", *, name: str = "pose"
) -> Array:
    """Geometric cable lengths l_i (..., m) [m], exit point (incl. pulley wrap) to anchor; an
    invalid pose is reported on ``name`` (``name[k]`` for entry k of a batch)."""
    return cable_geometry(robot, pose, model, name=name).lengths


def jacobian(robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I") -> Array:
    """IKM matrix A = −Wᵀ (..., m, dof): l̇ = A v with v = [ṗ, ω] in F_b (Eq. 2.16–2.17),
    v restricted to ``robot.wrench_rows`` (v = [ẋ, ẏ, θ̇] for a planar robot)."""
    return -np.swapaxes(wrench_matrix(robot, pose, model), -1, -2)


def cable_rates(
    robot: Robot, pose: npt.ArrayLike, twist: npt.ArrayLike, model: GeometricModel = "I"
) -> Array:
    """l̇ (..., m) [m/s] for twist v = [ṗ, ω] (..., 6) [m/s, rad/s] (a planar robot's must be
    in its plane)."""
    v = np.asarray(twist, dtype=float)
    check_planar_rates(robot, v, "twist")
    A = jacobian(robot, pose, model)
    return np.einsum("...ij,...j->...i", A, v[..., robot.wrench_rows])
