"""The worst clearance per pose without every pair's value: maps and per-cycle checks.

    w = worst_clearance(robot, poses, margin=0.005)            # exact worst and its pair
    w.worst (N,) [m]; w.pair (N,) pair_table index; w.interference (N,) bool; w.status
    w = worst_clearance(robot, poses, margin=0.005, far=0.005)  # exact below 5 mm only (maps)

The same solids, pairs, end exclusion and values as :func:`clearances` (``clearance`` module
doc), found by branch and bound in one compiled call for the whole batch (``_worst_kernel``):
every cable pair in closed form, cheap lower bounds for the others (bounding spheres, the
platform's facet half-spaces), GJK only where a bound could still be the minimum.

- ``far = inf`` (default): ``worst`` is the exact worst clearance and ``pair`` its pair (ties:
  the lowest index), the same as ``clearances(...).worst`` / ``.worst_pair`` to rounding.
- ``far`` finite: a pair whose lower bound exceeds ``far`` is not computed; ``worst`` is exact
  where it is ≤ far and a lower bound of the exact worst where it is above (the verdict at a
  margin ≤ far is the same).
- ``verdict_only=True``: also stops at a pose's first exact value below the margin (it
  interferes). ``worst`` is then a lower bound of the exact worst everywhere (below the margin
  it may be a bound of another pair, down to the floor −(sum of the ball radii)); the verdicts
  are the same.

Per control cycle: :func:`check_pose` (one pose: the exact worst clearance, its pair's label,
the verdict) and its cost model :func:`check_cost_us` against ``CHECK_BUDGET_US`` — what the
control stream serves (:func:`check_refusal`: the reason it refuses the check at open).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from models.collision import ConvexShape, Obstacle
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, as_robot_poses
from models.presets import preset
from models.robot import Robot
from solvers.interference import _worst_kernel
from solvers.interference.clearance import (
    MAX_MARGIN,
    InterferenceStatus,
    Pair,
    _packed,
    check_margin,
    clearances,
)

Array = npt.NDArray[np.float64]
#: per-message budget of the interference check on the control stream [µs]: an eighth of the
#: 2 ms cycle of a 500 Hz controller
CHECK_BUDGET_US = 250.0
#: cost model of one check [µs] = CHECK_FIXED_US + CHECK_PER_PAIR_US × pairs: about twice the
#: per-message figures of bench/bench_interference.py ("interference check per message") on
#: the loaded 2-core host (≈ 17 µs + 0.04 µs per pair, ROMP and ROWC, 0 to 50 obstacles)
CHECK_FIXED_US = 40.0
CHECK_PER_PAIR_US = 0.1


@dataclass(frozen=True, eq=False)
class WorstClearance:
    """Per pose (N,): worst [m] (module doc: exact, or a lower bound above ``far``), pair the
    pair_table index (−1: the robot has no pair), margin [m]; pairs the robot's pair_table."""

    worst: Array
    pair: npt.NDArray[np.int64]
    margin: float
    pairs: tuple[Pair, ...]

    @property
    def interference(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.worst < self.margin)

    @property
    def status(self) -> list[InterferenceStatus]:
        return [
            InterferenceStatus.INTERFERENCE if x else InterferenceStatus.CLEAR
            for x in self.interference.tolist()
        ]


def worst_clearance(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    margin: float = 0.0,
    far: float = np.inf,
    verdict_only: bool = False,
    model: GeometricModel | None = None,
    name: str = "poses",
    checked: bool = False,
) -> WorstClearance:
    """Worst clearance and its pair at poses (6,) or (N, 6) [m, rad] (module doc). ``model``
    the cable geometry (default the robot's own). ``checked=True``: the poses are already a
    validated (N, 6) float array of this robot (no copy, no check: the per-cycle path)."""
    margin = check_margin(margin)
    far_v = float(far)
    if np.isnan(far_v):
        raise InvalidInputError("must be a number [m]", field="far")
    raw = poses if checked else np.atleast_2d(as_robot_poses(robot, poses, name))
    X = np.require(raw, dtype=np.float64, requirements=["C", "W"])  # one compiled signature
    mdl: GeometricModel = robot.own_model if model is None else model
    if mdl not in ("I", "II"):
        raise InvalidInputError(f"unknown geometric model '{mdl}', expected 'I' or 'II'", "model")
    pk = _packed(robot)
    N = X.shape[0]
    worst = np.empty(N)
    pair = np.empty(N, dtype=np.int64)
    flag = np.zeros(N, dtype=np.bool_)
    if not pk.pairs:
        return WorstClearance(np.full(N, np.inf), np.full(N, -1, np.int64), margin, pk.pairs)
    head, floor = _kernel_args(robot, mdl)
    kernel: Callable[..., None] = _worst_kernel.worst_clearances  # robot arguments packed
    kernel(X, *head, far_v, margin, bool(verdict_only), floor, worst, pair, flag)
    if flag.any():  # geometry the kernel leaves to the reference path (``_worst_kernel`` doc)
        ref = clearances(robot, X[flag], margin=margin, model=mdl, name=name, exact_below=far_v)
        worst[flag] = ref.worst
        pair[flag] = ref.worst_pair
    return WorstClearance(worst, pair, margin, pk.pairs)


@dataclass(frozen=True)
class PoseCheck:
    """The interference check of one pose: worst clearance [m] (exact) and its pair's label
    (None: the robot has no pair), interference = worst < margin [m]."""

    worst: float
    pair: str | None
    interference: bool
    margin: float


