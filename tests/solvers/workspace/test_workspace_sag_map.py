"""sag_map / sag_orientation_map (solvers.workspace.sag): the sagging statics per pose in the
straight map's WorkspaceMap form, orientations folded as compute_map folds them, bounded,
cancellable."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import sagging_preset
from solvers.workspace import MapStatus, point_list, slice_points
from solvers.workspace.orientation import cone_set
from solvers.workspace.sag import sag_map, sag_orientation_map, sag_workspace


def test_map_is_sag_workspace_per_point() -> None:
    cam = sagging_preset("camera4")
    spec = slice_points(cam, "z", 20.0, (3, 2), inset=1.0)
    wmap = sag_map(cam, spec)
    ref = sag_workspace(cam, spec.points)
    assert wmap.status is MapStatus.COMPLETE
    assert wmap.feasible.tolist() == ref.feasible.tolist()
    np.testing.assert_allclose(wmap.margin, ref.margins, equal_nan=True)
    assert wmap.feasible_area == pytest.approx(spec.cell_area * ref.feasible.sum())


def test_orientations_all_any_and_tilt_levels() -> None:
    """'all' is the AND over the orientations, 'any' the OR; max_level the deepest ring whose
    every orientation (and every shallower ring's) is feasible; max_tilt its angle."""
    romp = sagging_preset("romp")
    spec = point_list(np.array([[0.0, -0.12, 1.0], [1.4, 1.0, 0.5]]))
    tilts = cone_set(0.2, rings=2, azimuths=3)
    om = sag_orientation_map(romp, spec, tilts, "max_tilt")
    per = np.array(
        [
            sag_workspace(romp, np.hstack([spec.points, np.tile(o, (2, 1))])).feasible
            for o in tilts.orientations
        ]
    )
    assert om.wmap.feasible.tolist() == per.all(axis=0).tolist()
    for i in range(2):
        depth = -1
        for lv in range(len(tilts.angles)):
            if not per[tilts.levels <= lv, i].all():
                break
            depth = lv
        assert om.wmap.max_level is not None
        assert om.wmap.max_level[i] == depth
        expected = np.nan if depth < 0 else tilts.angles[depth]
        np.testing.assert_equal(om.max_tilt[i], expected)
    anym = sag_map(romp, spec, orientations=tilts.orientations, orientation_mode="any")
    assert anym.feasible.tolist() == per.any(axis=0).tolist()


def test_bounded_and_cancellable() -> None:
    cam = sagging_preset("camera4")
    spec = slice_points(cam, "z", 20.0, (3, 3))
    with pytest.raises(InvalidInputError) as err:
        sag_map(cam, spec, max_poses=8)
    assert err.value.field == "region"
    stop = threading.Event()
    stop.set()
    wmap = sag_map(cam, spec, cancel=stop)
    assert wmap.status is MapStatus.CANCELLED
    assert not wmap.evaluated.any()
