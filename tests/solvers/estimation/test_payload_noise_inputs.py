"""A tension std whose square under- or overflows is bad input on every estimator, not a
division by zero inside one."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.estimation import RecursivePayloadEstimator, estimate_payload

ROMP = preset("romp")


@pytest.mark.parametrize("std", [0.0, 1e-200, 1e200, float("nan"), float("inf"), -1.0])
def test_a_std_out_of_range_names_its_field(std):
    with pytest.raises(InvalidInputError) as err:
        RecursivePayloadEstimator(ROMP, tension_std=std)
    assert err.value.field == "tension_std"
    t = np.full(ROMP.m, 1000.0)
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, ROMP.home_pose, t, tension_std=std)
    assert err.value.field == "tension_std"


def test_the_extremes_of_the_range_are_accepted():
    for std in (1e-100, 1e100):
        est = RecursivePayloadEstimator(ROMP, tension_std=std)
        assert np.isfinite(1.0 / est._s2).all()  # the weight it divides by
