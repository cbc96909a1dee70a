"""The clear layer of workspace maps (``compute_map(..., interference=True)``): equal to
``clearances()`` pose by pose, folded over orientations as documented (every / at least one),
the same for every executor and task size, cancelled with the map, and the orientation maps'
deepest feasible-and-clear ring."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

from models.definition import robot_from_dict, robot_to_dict
from models.errors import InvalidInputError
from models.presets import preset
from models.robot import Robot
from solvers.interference import clearances
from solvers.interference.maps import interference_map
from solvers.workspace import (
    ProcessExecutor,
    compute_map,
    cone_set,
    grid_points,
    orientation_map,
    point_list,
    slice_points,
)

from .test_maps import _cell

MARGIN = 0.0005


def _rowc_cell() -> Robot:
    """ROWC with a box near cable 0's way and a sphere in the middle of the frame."""
    d = robot_to_dict(preset("rowc"))
    d["obstacles"] = [
        {"name": "block", "shape": "box", "centre": [0.9, 0.2, 0.3], "half_extents": [0.1] * 3},
        {"name": "ball", "shape": "sphere", "centre": [1.9, 0.5, 0.4], "radius": 0.06},
    ]
    return robot_from_dict(d)


def _poses(points: np.ndarray, orientation: Any) -> np.ndarray:
    X = np.zeros((points.shape[0], 6))
    X[:, :3] = points
    X[:, 3:] = orientation
    return X


def test_slice_layer_equals_clearances_pose_by_pose() -> None:
    """ROMP (model II) with a pallet and a column: per point the verdict of ``clearances``, the
    worst clearance exact wherever it is below the margin and never above the exact one."""
    robot = _cell()
    spec = slice_points(robot, "z", 1.5175, (14, 12))
    wmap = compute_map(
        robot, spec, model="II", interference=True, interference_margin=MARGIN, task_size=37
    )
    assert wmap.clear is not None
    assert wmap.worst_clearance is not None
    exact = clearances(robot, _poses(spec.points, 0.0), margin=MARGIN, model="II")
    np.testing.assert_array_equal(wmap.clear, ~exact.interference)
    assert 0 < wmap.clear.sum() < spec.n  # both verdicts occur
    np.testing.assert_array_equal(wmap.feasible_and_clear, wmap.feasible & wmap.clear)
    below = exact.worst < MARGIN
    # the compiled worst-clearance call agrees with the pairwise kernel to the 1e-9 m of the
    # exact distances (its GJK starts elsewhere), not bit for bit
    np.testing.assert_allclose(wmap.worst_clearance[below], exact.worst[below], rtol=0, atol=1e-9)
    assert np.all(wmap.worst_clearance <= exact.worst + 1e-9)
    assert np.all(wmap.worst_clearance[~below] >= MARGIN)
    # the domain's interference_map gives the same layers
    _, layers = interference_map(robot, spec, margin=MARGIN, model="II")
    np.testing.assert_array_equal(layers.clear, wmap.clear)
    np.testing.assert_array_equal(layers.worst, wmap.worst_clearance)
    # without interference the map is unchanged and has no layers
    plain = compute_map(robot, spec, model="II")
    assert plain.clear is None
    assert plain.worst_clearance is None
    np.testing.assert_array_equal(plain.feasible, wmap.feasible)
    np.testing.assert_array_equal(plain.margin, wmap.margin)


@pytest.mark.parametrize("mode", ["all", "any"])
def test_orientations_fold_every_or_one(mode: str) -> None:
    """ROWC: at zero orientation its crossing lower pairs meet (interference), turned by
    0.05 rad about z they clear. 'all' = clear at every orientation, 'any' = at one; feasible ∧
    clear of 'any' needs one orientation that is both."""
    robot = _rowc_cell()
    spec = grid_points(robot, (5, 4, 3), inset=0.15)
    orient = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.05, 0.0, -0.05]])
    wmap = compute_map(
        robot,
        spec,
        orientations=orient,
        orientation_mode=mode,  # type: ignore[arg-type]
        interference=True,
        interference_margin=MARGIN,
        task_size=7,
    )
    per = compute_map(robot, spec, orientations=orient, orientation_mode=mode)  # type: ignore[arg-type]
    assert per.per_orientation is not None
    worst = np.stack([clearances(robot, _poses(spec.points, o)).worst for o in orient])
    clear_k = worst >= MARGIN
    both_k = clear_k & per.per_orientation
    fold = np.all if mode == "all" else np.any
    np.testing.assert_array_equal(wmap.clear, fold(clear_k, axis=0))
    np.testing.assert_array_equal(wmap.feasible_and_clear, fold(both_k, axis=0))
    best = worst.min(axis=0) if mode == "all" else worst.max(axis=0)
    below = best < MARGIN
    assert wmap.worst_clearance is not None
    np.testing.assert_allclose(wmap.worst_clearance[below], best[below], rtol=0, atol=1e-9)
    assert not clear_k[0].any()  # zero orientation: the crossing pairs meet everywhere
    assert wmap.clear is not None
    assert wmap.feasible_and_clear is not None
    if mode == "any":
        assert wmap.clear.any()
        assert wmap.feasible_and_clear.sum() <= (wmap.feasible & wmap.clear).sum()
    else:
        assert not wmap.clear.any()


