"""compute_map: wrench-feasible workspace maps (thesis §1.1.1, §5.1; SPEC §6.2).

See the package docstring (``solvers.workspace``) for the public API and the meaning of the
margin. This module validates the options, cuts the pose list into chunks, runs them on an
executor with progress and cancellation, and assembles a :class:`WorkspaceMap`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel, on_plane
from models.robot import Robot
from solvers.workspace.executor import CancelToken, Executor, resolve_executor
from solvers.workspace.feasibility import pose_margins
from solvers.workspace.grid import WorkspaceSpec, point_list

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Box = tuple[Array, Array]
OrientationMode = Literal["all", "any"]

DEFAULT_CHUNK = 1024  # poses per chunk: the (56, chunk) candidate rows stay in cache


class MapStatus(Enum):
    """COMPLETE: every point evaluated. CANCELLED: stopped early; ``evaluated`` says where."""

    COMPLETE = "complete"
    CANCELLED = "cancelled"


@dataclass(frozen=True, eq=False)
class WorkspaceMap:
    """A wrench-feasible workspace map over N points (K orientations each).

    feasible (N,) bool          margin ≥ −tolerance (for every orientation, or for any:
                                ``orientation_mode``)
    margin (N,) [N]             largest uniform tension slack (see package docstring); the
                                minimum over orientations ("all") or the maximum ("any");
                                NaN where not evaluated (cancelled)
    points (N, 3) [m]           positions of P
    orientations (K, 3) | None  XYZ Euler angles [rad] tried at every point (None: the spec's
                                own poses or zero orientation)
    per_orientation (K, N) bool | None, per_orientation_margin (K, N) [N] | None
    evaluated (N,) bool         all K orientations computed at that point
    feasible_fraction           feasible points / evaluated points
    feasible_volume [m³]        cell_volume × feasible count for a 3-D grid, else NaN
    feasible_area [m²]          cell_area × feasible count for a slice, else NaN
    tolerance [N], status, model, spec (the WorkspaceSpec), robot_name (after cable removal),
    removed_cable (0-based or None), wrench_closure, lp_fallbacks (pose evaluations that used the
    per-pose LP), elapsed [s]
    """

    feasible: BoolArray
    margin: Array
    points: Array
    orientations: Array | None
    per_orientation: BoolArray | None
    per_orientation_margin: Array | None
    evaluated: BoolArray
    feasible_fraction: float
    feasible_volume: float
    feasible_area: float
    tolerance: float
    status: MapStatus
    model: GeometricModel
    spec: WorkspaceSpec
    robot_name: str
    removed_cable: int | None
    wrench_closure: bool
    orientation_mode: OrientationMode
    lp_fallbacks: int
    elapsed: float

    @property
    def n(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True, eq=False)
class _Chunk:
    robot: Robot
    poses: Array
    model: GeometricModel
    external_wrench_box: Box | None
    acceleration_box: Box | None
    wrench_closure: bool


def _run_chunk(chunk: _Chunk) -> tuple[Array, BoolArray]:
    """Module-level (picklable) chunk worker: margins (n,) and the LP-fallback mask (n,)."""
    res = pose_margins(chunk.robot, chunk.poses, model=chunk.model,
                       external_wrench_box=chunk.external_wrench_box,
                       acceleration_box=chunk.acceleration_box,
                       wrench_closure=chunk.wrench_closure)
    return res.margin, res.lp_mask


def _box_arg(box: tuple[npt.ArrayLike, npt.ArrayLike] | None, name: str) -> Box | None:
    if box is None:
        return None
    try:
        lo, hi = box
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("expected a pair (lo (6,), hi (6,))", field=name) from exc
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo_a.shape != (6,) or hi_a.shape != (6,):
        raise InvalidInputError(f"lo and hi must have shape (6,), got {lo_a.shape}, {hi_a.shape}",
                                field=name)
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
        raise InvalidInputError("must be finite", field=name)
    if np.any(hi_a < lo_a):
        raise InvalidInputError("hi must be >= lo on every axis", field=name)
    return lo_a, hi_a


def _spec_arg(points: WorkspaceSpec | npt.ArrayLike) -> WorkspaceSpec:
    if isinstance(points, WorkspaceSpec):
        return points
    return point_list(points)


def compute_map(
    robot: Robot,
    points: WorkspaceSpec | npt.ArrayLike,
    *,
    orientations: npt.ArrayLike | None = None,
    orientation_mode: OrientationMode = "all",
    external_wrench_box: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    acceleration_box: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
    remove_cable: int | None = None,
    wrench_closure: bool = False,
    model: GeometricModel = "I",
    tolerance: float = 1e-6,
    executor: Executor | str | None = None,
    progress: Callable[[float], None] | None = None,
    cancel: CancelToken | None = None,
    chunk_size: int = DEFAULT_CHUNK,
) -> WorkspaceMap:
    """Wrench-feasible (static or dynamic) workspace map; see ``solvers.workspace`` docstring."""
    t0 = time.perf_counter()
    spec = _spec_arg(points)
    if model not in ("I", "II"):
        raise InvalidInputError(f"unknown geometric model '{model}', expected 'I' or 'II'",
                                field="model")
    if orientation_mode not in ("all", "any"):
        raise InvalidInputError("expected 'all' or 'any'", field="orientation_mode")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InvalidInputError("must be finite and >= 0 [N]", field="tolerance")
    if chunk_size < 1:
        raise InvalidInputError("must be >= 1", field="chunk_size")
    ebox = _box_arg(external_wrench_box, "external_wrench_box")
    abox = _box_arg(acceleration_box, "acceleration_box")
    eff = robot
    if remove_cable is not None:
        if not 0 <= int(remove_cable) < robot.m:
            raise InvalidInputError(f"cable index must be in 0..{robot.m - 1}",
                                    field="remove_cable")
        eff = robot.without_cable(int(remove_cable))
    if eff.m < eff.dof:
        raise UnsupportedError(f"{eff.m} cables cannot hold a {eff.dof}-DoF platform",
                               field="remove_cable")

    n = spec.n
    if orientations is None:
        orient = None
        base = spec.poses if spec.poses is not None else np.hstack([spec.points,
                                                                    np.zeros((n, 3))])
        pose_sets = [base]
    else:
        if spec.poses is not None:
            raise InvalidInputError("give orientations or full poses (N, 6), not both",
                                    field="orientations")
        orient = np.atleast_2d(np.asarray(orientations, dtype=float))
        if orient.ndim != 2 or orient.shape[1] != 3 or orient.shape[0] == 0 or not np.all(
                np.isfinite(orient)):
            raise InvalidInputError("expected a finite (K, 3) array of XYZ Euler angles, K >= 1",
                                    field="orientations")
        pose_sets = [np.hstack([spec.points, np.broadcast_to(o, (n, 3))]) for o in orient]
    K = len(pose_sets)
    all_poses = np.concatenate(pose_sets, axis=0) if K > 1 else pose_sets[0]
    on_plane(eff, all_poses, "points")  # a planar robot's map lies in its plane (x, y, θ)
    total = all_poses.shape[0]
    bounds = [(s, min(s + chunk_size, total)) for s in range(0, total, chunk_size)]
    tasks = [_Chunk(eff, np.ascontiguousarray(all_poses[a:b]), model, ebox, abox, wrench_closure)
             for a, b in bounds]

    flat_margin = np.full(total, np.nan)
    flat_done = np.zeros(total, dtype=bool)
    lp_count = 0
    done_count = 0

    def on_result(i: int, result: tuple[Array, BoolArray]) -> None:
        nonlocal lp_count, done_count
        a, b = bounds[i]
        flat_margin[a:b] = result[0]
        flat_done[a:b] = True
        lp_count += int(np.count_nonzero(result[1]))
        done_count += b - a
        if progress is not None:
            progress(done_count / total if total else 1.0)

    runner = resolve_executor(executor, total)
    completed = runner.run(_run_chunk, tasks, on_result, cancel) if tasks else True
    completed = completed and bool(flat_done.all())
    if completed and progress is not None and total == 0:
        progress(1.0)

    per_margin = flat_margin.reshape(K, n)
    per_done = flat_done.reshape(K, n)
    with np.errstate(invalid="ignore"):
        per_feasible = per_done & (per_margin >= -tolerance)
    evaluated: BoolArray = np.asarray(per_done.all(axis=0))
    feasible: BoolArray
    if orientation_mode == "all":
        feasible = per_feasible.all(axis=0) & evaluated
        margin = per_margin.min(axis=0)
    else:
        feasible = per_feasible.any(axis=0) & evaluated
        margin = per_margin.max(axis=0)
    margin = np.where(evaluated, margin, np.nan)
    count = int(np.count_nonzero(feasible))
    n_eval = int(np.count_nonzero(evaluated))
    fraction = count / n_eval if n_eval else float("nan")
    volume = spec.cell_volume * count if spec.kind == "grid" else float("nan")
    area = spec.cell_area * count if spec.kind == "slice" else float("nan")
    return WorkspaceMap(
        feasible=feasible,
        margin=margin,
        points=spec.points,
        orientations=orient,
        per_orientation=per_feasible if orient is not None else None,
        per_orientation_margin=per_margin if orient is not None else None,
        evaluated=evaluated,
        feasible_fraction=float(fraction),
        feasible_volume=float(volume),
        feasible_area=float(area),
        tolerance=float(tolerance),
        status=MapStatus.COMPLETE if completed else MapStatus.CANCELLED,
        model=model,
        spec=spec,
        robot_name=eff.name,
        removed_cable=None if remove_cable is None else int(remove_cable),
        wrench_closure=bool(wrench_closure),
        orientation_mode=orientation_mode,
        lp_fallbacks=lp_count,
        elapsed=time.perf_counter() - t0,
    )


__all__ = ["DEFAULT_CHUNK", "MapStatus", "WorkspaceMap", "compute_map"]
