"""The clearance layers of one block of a workspace map, computed beside its feasibility.

A workspace map's block runner (``solvers.workspace.api``) calls :func:`block_layers` on the
same poses it evaluates for wrench feasibility, so the clear layer is split into the same
tasks, runs on the same executor (serial, process pool, Dask) and is cancelled between the
same blocks as the feasibility; a pose's clearance does not depend on its block, so maps are
bit-identical for every executor and task size.

    spec = LayerSpec(margin=0.005, orientation_mode="all", levels=None)
    layers = block_layers(robot, poses (K·n, 6), feasible (K, n), spec, model="II")
    layers.clear (n,), layers.feasible_and_clear (n,), layers.worst (n,) [m],
    layers.clear_level (n,) | None

Per pose the clearance is the worst over every checked pair, from the compiled worst-clearance
call (``solvers.interference.worst.worst_clearance`` with ``far=margin``): exact wherever it is
at or below the margin (to the 1e-9 m of the exact distances), a lower bound above it, so the
verdict is that of ``clearances``.

Folding the K orientations of a position (orientation-major rows, as the block evaluates them):

- mode "all" (every orientation): clear = clear at every orientation; worst = the minimum over
  them; feasible ∧ clear = feasible and clear at every orientation;
- mode "any" (some orientation): clear = clear at one orientation at least; worst = the maximum
  over them (the best orientation's worst pair); feasible ∧ clear = one orientation is both
  (not merely one feasible and another clear).

With levels (tilt rings), ``clear_level`` is the deepest level ℓ such that every orientation of
level ≤ ℓ is feasible and clear (−1: not even level 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.interference.clearance import check_margin
from solvers.interference.worst import worst_clearance

Array = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class LayerSpec:
    """What a block computes besides feasibility: ``margin`` [m] (a pose is clear when its worst
    clearance is ≥ margin), how orientations fold (``orientation_mode``), the (K,) ``levels``
    of the orientations or None."""

    margin: float
    orientation_mode: Literal["all", "any"] = "all"
    levels: IntArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", check_margin(self.margin, "interference_margin"))


@dataclass(frozen=True, eq=False)
class BlockLayers:
    """Per position (n,): clear, feasible_and_clear, worst clearance [m] (module doc: exact
    below the margin, a lower bound above; +inf with nothing to check), clear_level | None."""

    clear: Mask
    feasible_and_clear: Mask
    worst: Array
    clear_level: IntArray | None


def pose_worst(
    robot: Robot, poses: Array, margin: float, model: GeometricModel, name: str = "points"
) -> Array:
    """Worst clearance (N,) [m] of poses (N, 6): exact below ``margin``, a lower bound above
    (one compiled call over the poses: ``solvers.interference.worst``)."""
    return worst_clearance(robot, poses, margin=margin, far=margin, model=model, name=name).worst


def fold_layers(worst: Array, feasible: Mask, spec: LayerSpec) -> BlockLayers:
    """The layers (n,) of per-orientation worst clearances (K, n) [m] and feasibility (K, n)
    (module doc for the folding)."""
    clear_k = worst >= spec.margin
    both_k = clear_k & feasible
    if spec.orientation_mode == "all":
        clear, both, w = clear_k.all(axis=0), both_k.all(axis=0), worst.min(axis=0)
    else:
        clear, both, w = clear_k.any(axis=0), both_k.any(axis=0), worst.max(axis=0)
    level: IntArray | None = None
    if spec.levels is not None:
        n_levels = int(spec.levels.max()) + 1
        ok = np.stack([both_k[spec.levels == g].all(axis=0) for g in range(n_levels)])
        level = np.cumprod(ok, axis=0).sum(axis=0).astype(np.int64) - 1
    return BlockLayers(
        clear=np.asarray(clear, dtype=bool),
        feasible_and_clear=np.asarray(both, dtype=bool),
        worst=np.asarray(w, dtype=float),
        clear_level=level,
    )


def block_layers(
    robot: Robot, poses: Array, feasible: Mask, spec: LayerSpec, model: GeometricModel
) -> BlockLayers:
    """The clearance layers of a block: poses (K·n, 6) orientation-major [m, rad], their
    feasibility (K, n); folded per position (n,) as the module doc says."""
    k, n = feasible.shape
    worst = pose_worst(robot, poses, spec.margin, model).reshape(k, n)
    return fold_layers(worst, feasible, spec)


__all__ = [
    "BlockLayers",
    "LayerSpec",
    "block_layers",
    "fold_layers",
    "pose_worst",
]