def test_executors_and_task_sizes_agree() -> None:
    """Serial with one size of task, a process pool with another: bit-identical layers."""
    robot = _rowc_cell()
    spec = point_list(_poses(grid_points(robot, (6, 5, 2), inset=0.1).points, [0.0, 0.0, 0.05]))
    kw: dict[str, Any] = dict(interference=True, interference_margin=0.002)
    a = compute_map(robot, spec, executor="serial", task_size=11, **kw)
    b = compute_map(robot, spec, executor=ProcessExecutor(max_workers=2), task_size=13, **kw)
    for name in ("feasible", "margin", "clear", "feasible_and_clear", "worst_clearance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert spec.poses is not None
    exact = clearances(robot, spec.poses, margin=0.002)
    np.testing.assert_array_equal(a.clear, ~exact.interference)


def test_cancel_stops_the_layer_with_the_map() -> None:
    robot = _rowc_cell()
    spec = grid_points(robot, (6, 6, 6))
    event = threading.Event()
    calls = 0

    def progress(_: float) -> None:
        nonlocal calls
        calls += 1
        if calls == 2:
            event.set()

    wmap = compute_map(
        robot, spec, interference=True, task_size=20, progress=progress, cancel=event
    )
    assert wmap.status.value == "cancelled"
    assert wmap.clear is not None
    assert wmap.worst_clearance is not None
    assert 0 < wmap.evaluated.sum() < spec.n
    assert not wmap.clear[~wmap.evaluated].any()
    assert np.isnan(wmap.worst_clearance[~wmap.evaluated]).all()
    assert np.isfinite(wmap.worst_clearance[wmap.evaluated]).all()


def test_orientation_map_deepest_clear_ring() -> None:
    """A max-tilt map: clear = clear at every orientation of the cone; ``max_clear_tilt`` the
    deepest ring whose orientations are all feasible and clear (≤ max_tilt), by brute force."""
    robot = _rowc_cell()
    spec = slice_points(robot, "z", 0.45, (6, 5), inset=0.2)
    tilts = cone_set(0.1, rings=2, azimuths=4, yaws=(0.05,))
    omap = orientation_map(
        robot, spec, tilts, "max_tilt", interference=True, interference_margin=MARGIN
    )
    ref = compute_map(robot, spec, orientations=tilts.orientations)
    assert ref.per_orientation is not None
    assert omap.max_clear_tilt is not None
    worst = np.stack([clearances(robot, _poses(spec.points, o)).worst for o in tilts.orientations])
    both_k = (worst >= MARGIN) & ref.per_orientation
    np.testing.assert_array_equal(omap.wmap.clear, (worst >= MARGIN).all(axis=0))
    depth = np.full(spec.n, -1)
    for j in range(len(tilts.angles)):
        depth = np.where((depth == j - 1) & both_k[tilts.levels == j].all(axis=0), j, depth)
    expect = np.where(depth >= 0, tilts.angles[np.maximum(depth, 0)], np.nan)
    np.testing.assert_array_equal(omap.max_clear_tilt, expect)
    ok = ~np.isnan(expect)
    assert ok.any()
    assert np.all(omap.max_clear_tilt[ok] <= omap.max_tilt[ok])


def test_bad_margin_names_the_field() -> None:
    with pytest.raises(InvalidInputError) as err:
        compute_map(preset("rowc"), [[1.5, 0.35, 0.59]], interference=True, interference_margin=11)
    assert err.value.field == "interference_margin"
