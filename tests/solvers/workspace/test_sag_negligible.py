"""Is sag negligible? (solvers.workspace.sag.sag_negligible): ROMP within 1 % and 1 mm of the
straight model, camera4 not; the per-pose errors against the two models solved separately;
bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError, UnsupportedError
from models.presets import preset, sagging_preset
from solvers.tension import DistributionContext, distribute
from solvers.tension.sag import distribute_sag
from solvers.workspace import slice_points
from solvers.workspace.sag import sag_negligible


def test_romp_negligible_camera4_not() -> None:
    romp = sagging_preset("romp")
    v = sag_negligible(
        romp, slice_points(romp, "z", 1.0, (3, 3)), tension_tolerance=0.01, length_tolerance=1e-3
    )
    assert v.negligible, v.reason
    assert 0.0 < v.worst_tension < 0.01
    assert 0.0 < v.worst_length < 1e-3
    cam = sagging_preset("camera4")
    v = sag_negligible(cam, slice_points(cam, "z", 20.0, (3, 3), inset=1.0))
    assert not v.negligible
    assert v.worst_tension > 0.1
    assert v.worst_length > 0.05


def test_errors_against_the_two_models_separately() -> None:
    """At camera4's home pose: the tension error from the straight robot's own distribute and
    the sagging statics, the length error from the straight elastic chord at its tension."""
    cam = sagging_preset("camera4")
    X = cam.home_pose
    v = sag_negligible(cam, X[None, :])
    straight = preset("camera4")
    d0 = distribute(
        straight, X, model=cam.own_model, context=DistributionContext(straight, use_kernel=False)
    )
    s = distribute_sag(cam, X)
    t_cat = s.distribution.tensions
    assert v.tension_error[0] == pytest.approx(
        np.max(np.abs(d0.tensions - t_cat) / t_cat), rel=1e-6
    )
    assert s.cables is not None
    chord = s.cables.catenary.chord + cam.dead_lengths  # model I: exit point to anchor
    L0 = chord / (1.0 + d0.tensions / cam.stiffness_coefficients)
    assert v.length_error[0] == pytest.approx(
        np.max(np.abs(L0 - s.cables.unstrained_lengths)), rel=1e-6
    )


def test_bad_input_is_named() -> None:
    cam = sagging_preset("camera4")
    for kwargs, field in (
        ({"tension_tolerance": 0.0}, "tension_tolerance"),
        ({"length_tolerance": -1.0}, "length_tolerance"),
    ):
        with pytest.raises(InvalidInputError) as err:
            sag_negligible(cam, cam.home_pose[None, :], **kwargs)
        assert err.value.field == field
    with pytest.raises(InvalidInputError) as err:
        sag_negligible(cam, [[np.nan, 0.0, 1.0]])
    assert err.value.field == "points"
    with pytest.raises(UnsupportedError):
        sag_negligible(preset("camera4"), cam.home_pose[None, :])
