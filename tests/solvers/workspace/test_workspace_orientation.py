"""Orientation workspaces: the tilt set's geometry, total orientation = every orientation of the
set feasible, max tilt = the deepest ring whose cone is feasible, folded == unfolded maps, plots."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from models.rotation import euler_xyz_to_matrix
from solvers.workspace import (
    compute_map,
    cone_set,
    constant_set,
    grid_points,
    orientation_map,
    slice_points,
)
from solvers.workspace.plots import orientation_figure, save_png


def test_cone_set_tilts_the_platform_axis_by_the_ring_angle():
    """Every orientation of ring j tips the platform z axis by angles[j] (and yaw does not)."""
    tilts = cone_set(0.45, rings=3, azimuths=6, yaws=(0.0, 0.7))
    assert tilts.size == 2 * (1 + 3 * 6)
    z_axis = euler_xyz_to_matrix(tilts.orientations)[:, :, 2]
    np.testing.assert_allclose(
        np.arccos(np.clip(z_axis[:, 2], -1, 1)), tilts.angles[tilts.levels], atol=1e-12
    )
    np.testing.assert_allclose(tilts.angles, [0.0, 0.15, 0.3, 0.45])
    with pytest.raises(InvalidInputError) as e:
        cone_set(2.0)
    assert e.value.field == "half_angle"


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_max_tilt_is_the_deepest_feasible_ring(name):
    """max_tilt(p) = angles[ℓ] with every orientation of rings ≤ ℓ feasible at p and one of
    ring ℓ + 1 not; the total-orientation map is feasible exactly where ℓ is the last ring."""
    robot = preset(name)
    spec = slice_points(robot, "z", None, (14, 12))
    tilts = cone_set(0.4, rings=4, azimuths=6)
    omap = orientation_map(robot, spec, tilts, "max_tilt")
    full = compute_map(robot, spec, orientations=tilts.orientations)
    np.testing.assert_array_equal(omap.wmap.margin, full.margin)  # folded in the worker == not
    np.testing.assert_array_equal(omap.wmap.feasible, full.feasible)
    assert full.per_orientation is not None
    ring_ok = np.stack(
        [full.per_orientation[tilts.levels == j].all(axis=0) for j in range(len(tilts.angles))]
    )
    for p in range(spec.n):
        depth = int(np.argmin(ring_ok[:, p])) - 1 if not ring_ok[:, p].all() else 4
        assert omap.wmap.max_level[p] == depth
        if depth < 0:
            assert np.isnan(omap.max_tilt[p])
        else:
            assert omap.max_tilt[p] == tilts.angles[depth]
    np.testing.assert_array_equal(omap.wmap.feasible, omap.wmap.max_level == 4)
    assert omap.wmap.per_orientation_margin is None
    assert 0 < np.isfinite(omap.max_tilt).sum() < spec.n  # the map has both kinds of points


def test_constant_orientation_is_the_single_orientation_map():
    robot = preset("romp")
    spec = grid_points(robot, (6, 6, 4))
    omap = orientation_map(robot, spec, constant_set([0.1, -0.05, 0.3]), "constant")
    ref = compute_map(robot, spec, orientations=[[0.1, -0.05, 0.3]])
    np.testing.assert_array_equal(omap.wmap.margin, ref.margin)
    assert omap.n_poses == spec.n
    with pytest.raises(InvalidInputError) as e:
        orientation_map(robot, spec, constant_set([0, 0, 0]), orientations=[[0, 0, 0]])
    assert e.value.field == "orientations"


def test_orientation_figures_write_png(tmp_path):
    robot = preset("romp")
    tilts = cone_set(0.3, rings=3, azimuths=4)
    for kind, spec in [
        ("max_tilt", slice_points(robot, "z", 1.5175, (10, 12))),
        ("max_tilt", grid_points(robot, (6, 6, 5))),
        ("total", slice_points(robot, "z", 1.5175, (10, 12))),
    ]:
        omap = orientation_map(robot, spec, tilts, kind)  # type: ignore[arg-type]
        path = save_png(orientation_figure(robot, omap), tmp_path / f"{kind}{spec.kind}.png", 60)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_orientation_map_on_dask_equals_serial():
    """The same call with executor=DaskExecutor(address) (blocks of positions as tasks) gives
    the serial map bit for bit."""
    from distributed import LocalCluster

    from solvers.workspace import DaskExecutor

    robot = preset("rowc")
    spec = grid_points(robot, (8, 6, 5))
    tilts = cone_set(0.2, rings=2, azimuths=4, yaws=(0.0, 0.3))
    ref = orientation_map(robot, spec, tilts, "max_tilt")
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
    ) as cluster:
        got = orientation_map(
            robot,
            spec,
            tilts,
            "max_tilt",
            executor=DaskExecutor(cluster.scheduler_address, task_poses=300, retries=1),
        )
    np.testing.assert_array_equal(got.wmap.margin, ref.wmap.margin)
    np.testing.assert_array_equal(got.max_tilt, ref.max_tilt)