def check_pose(
    robot: Robot, pose: npt.ArrayLike, *, margin: float = 0.0, model: GeometricModel | None = None
) -> PoseCheck:
    """The exact worst clearance at one pose (6,) [m, rad] and whether it is below ``margin``
    [m] (the per-cycle check of a distribution). Six finite numbers for a spatial robot are
    taken as they are (the distribution validated them: no second pass); anything else is
    validated, an invalid pose an InvalidInputError naming ``pose``."""
    X = np.array(pose, dtype=np.float64).reshape(1, -1)
    mdl = robot.own_model if model is None else model
    pk = _packed(robot)
    if not (
        X.shape == (1, 6)
        and robot.motion == "spatial"
        and math.isfinite(float(X.sum()))
        and math.isfinite(margin)
        and abs(margin) <= MAX_MARGIN
        and mdl in ("I", "II")
        and pk.pairs
    ):  # the general path: validated, errors named
        w = worst_clearance(robot, pose, margin=margin, model=model, name="pose")
        k, worst = int(w.pair[0]), float(w.worst[0])
        return PoseCheck(worst, w.pairs[k].label if k >= 0 else None, worst < w.margin, w.margin)
    # a 6-DoF pose the caller's distribution already took: no second validation, one call
    head, floor = _kernel_args(robot, mdl)
    out, pair, flag = np.empty(1), np.empty(1, dtype=np.int64), np.zeros(1, dtype=np.bool_)
    kernel: Callable[..., None] = _worst_kernel.worst_clearances
    kernel(X, *head, np.inf, float(margin), False, floor, out, pair, flag)
    if flag[0]:  # the reference path (``_worst_kernel`` doc)
        ref = clearances(robot, X, margin=margin, model=mdl, name="pose")
        out[0], pair[0] = ref.worst[0], ref.worst_pair[0]
    k, worst = int(pair[0]), float(out[0])
    return PoseCheck(worst, pk.pairs[k].label if k >= 0 else None, worst < margin, float(margin))


def check_cost_us(robot: Robot) -> float:
    """The cost model of one :func:`check_pose` [µs] (``CHECK_FIXED_US``,
    ``CHECK_PER_PAIR_US``): linear in the robot's pair count."""
    return CHECK_FIXED_US + CHECK_PER_PAIR_US * len(_packed(robot).pairs)


def check_refusal(robot: Robot) -> str | None:
    """Why a control stream cannot check interference every message (None: it can): the cost
    model above ``CHECK_BUDGET_US``. Under 90 characters (it ends a close reason)."""
    cost = check_cost_us(robot)
    if cost <= CHECK_BUDGET_US:
        return None
    return (
        f"{len(_packed(robot).pairs)} pairs cost ~{cost:.0f} µs per message, above the "
        f"{CHECK_BUDGET_US:.0f} µs budget"
    )


def _kernel_args(robot: Robot, model: GeometricModel) -> tuple[tuple[Any, ...], float]:
    """The robot's arguments of ``_worst_kernel.worst_clearances`` (exit points … pp_bound, as
    writable contiguous arrays: one compiled signature whatever the robot's arrays' flags) and
    its floor, the smallest value any pair can have [m] (−(largest sum of two ball radii)),
    kept per robot and model (the per-cycle path pays one look-up)."""
    per = _ARGS.get(robot)
    if per is None:
        per = _ARGS[robot] = {}
    got = per.get(model)
    if got is not None:
        return got
    pk = _packed(robot)
    A, axes, prad, b = (
        np.array(a, dtype=float, order="C", copy=True)
        for a in (robot.exit_points, robot.pulley_axis, robot.pulley_radius, robot.anchor_points)
    )
    head = (
        A, axes, prad, model == "II" and robot.has_pulleys, b, pk.radius, pk.shared,
        float(robot.end_exclusion), pk.pp_verts, pk.pp_start, pk.pp_planes, pk.pl_start,
        pk.ob_verts, pk.ob_start, pk.ob_radius, pk.ob_disc, pk.ob_axis, pk.ob_centre,
        pk.ob_bound, pk.pp_centre, pk.pp_bound,
    )  # fmt: skip
    r = float(pk.radius.max()) if pk.radius.size else 0.0
    ob = float(pk.ob_radius.max()) if pk.ob_radius.size else 0.0
    got = per[model] = (head, -(2.0 * r + ob) - 1e-12)
    return got


_ARGS: weakref.WeakKeyDictionary[Robot, dict[str, tuple[tuple[Any, ...], float]]] = (
    weakref.WeakKeyDictionary()
)


def warmup() -> None:
    """Compile (or load from the on-disk cache) the worst-clearance kernel."""
    robot = preset("romp")
    ob = Obstacle("warmup", "sphere", ConvexShape(np.array([[0.0, 0.0, 0.5]]), 0.1), {})
    robot = replace(robot, obstacles=(ob,))
    worst_clearance(robot, robot.home_pose)
    worst_clearance(robot, robot.home_pose, far=0.0, verdict_only=True)


__all__ = [
    "CHECK_BUDGET_US",
    "CHECK_FIXED_US",
    "CHECK_PER_PAIR_US",
    "PoseCheck",
    "WorstClearance",
    "check_cost_us",
    "check_pose",
    "check_refusal",
    "warmup",
    "worst_clearance",
]
