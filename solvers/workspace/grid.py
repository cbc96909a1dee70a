"""Where to evaluate a workspace map: 3-D grids, planar slices and point lists.

Grids and slices are **cell-centred**: a box is cut into n cells per axis and each point is the
centre of its cell, so ``cell_volume × (number of feasible points)`` estimates the feasible
volume and the cells of all points tile the box exactly. Points are ordered C-style over the
grid axes (the last axis fastest): ``points.reshape(*shape, 3)`` recovers the grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot

Array = npt.NDArray[np.float64]
SpecKind = Literal["grid", "slice", "points"]
AXIS_NAMES = ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class WorkspaceSpec:
    """A set of evaluation points with its layout.

    points (N, 3)   positions of P in F_b [m] (with ``poses``, the first three columns)
    poses (N, 6)    full poses [m, rad] when each point has its own orientation, else None
    kind            "grid" (3-D, cell-centred), "slice" (2-D, cell-centred) or "points"
    shape           (nx, ny, nz) for a grid, (n_a, n_b) for a slice, (N,) for points
    axes            coordinates along each grid/slice axis [m] (empty for points)
    plane_axes      indices of the two in-plane axes of a slice, e.g. (0, 1) for an xy slice
    slice_axis      index of the axis normal to a slice (None otherwise); slice_value its level [m]
    box             (2, 3) [[min], [max]] of the sampled region [m]
    cell_volume     [m³] volume of one grid cell (NaN unless kind == "grid")
    cell_area       [m²] area of one slice cell (NaN unless kind == "slice")
    """

    points: Array
    kind: SpecKind
    shape: tuple[int, ...]
    axes: tuple[Array, ...] = ()
    plane_axes: tuple[int, ...] = ()
    slice_axis: int | None = None
    slice_value: float | None = None
    box: Array | None = None
    cell_volume: float = float("nan")
    cell_area: float = float("nan")
    poses: Array | None = None

    @property
    def n(self) -> int:
        """Number of points N."""
        return int(self.points.shape[0])


def _box(robot_or_box: Robot | npt.ArrayLike | None, name: str = "box") -> Array:
    if isinstance(robot_or_box, Robot):
        box = np.asarray(robot_or_box.frame_box, dtype=float)
    else:
        box = np.asarray(robot_or_box, dtype=float)
    if box.shape != (2, 3) or not np.all(np.isfinite(box)):
        raise InvalidInputError(
            f"expected a finite (2, 3) [[min], [max]] box, got {box.shape}", field=name
        )
    if np.any(box[1] < box[0]):
        raise InvalidInputError("max must be >= min on every axis", field=name)
    return box


def _centres(lo: float, hi: float, n: int) -> Array:
    step = (hi - lo) / n
    return np.asarray(lo + step * (np.arange(n) + 0.5), dtype=np.float64)


def _counts(shape: int | tuple[int, ...], size: int, name: str) -> tuple[int, ...]:
    counts = (shape,) * size if isinstance(shape, int) else tuple(int(s) for s in shape)
    if len(counts) != size or any(c < 1 for c in counts):
        raise InvalidInputError(f"expected {size} positive counts, got {shape}", field=name)
    return counts


def grid_points(
    box: Robot | npt.ArrayLike, shape: int | tuple[int, int, int] = 20, *, inset: float = 0.0
) -> WorkspaceSpec:
    """A cell-centred 3-D grid over a box (a Robot means its ``frame_box``).

    Args:
        box: (2, 3) [[xmin, ymin, zmin], [xmax, ymax, zmax]] [m] or a Robot.
        shape: cells per axis (nx, ny, nz), or one count for all three.
        inset: shrink the box by this distance on every side [m] (keeps the platform centre
            away from the frame, e.g. the platform half-size).
    Returns: WorkspaceSpec with N = nx·ny·nz points, cell_volume = box volume / N.
    """
    b = _box(box)
    b = np.array([b[0] + inset, b[1] - inset])
    if np.any(b[1] < b[0]):
        raise InvalidInputError("inset larger than half the box", field="inset")
    counts = _counts(shape, 3, "shape")
    axes = tuple(_centres(b[0, k], b[1, k], counts[k]) for k in range(3))
    mesh = np.meshgrid(*axes, indexing="ij")
    points = np.stack(mesh, axis=-1).reshape(-1, 3)
    cell = float(np.prod((b[1] - b[0]) / np.array(counts)))
    return WorkspaceSpec(
        points=points, kind="grid", shape=counts, axes=axes, box=b, cell_volume=cell
    )


def slice_points(
    box: Robot | npt.ArrayLike,
    axis: int | str = "z",
    value: float | None = None,
    shape: int | tuple[int, int] = 50,
    *,
    inset: float = 0.0,
) -> WorkspaceSpec:
    """A cell-centred planar slice through a box, normal to ``axis`` at ``value``.

    Args:
        box: (2, 3) box [m] or a Robot (its ``frame_box``).
        axis: normal of the slice, "x" | "y" | "z" or 0 | 1 | 2 (an xy slice has axis "z").
        value: level along that axis [m]; default: the box centre (the robot's home pose
            level is a good choice for ROMP: 1.5175 m).
        shape: cells along the two in-plane axes (in increasing axis order), or one count.
        inset: shrink the in-plane extent by this distance on every side [m].
    Returns: WorkspaceSpec with kind "slice", plane_axes, cell_area.
    """
    b = _box(box)
    k = AXIS_NAMES.index(axis) if isinstance(axis, str) else int(axis)
    if k not in (0, 1, 2):
        raise InvalidInputError(f"axis must be x, y, z or 0..2, got {axis}", field="axis")
    level = float(b[:, k].mean() if value is None else value)
    if not np.isfinite(level):
        raise InvalidInputError("must be finite", field="value")
    plane = tuple(j for j in range(3) if j != k)
    counts = _counts(shape, 2, "shape")
    lo = b[0, list(plane)] + inset
    hi = b[1, list(plane)] - inset
    if np.any(hi < lo):
        raise InvalidInputError("inset larger than half the box", field="inset")
    axes = tuple(_centres(lo[j], hi[j], counts[j]) for j in range(2))
    ua, ub = np.meshgrid(*axes, indexing="ij")
    points = np.empty((ua.size, 3))
    points[:, plane[0]] = ua.ravel()
    points[:, plane[1]] = ub.ravel()
    points[:, k] = level
    sbox = b.copy()
    sbox[0, list(plane)], sbox[1, list(plane)] = lo, hi
    sbox[:, k] = level
    area = float(np.prod((hi - lo) / np.array(counts)))
    return WorkspaceSpec(
        points=points,
        kind="slice",
        shape=counts,
        axes=axes,
        plane_axes=plane,
        slice_axis=k,
        slice_value=level,
        box=sbox,
        cell_area=area,
    )


def point_list(points: npt.ArrayLike) -> WorkspaceSpec:
    """Arbitrary positions (N, 3) [m] or full poses (N, 6) [m, rad] as a WorkspaceSpec."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim == 1 and arr.shape[0] in (3, 6):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] not in (3, 6):
        raise InvalidInputError(
            f"expected (N, 3) points or (N, 6) poses, got {arr.shape}", field="points"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("must be finite (no NaN or inf)", field="points")
    poses = arr if arr.shape[1] == 6 else None
    return WorkspaceSpec(
        points=np.ascontiguousarray(arr[:, :3]), kind="points", shape=(arr.shape[0],), poses=poses
    )


__all__ = ["WorkspaceSpec", "grid_points", "point_list", "slice_points"]
