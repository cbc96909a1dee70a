"""compute_map: reference cases, monotonicity properties, orientation sets, progress, cancel."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.presets import preset
from solvers.workspace import (
    MapStatus,
    SerialExecutor,
    compute_map,
    grid_points,
    point_list,
    slice_points,
)
from tests.solvers.workspace.workspace_testlib import random_robot

ROMP_GRID = (30, 30, 15)


@pytest.fixture(scope="module")
def romp_maps():
    robot = preset("romp")
    spec = grid_points(robot, ROMP_GRID)
    return {
        "intact": compute_map(robot, spec, executor="serial"),
        "without_1": compute_map(robot, spec, remove_cable=0, executor="serial"),
    }


def test_grid_is_cell_centred():
    """Cells tile the box: N x cell volume = box volume; points are cell centres."""
    box = np.array([[0.0, -1.0, 0.5], [2.0, 1.0, 1.5]])
    spec = grid_points(box, (4, 5, 2))
    assert spec.n == 40
    assert spec.kind == "grid"
    assert spec.cell_volume * spec.n == pytest.approx(4.0)
    np.testing.assert_allclose(spec.axes[0], [0.25, 0.75, 1.25, 1.75])
    np.testing.assert_allclose(spec.points.reshape(4, 5, 2, 3)[1, 2, 1], [0.75, 0.0, 1.25])
    sl = slice_points(box, "y", 0.2, (4, 2))
    assert sl.plane_axes == (0, 2)
    assert np.all(sl.points[:, 1] == 0.2)
    assert sl.cell_area * sl.n == pytest.approx(2.0)


def test_romp_reference_fractions(romp_maps):
    """ROMP, gravity only, zero orientation, t in [100, 2667] N, 30 x 30 x 15 cells over the frame.

    Pinned values (this implementation; the thesis shows Fig. 1.17 / 5.1 as pictures only):
    intact 51.17 % of the frame box (34.55 m³), after losing cable 1: 24.28 % (16.40 m³).
    """
    intact, failed = romp_maps["intact"], romp_maps["without_1"]
    assert intact.status is MapStatus.COMPLETE
    assert intact.lp_fallbacks == 0
    assert intact.feasible_fraction == pytest.approx(0.51170, abs=2e-5)
    assert intact.feasible_volume == pytest.approx(34.551, abs=1e-2)
    assert failed.feasible_fraction == pytest.approx(0.24281, abs=2e-5)
    assert failed.feasible_volume == pytest.approx(16.395, abs=1e-2)
    assert failed.robot_name == "romp-without-1"
    assert failed.removed_cable == 0
    # margins are bounded by half the tension range
    assert np.nanmax(intact.margin) <= (2667 - 100) / 2 + 1e-9


def test_romp_home_pose_is_feasible():
    robot = preset("romp")
    wmap = compute_map(robot, robot.home_pose[None, :])
    assert wmap.feasible[0]
    assert wmap.margin[0] > 100.0


def _slack_variant(robot, k):
    """The intact robot whose cable k may go slack (t_min,k = 0)."""
    lo = np.array(robot.t_min)
    lo[k] = 0.0
    return robot.with_tension_limits(lo, robot.t_max)


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_removing_a_cable_never_enlarges_the_map(name):
    """map(robot without k) ⊆ map(intact robot with t_min,k = 0), every k.

    A solution with m − 1 cables is one with t_k = 0. With t_min,k > 0 the inclusion can fail
    (see the next test): the intact robot must then keep pulling with cable k.
    """
    robot = preset(name)
    spec = grid_points(robot, (12, 8, 8))
    for k in range(robot.m):
        failed = compute_map(robot, spec, remove_cable=k, executor="serial")
        intact = compute_map(_slack_variant(robot, k), spec, executor="serial")
        assert not np.any(failed.feasible & ~intact.feasible), k
        assert failed.feasible.sum() <= intact.feasible.sum()


@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(0, 7))
def test_removing_a_cable_random_robots(seed, k):
    """Property: the inclusion above holds for random 8-cable robots too."""
    robot = random_robot(seed, m=8, suspended=seed % 2 == 0)
    robot = robot.with_platform(robot.platform.with_mass(float(3 + seed % 10)))
    spec = grid_points(robot, (6, 6, 6), inset=0.2)
    failed = compute_map(robot, spec, remove_cable=k, executor="serial")
    intact = compute_map(_slack_variant(robot, k), spec, executor="serial")
    assert not np.any(failed.feasible & ~intact.feasible)


def test_positive_minimum_tension_counterexample(romp_maps):
    """With t_min = 100 N on the lost cable there are poses feasible only after the failure."""
    intact, failed = romp_maps["intact"], romp_maps["without_1"]
    only_failed = failed.feasible & ~intact.feasible
    assert only_failed.sum() > 0
    assert np.all(intact.margin[only_failed] < 0)


def test_dynamic_workspace_shrinks_with_acceleration_box():
    """Nested acceleration boxes give nested maps and non-increasing margins (ROMP)."""
    robot = preset("romp")
    spec = grid_points(robot, (10, 10, 6))
    shape = np.array([1.0, 1.0, 1.0, 0.2, 0.2, 0.2])
    prev = None
    for scale in [0.0, 0.5, 1.0, 2.0, 4.0]:
        wmap = compute_map(
            robot, spec, acceleration_box=(-scale * shape, scale * shape), executor="serial"
        )
        if prev is not None:
            assert not np.any(wmap.feasible & ~prev.feasible)
            assert np.all(wmap.margin <= prev.margin + 1e-9)
        prev = wmap
    assert prev is not None
    assert prev.feasible.sum() < compute_map(robot, spec).feasible.sum()


def test_external_wrench_box_shrinks_and_zero_box_is_gravity_only():
    robot = preset("rowc")
    spec = grid_points(robot, (12, 3, 10))
    base = compute_map(robot, spec)
    zero = compute_map(robot, spec, external_wrench_box=(np.zeros(6), np.zeros(6)))
    np.testing.assert_array_equal(base.margin, zero.margin)
    jet = np.array([0, 30.0, 0, 0, 0, 0])
    boxed = compute_map(robot, spec, external_wrench_box=(-jet, jet))
    assert np.all(boxed.margin <= base.margin + 1e-9)
    assert boxed.feasible.sum() < base.feasible.sum()


def test_wrench_closure_contains_wrench_feasible():
    robot = preset("romp")
    spec = grid_points(robot, (10, 10, 6))
    wfw = compute_map(robot, spec)
    wcw = compute_map(robot, spec, wrench_closure=True)
    assert not np.any(wfw.feasible & ~wcw.feasible)
    assert wcw.feasible.sum() > wfw.feasible.sum()


def test_orientation_sets():
    """'all' is the AND over orientations, 'any' the OR; K = 1 equals full poses."""
    robot = preset("romp")
    spec = slice_points(robot, "z", 1.5, (12, 12))
    orients = np.array([[0, 0, 0], [0.2, 0, 0], [0, -0.2, 0.3]])
    all_map = compute_map(robot, spec, orientations=orients)
    any_map = compute_map(robot, spec, orientations=orients, orientation_mode="any")
    assert all_map.per_orientation is not None
    assert all_map.per_orientation.shape == (3, spec.n)
    np.testing.assert_array_equal(all_map.feasible, all_map.per_orientation.all(axis=0))
    np.testing.assert_array_equal(any_map.feasible, all_map.per_orientation.any(axis=0))
    single = compute_map(
        robot, point_list(np.hstack([spec.points, np.tile(orients[1], (spec.n, 1))]))
    )
    np.testing.assert_array_equal(single.margin, all_map.per_orientation_margin[1])
    assert all_map.feasible_area == pytest.approx(spec.cell_area * all_map.feasible.sum())


def test_progress_and_cancel():
    robot = preset("romp")
    spec = grid_points(robot, (10, 10, 10))
    seen: list[float] = []
    wmap = compute_map(robot, spec, chunk_size=100, progress=seen.append)
    assert seen == sorted(seen)
    assert seen[-1] == 1.0
    assert len(seen) == 10
    assert wmap.status is MapStatus.COMPLETE

    cancel = threading.Event()

    def stop_at_third(fraction: float) -> None:
        if fraction >= 0.3:
            cancel.set()

    part = compute_map(
        robot,
        spec,
        chunk_size=100,
        progress=stop_at_third,
        cancel=cancel,
        executor=SerialExecutor(),
    )
    assert part.status is MapStatus.CANCELLED
    assert part.evaluated.sum() == 300
    np.testing.assert_array_equal(part.margin[part.evaluated], wmap.margin[part.evaluated])
    assert np.all(np.isnan(part.margin[~part.evaluated]))
    assert not part.feasible[~part.evaluated].any()


def test_bad_inputs_are_named():
    robot = preset("romp")
    with pytest.raises(InvalidInputError) as e:
        compute_map(robot, np.zeros((3, 3)), remove_cable=8)
    assert e.value.field == "remove_cable"
    with pytest.raises(InvalidInputError) as e:
        compute_map(robot, np.zeros((3, 3)), external_wrench_box=(np.ones(6), np.zeros(6)))
    assert e.value.field == "external_wrench_box"
    with pytest.raises(InvalidInputError) as e:
        compute_map(robot, np.zeros((3, 4)))
    assert e.value.field == "points"
    with pytest.raises(InvalidInputError) as e:
        compute_map(robot, np.zeros((3, 3)), model="III")  # type: ignore[arg-type]
    assert e.value.field == "model"
    with pytest.raises(InvalidInputError) as e:
        compute_map(robot, np.zeros((3, 3)), orientations=np.zeros((2, 2)))
    assert e.value.field == "orientations"


def test_model_two_is_close_to_model_one(romp_maps):
    """Pulleys of 75 mm move the boundary only slightly (ROMP)."""
    robot = preset("romp")
    wmap = compute_map(robot, grid_points(robot, ROMP_GRID), model="II")
    differ = np.mean(wmap.feasible != romp_maps["intact"].feasible)
    assert differ < 0.05
