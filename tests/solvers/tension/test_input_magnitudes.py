"""Magnitudes that would overflow inside the linear algebra are input errors naming their field,
never a floating-point warning or a number computed from an overflow."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.kinematics import cable_geometry, wrench_from_geometry
from models.presets import preset
from solvers.tension import DistributionContext, Method, distribute

HUGE = [1e30, 1.3e221, 4.7e16, -2.5e-224, -2.7, 5.5e16]
SO_METHODS = [Method.SOTDA_CORNERS, Method.INTERMEDIATE, Method.SOTDA_GRID, Method.SOTDA_EXACT]


@pytest.mark.parametrize("use_kernel", [True, False])
@pytest.mark.parametrize("method", SO_METHODS)
def test_a_huge_direction_is_refused(method, use_kernel):
    rowc = preset("rowc")
    ctx = DistributionContext(rowc, use_kernel=use_kernel)
    with pytest.raises(InvalidInputError) as err:
        distribute(rowc, rowc.home_pose, method=method, direction=HUGE, context=ctx)
    assert err.value.field == "direction"


@pytest.mark.parametrize("method", SO_METHODS)
def test_a_direction_at_the_bound_is_served_without_warnings(method):
    rowc = preset("rowc")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        d = distribute(
            rowc,
            rowc.home_pose,
            method=method,
            direction=[1e7, 1.3e6, 4.7e-6, -2.5e-224, -2.7, 5.5e6],
        )
    assert d.action == "none"
    assert np.all((d.tensions >= rowc.t_min - 1e-9) & (d.tensions <= rowc.t_max + 1e-9))


@pytest.mark.parametrize("model", ["I", "II"])
def test_an_anchor_on_its_exit_point_gives_an_undefined_column_without_warnings(model):
    """The column of a zero-length cable is NaN (never ±inf), so W's moments are NaN too;
    the pose is on the exit point up to rounding, which may leave a tiny finite length."""
    romp = preset("romp")
    X = np.concatenate([romp.exit_points[0] - romp.anchor_points[0], np.zeros(3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        geom = cable_geometry(romp, np.stack([X, romp.home_pose]), model)
        W = wrench_from_geometry(geom)
    assert not np.isinf(W).any()
    assert np.isfinite(W[1]).all()
