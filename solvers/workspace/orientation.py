"""Orientation workspaces: constant-orientation, total-orientation and maximum-tilt maps.

A designer checks more than one orientation before building a robot (Merlet's workspace
taxonomy; thesis §1.1.1): at every position of a region,

- constant orientation: wrench-feasible at one given orientation;
- total orientation: wrench-feasible at *every* orientation of a set — here a cone of tilts of
  the platform z axis up to ``half_angle`` (sampled on rings), times a list of yaw angles;
- maximum tilt: the largest ring angle θ_j such that every sampled orientation with tilt ≤ θ_j
  is feasible (the cone the platform can sweep there), NaN where not even the upright platform
  (θ = 0) is feasible.

The three are one computation over a :class:`TiltSet` (a constant orientation is a set of one):
``compute_map`` with the set as orientations, folded in the workers (``keep_per_orientation``
False: a 10⁷-pose map with 100 orientations returns 10⁵ per-position values) and with the ring
index of every orientation as its level; ``WorkspaceMap.max_level`` is the deepest feasible ring.
A total-orientation map is feasible where the deepest ring is the last one.

Tilt convention: an orientation of the set is R = R_u(θ) · R_z(ψ) with ψ a yaw, θ the tilt and
u = (−sin α, cos α, 0) the horizontal axis that tips the platform z axis towards azimuth α;
it is handed to the solvers as XYZ Euler angles (models.rotation, R = Rz·Ry·Rx).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix, matrix_to_euler_xyz, rotation_vector_to_matrix
from solvers.workspace.api import WorkspaceMap, compute_map
from solvers.workspace.grid import WorkspaceSpec

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
OrientationKind = Literal["constant", "total", "max_tilt"]
MAX_TILT = 1.4  # [rad] (80°): XYZ Euler angles stay away from their singularity (φy = ±π/2)


@dataclass(frozen=True, eq=False)
class TiltSet:
    """A sampled set of orientations, grouped in tilt rings.

    orientations (K, 3)   XYZ Euler angles [rad]
    levels (K,)           ring index of each orientation (0 = the untilted ring)
    angles (L,)           tilt of each ring [rad], ascending; angles[0] = 0 for a cone
    """

    orientations: Array
    levels: IntArray
    angles: Array

    @property
    def size(self) -> int:
        return int(self.orientations.shape[0])


def tilted(tilt: float, azimuth: float, yaw: float) -> Array:
    """XYZ Euler angles (3,) [rad] of R = R_u(tilt) · R_z(yaw), u = (−sin az, cos az, 0)."""
    axis = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0]) * tilt
    R = rotation_vector_to_matrix(axis) @ euler_xyz_to_matrix([0.0, 0.0, yaw])
    return np.asarray(matrix_to_euler_xyz(R), dtype=np.float64)


def cone_set(
    half_angle: float, rings: int = 3, azimuths: int = 8, yaws: Sequence[float] = (0.0,)
) -> TiltSet:
    """Tilts 0, θ/rings, …, θ (``rings`` + 1 levels, θ = ``half_angle`` [rad]); ``azimuths``
    directions on every tilted ring; every orientation repeated for each yaw [rad].
    K = len(yaws) · (1 + rings · azimuths)."""
    if not (np.isfinite(half_angle) and 0.0 <= half_angle <= MAX_TILT):
        raise InvalidInputError(f"must be in [0, {MAX_TILT}] rad", field="half_angle")
    if rings < 1 or azimuths < 1:
        raise InvalidInputError("rings and azimuths must be >= 1", field="rings")
    yaw_list = [float(y) for y in yaws] or [0.0]
    if not np.all(np.isfinite(yaw_list)):
        raise InvalidInputError("must be finite", field="yaws")
    angles = np.linspace(0.0, float(half_angle), rings + 1)
    rows: list[Array] = []
    levels: list[int] = []
    for j, tilt in enumerate(angles):
        directions = [0.0] if j == 0 else list(2 * np.pi * np.arange(azimuths) / azimuths)
        for azimuth in directions:
            for yaw in yaw_list:
                rows.append(tilted(float(tilt), azimuth, yaw))
                levels.append(j)
    return TiltSet(np.array(rows), np.array(levels, dtype=np.int64), angles)


def constant_set(orientation: npt.ArrayLike) -> TiltSet:
    """A set of one orientation (3,) XYZ Euler [rad] (a constant-orientation map)."""
    o = np.asarray(orientation, dtype=float).reshape(-1)
    if o.shape != (3,) or not np.all(np.isfinite(o)):
        raise InvalidInputError("expected 3 finite XYZ Euler angles [rad]", field="orientation")
    return TiltSet(o[None, :], np.zeros(1, dtype=np.int64), np.zeros(1))


@dataclass(frozen=True, eq=False)
class OrientationMap:
    """An orientation workspace: ``wmap`` (feasible = feasible for every orientation of the set,
    margin = the worst over the set [N]), the set, and ``max_tilt`` (N,) [rad]: the deepest ring
    whose cone is feasible (NaN: not even the upright platform, or not evaluated)."""

    kind: OrientationKind
    wmap: WorkspaceMap
    tilts: TiltSet
    max_tilt: Array

    @property
    def n_poses(self) -> int:
        return self.wmap.n * self.tilts.size

    @property
    def max_clear_tilt(self) -> Array | None:
        """(N,) [rad]: the deepest ring whose cone is feasible **and** clear at every sampled
        orientation (NaN: not even the upright platform); None without ``interference``."""
        level = self.wmap.clear_level
        if level is None:
            return None
        return np.where(level >= 0, self.tilts.angles[np.maximum(level, 0)], np.nan)


def orientation_map(
    robot: Robot,
    points: WorkspaceSpec | npt.ArrayLike,
    tilts: TiltSet,
    kind: OrientationKind = "total",
    **options: Any,
) -> OrientationMap:
    """The orientation workspace of ``tilts`` over ``points`` (positions (N, 3) or a spec).

    ``options`` go to :func:`compute_map` (boxes, remove_cable, model, tolerance, executor,
    progress, cancel, chunk_size, task_size, interference, interference_margin); the
    orientations are folded in the workers. With ``interference`` a position is **clear** when
    the platform clears at every orientation of the set (``wmap.clear``; ``wmap.worst_clearance``
    the minimum over the set) and ``max_clear_tilt`` is the deepest ring whose whole cone is
    feasible and clear.
    """
    for name in ("orientations", "orientation_mode", "orientation_levels", "keep_per_orientation"):
        if name in options:
            raise InvalidInputError("set by the orientation set", field=name)
    wmap = compute_map(
        robot,
        points,
        orientations=tilts.orientations,
        orientation_mode="all",
        orientation_levels=tilts.levels,
        keep_per_orientation=False,
        **options,
    )
    assert wmap.max_level is not None
    reached = wmap.max_level >= 0
    max_tilt = np.where(reached, tilts.angles[np.maximum(wmap.max_level, 0)], np.nan)
    return OrientationMap(kind, wmap, tilts, max_tilt)


__all__ = [
    "MAX_TILT",
    "OrientationMap",
    "TiltSet",
    "cone_set",
    "constant_set",
    "orientation_map",
    "tilted",
]
