"""compute_map: wrench-feasible workspace maps (thesis §1.1.1, §5.1; design §6.2).

See the package docstring (``solvers.workspace``) for the public API and the meaning of the
margin. This module validates the options, cuts the pose list into chunks, runs them on an
executor with progress and cancellation, and assembles a :class:`WorkspaceMap`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum
from typing import TYPE_CHECKING, Literal, overload

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel, on_plane
from models.robot import Robot
from solvers.workspace.executor import CancelToken, Executor, resolve_executor
from solvers.workspace.feasibility import compiled_case, orientation_margins, pose_margins
from solvers.workspace.grid import WorkspaceSpec, point_list

if TYPE_CHECKING:  # the clearance kernels load only for a map with the clear layer
    from solvers.interference.layers import BlockLayers, LayerSpec

Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
Box = tuple[Array, Array]
OrientationMode = Literal["all", "any"]

DEFAULT_CHUNK = 1024  # poses per chunk: the (56, chunk) candidate rows stay in cache
#: poses per task when neither ``task_size``, the executor's ``task_poses`` nor ``chunk_size`` is
#: given: a task sets up its orientations once (wrench set, rotations: ~0.4 ms for 100), which
#: the compiled kernel (~1 µs per pose) would otherwise pay every 1 024 poses
DEFAULT_TASK_POSES = 32_768
#: the cap on poses per task of a map with the clear layer (a pose's clearances cost 50 µs–2 ms,
#: so a task stays short enough to cancel and to spread over a cluster's workers)
INTERFERENCE_TASK_POSES = 2_048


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
    per_orientation (K, N) bool | None, per_orientation_margin (K, N) [N] | None (None when
                                the orientations were folded in the workers)
    orientation_levels (K,) int | None   level of every orientation (e.g. its tilt ring)
    max_level (N,) int | None   deepest level ℓ with every orientation of level ≤ ℓ feasible
                                (−1: not even level 0, or not evaluated)
    clear, feasible_and_clear (N,) bool | None   the clearance layers (``interference=True``;
                                ``solvers.interference.layers`` folds the orientations as the
                                map does: every one for "all", one at least for "any")
    worst_clearance (N,) [m] | None   worst clearance: exact below ``interference_margin``, a
                                lower bound above it (NaN where not evaluated)
    interference_margin [m] | None, clear_level (N,) int | None (deepest level whose
                                orientations are all feasible and clear; −1 none)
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
    orientation_levels: IntArray | None = None
    max_level: IntArray | None = None
    clear: BoolArray | None = None
    feasible_and_clear: BoolArray | None = None
    worst_clearance: Array | None = None
    interference_margin: float | None = None
    clear_level: IntArray | None = None

    @property
    def n(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True, eq=False)
class _Reduction:
    """How a block folds its (K, n) margins into per-position values (in the worker)."""

    tolerance: float
    orientation_mode: OrientationMode
    levels: IntArray | None  # (K,) level of every orientation (tilt rings), or None


@dataclass(frozen=True, eq=False)
class _Block:
    """One task: positions ``points`` (n, 3) × all K ``orientations`` (or the spec's own poses
    (n, 6)), evaluated orientation-major in batches of ``chunk_size`` poses. With ``reduction``
    the worker returns per-position values only (the server never holds K × N margins)."""

    robot: Robot
    points: Array
    orientations: Array | None
    poses: Array | None
    model: GeometricModel
    external_wrench_box: Box | None
    acceleration_box: Box | None
    wrench_closure: bool
    chunk_size: int
    reduction: _Reduction | None
    layers: LayerSpec | None = None
    tolerance: float = 1e-6


@dataclass(frozen=True, eq=False)
class _BlockResult:
    """margins (K, n) [N] (no reduction) or margin (n,), feasible (n,), max_level (n,) | None."""

    margins: Array | None
    margin: Array | None
    feasible: BoolArray | None
    max_level: IntArray | None
    lp_fallbacks: int
    layers: BlockLayers | None = None


def _block_poses(block: _Block) -> Array:
    if block.poses is not None:
        return block.poses
    n = block.points.shape[0]
    if block.orientations is None:
        return np.hstack([block.points, np.zeros((n, 3))])
    return np.concatenate(
        [np.hstack([block.points, np.broadcast_to(o, (n, 3))]) for o in block.orientations], axis=0
    )


def _run_block(block: _Block) -> _BlockResult:
    """Module-level (picklable) task worker: every pose of the block, then the reduction.

    Positions × orientations of a redundancy-2 robot go to the compiled kernel in one call
    (:func:`feasibility.orientation_margins`); anything else in batches of ``chunk_size`` poses."""
    if block.poses is None and compiled_case(block.robot, block.model, block.wrench_closure):
        res = orientation_margins(
            block.robot,
            block.points,
            block.orientations,
            model=block.model,
            external_wrench_box=block.external_wrench_box,
            acceleration_box=block.acceleration_box,
            wrench_closure=block.wrench_closure,
        )
        margin, lp = res.margin, int(np.count_nonzero(res.lp_mask))
    else:
        poses = _block_poses(block)
        margin = np.empty(poses.shape[0])
        lp = 0
        for a in range(0, poses.shape[0], block.chunk_size):
            res = pose_margins(
                block.robot,
                np.ascontiguousarray(poses[a : a + block.chunk_size]),
                model=block.model,
                external_wrench_box=block.external_wrench_box,
                acceleration_box=block.acceleration_box,
                wrench_closure=block.wrench_closure,
            )
            margin[a : a + block.chunk_size] = res.margin
            lp += int(np.count_nonzero(res.lp_mask))
    margins = margin.reshape(-1, block.points.shape[0])
    layers = None
    if block.layers is not None:  # the clear layer of the same poses, in the same task
        from solvers.interference.layers import block_layers  # noqa: PLC0415 - loads the clearance kernels on first use

        with np.errstate(invalid="ignore"):
            ok = margins >= -block.tolerance
        layers = block_layers(block.robot, _block_poses(block), ok, block.layers, block.model)
    if block.reduction is None:
        return _BlockResult(margins, None, None, None, lp, layers)
    folded, feasible, level = _fold_orientations(margins, block.reduction)
    return _BlockResult(None, folded, feasible, level, lp, layers)


def _fold_orientations(margins: Array, how: _Reduction) -> tuple[Array, BoolArray, IntArray | None]:
    """Per-position margin (n,), feasibility (n,) and deepest feasible level (n,) | None of
    margins (K, n) [N]: the level is the largest ℓ such that every orientation of level ≤ ℓ is
    feasible (−1: one of level 0 is not)."""
    with np.errstate(invalid="ignore"):
        ok = margins >= -how.tolerance
    feasible: BoolArray
    if how.orientation_mode == "all":
        feasible, margin = np.asarray(ok.all(axis=0)), margins.min(axis=0)
    else:
        feasible, margin = np.asarray(ok.any(axis=0)), margins.max(axis=0)
    if how.levels is None:
        return margin, feasible, None
    n_levels = int(how.levels.max()) + 1
    level_ok = np.stack([ok[how.levels == g].all(axis=0) for g in range(n_levels)])
    depth: IntArray = np.cumprod(level_ok, axis=0).sum(axis=0).astype(np.int64) - 1
    return margin, feasible, depth


class _Blocks(Sequence[_Block]):
    """The tasks of a map, built on demand (a 10⁷-pose map never exists as one pose array)."""

    def __init__(self, template: _Block, spec: WorkspaceSpec, per_task: int) -> None:
        self.template = template
        self.spec = spec
        self.bounds = [(a, min(a + per_task, spec.n)) for a in range(0, spec.n, per_task)]

    def __len__(self) -> int:
        return len(self.bounds)

    @overload
    def __getitem__(self, i: int) -> _Block: ...

    @overload
    def __getitem__(self, i: slice) -> list[_Block]: ...

    def __getitem__(self, i: int | slice) -> _Block | list[_Block]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        a, b = self.bounds[i]
        poses = None if self.spec.poses is None else np.ascontiguousarray(self.spec.poses[a:b])
        return replace(
            self.template, points=np.ascontiguousarray(self.spec.points[a:b]), poses=poses
        )


def _box_arg(box: tuple[npt.ArrayLike, npt.ArrayLike] | None, name: str) -> Box | None:
    if box is None:
        return None
    try:
        lo, hi = box
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("expected a pair (lo (6,), hi (6,))", field=name) from exc
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo_a.shape != (6,) or hi_a.shape != (6,):
        raise InvalidInputError(
            f"lo and hi must have shape (6,), got {lo_a.shape}, {hi_a.shape}", field=name
        )
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
        raise InvalidInputError("must be finite", field=name)
    if np.any(hi_a < lo_a):
        raise InvalidInputError("hi must be >= lo on every axis", field=name)
    return lo_a, hi_a


def _orientations_arg(orientations: npt.ArrayLike | None, spec: WorkspaceSpec) -> Array | None:
    if orientations is None:
        return None
    if spec.poses is not None:
        raise InvalidInputError(
            "give orientations or full poses (N, 6), not both", field="orientations"
        )
    orient = np.atleast_2d(np.asarray(orientations, dtype=float))
    if (
        orient.ndim != 2
        or orient.shape[1] != 3
        or orient.shape[0] == 0
        or not np.all(np.isfinite(orient))
    ):
        raise InvalidInputError(
            "expected a finite (K, 3) array of XYZ Euler angles, K >= 1", field="orientations"
        )
    return orient


def _check_on_plane(robot: Robot, spec: WorkspaceSpec, orient: Array | None) -> None:
    """A planar robot's map lies in its plane (x, y, θ): positions at its z0 (field "points"),
    orientations with φx = φy = 0 (field "orientations"); InvalidInputError otherwise. Checked on
    the positions and the orientation set apart, so no N × K pose array is built here."""
    if robot.motion != "planar":
        return
    if spec.poses is not None:
        on_plane(robot, spec.poses, "points")
        return
    n = spec.points.shape[0]
    on_plane(robot, np.hstack([spec.points, np.zeros((n, 3))]), "points")
    if orient is not None and n:
        at = np.broadcast_to(spec.points[:1], (orient.shape[0], 3))
        on_plane(robot, np.hstack([at, orient]), "orientations")


def _levels_arg(levels: npt.ArrayLike | None, k: int) -> IntArray | None:
    if levels is None:
        return None
    arr = np.asarray(levels)
    if arr.shape != (k,) or arr.dtype.kind not in "iu" or arr.min() < 0:
        raise InvalidInputError(
            f"expected {k} non-negative integer levels (one per orientation)",
            field="orientation_levels",
        )
    return arr.astype(np.int64)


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
    chunk_size: int | None = None,
    task_size: int | None = None,
    orientation_levels: npt.ArrayLike | None = None,
    keep_per_orientation: bool = True,
    interference: bool = False,
    interference_margin: float = 0.0,
) -> WorkspaceMap:
    """Wrench-feasible (static or dynamic) workspace map; see ``solvers.workspace`` docstring.

    A task (one executor call) is a block of positions with all K orientations, about
    ``task_size`` poses (default: the executor's ``task_poses``, else ``chunk_size`` if given,
    else ``DEFAULT_TASK_POSES``); inside it the numpy path evaluates ``chunk_size`` poses at a
    time (default ``DEFAULT_CHUNK``), the compiled kernel the whole block at once. The margin of
    a pose does not depend on the batch it is computed in, so maps are bit-identical for every
    executor and task size.
    ``keep_per_orientation=False`` folds the K orientations in the worker (the caller then holds
    O(N), not O(K N); ``per_orientation_margin`` is None).
    ``interference=True`` adds the clearance layers (``clear``, ``feasible_and_clear``,
    ``worst_clearance``; a pose is clear when no clearance is below ``interference_margin``
    [m]), computed in the same tasks as the margins (``solvers.interference.layers``); a task
    then holds at most ``INTERFERENCE_TASK_POSES`` poses unless ``task_size`` says otherwise."""
    t0 = time.perf_counter()
    spec = _spec_arg(points)
    argcheck.geometric_model(model)
    if orientation_mode not in ("all", "any"):
        raise InvalidInputError("expected 'all' or 'any'", field="orientation_mode")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise InvalidInputError("must be finite and >= 0 [N]", field="tolerance")
    if chunk_size is not None and chunk_size < 1:
        raise InvalidInputError("must be >= 1", field="chunk_size")
    chunk = chunk_size or DEFAULT_CHUNK
    ebox = _box_arg(external_wrench_box, "external_wrench_box")
    abox = _box_arg(acceleration_box, "acceleration_box")
    eff = robot
    if remove_cable is not None:
        if not 0 <= int(remove_cable) < robot.m:
            raise InvalidInputError(
                f"cable index must be in 0..{robot.m - 1}", field="remove_cable"
            )
        eff = robot.without_cable(int(remove_cable))
    if eff.m < eff.dof:
        raise UnsupportedError(
            f"{eff.m} cables cannot hold a {eff.dof}-DoF platform", field="remove_cable"
        )

    n = spec.n
    orient = _orientations_arg(orientations, spec)
    _check_on_plane(eff, spec, orient)
    K = 1 if orient is None else orient.shape[0]
    levels = _levels_arg(orientation_levels, K)
    if task_size is not None and task_size < 1:
        raise InvalidInputError("must be >= 1", field="task_size")
    layer_spec = None
    if interference:
        from solvers.interference.layers import LayerSpec  # noqa: PLC0415 - loads the clearance kernels on first use

        layer_spec = LayerSpec(interference_margin, orientation_mode, levels)
    runner = resolve_executor(executor, n * K)
    per_task = task_size or getattr(runner, "task_poses", None) or chunk_size or DEFAULT_TASK_POSES
    if interference and task_size is None:
        per_task = min(per_task, INTERFERENCE_TASK_POSES)
    reduction = None if keep_per_orientation else _Reduction(tolerance, orientation_mode, levels)
    tasks = _Blocks(
        _Block(
            eff,
            spec.points[:0],
            orient,
            None,
            model,
            ebox,
            abox,
            wrench_closure,
            chunk,
            reduction,
            layer_spec,
            float(tolerance),
        ),
        spec,
        max(1, per_task // K),
    )

    per_margin = np.full((K, n) if reduction is None else (0, n), np.nan)
    margin = np.full(n, np.nan)
    feasible = np.zeros(n, dtype=bool)
    evaluated = np.zeros(n, dtype=bool)
    max_level = None if levels is None else np.full(n, -1, dtype=np.int64)
    clear = np.zeros(n, dtype=bool) if interference else None
    both = np.zeros(n, dtype=bool) if interference else None
    worst = np.full(n, np.nan) if interference else None
    clear_level = np.full(n, -1, dtype=np.int64) if interference and levels is not None else None
    lp_count = 0
    done_count = 0

    def on_result(i: int, result: _BlockResult) -> None:
        nonlocal lp_count, done_count
        a, b = tasks.bounds[i]
        if result.margins is not None:
            per_margin[:, a:b] = result.margins
        else:
            margin[a:b], feasible[a:b] = result.margin, result.feasible
            if max_level is not None and result.max_level is not None:
                max_level[a:b] = result.max_level
        got = result.layers
        if got is not None and clear is not None and both is not None and worst is not None:
            clear[a:b], both[a:b], worst[a:b] = got.clear, got.feasible_and_clear, got.worst
            if clear_level is not None and got.clear_level is not None:
                clear_level[a:b] = got.clear_level
        evaluated[a:b] = True
        lp_count += result.lp_fallbacks
        done_count += b - a
        if progress is not None:
            progress(done_count / n if n else 1.0)

    completed = runner.run(_run_block, tasks, on_result, cancel) if len(tasks) else True
    completed = completed and bool(evaluated.all())
    if completed and progress is not None and n == 0:
        progress(1.0)

    per_feasible = None
    if reduction is None:
        how = _Reduction(tolerance, orientation_mode, levels)
        margin, feasible, level = _fold_orientations(per_margin, how)
        if max_level is not None and level is not None:
            max_level = level
        with np.errstate(invalid="ignore"):
            per_feasible = evaluated & (per_margin >= -tolerance)
    feasible = feasible & evaluated
    margin = np.where(evaluated, margin, np.nan)
    if max_level is not None:
        max_level = np.where(evaluated, max_level, -1)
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
        per_orientation_margin=per_margin if orient is not None and reduction is None else None,
        orientation_levels=levels,
        max_level=max_level,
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
        clear=None if clear is None else clear & evaluated,
        feasible_and_clear=None if both is None else both & evaluated,
        worst_clearance=None if worst is None else np.where(evaluated, worst, np.nan),
        interference_margin=layer_spec.margin if layer_spec is not None else None,
        clear_level=None if clear_level is None else np.where(evaluated, clear_level, -1),
    )


__all__ = [
    "DEFAULT_CHUNK",
    "DEFAULT_TASK_POSES",
    "INTERFERENCE_TASK_POSES",
    "MapStatus",
    "WorkspaceMap",
    "compute_map",
]
