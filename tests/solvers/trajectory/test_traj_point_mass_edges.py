"""Trajectories and stops for 3-DoF point-mass robots and degenerate stop inputs
: a result or a documented input error, never an internal exception."""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError, UnsupportedError
from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    Limits,
    MotionState,
    Path,
    StopStatus,
    line,
    plan_emergency_stop,
    plan_path,
    plan_point_to_point,
    sample,
)
from tests.robots_testlib import point_mass_definition


@pytest.fixture(scope="module", params=[4, 5], ids=["4-cables", "5-cables"])
def point_mass(request):
    corners = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3], [2, 0, 3]][: request.param]
    return robot_from_dict(point_mass_definition(corners, "skycam"))


def test_point_to_point_and_path_are_sampled_with_tensions(point_mass) -> None:
    X = point_mass.home_pose
    lim = Limits.uniform(0.5, 1.0, 10.0)
    for traj in (
        plan_point_to_point(point_mass, X, X + [0.3, 0.2, -0.1, 0, 0, 0], lim),
        plan_path(point_mass, Path((line(X[:3], X[:3] + [0.3, 0, 0]),)), lim),
    ):
        s = sample(point_mass, traj)
        assert s.feasibility is FeasibilityStatus.FEASIBLE
        W = np.stack([np.asarray(w) for w in s.cable_wrench])
        assert W.shape == (s.n, 3)  # force rows only
        # equilibrium W t = b along the motion, within bounds
        from models.kinematics import wrench_matrix

        Wm = wrench_matrix(point_mass, s.pose)
        np.testing.assert_allclose(
            np.einsum("nij,nj->ni", Wm, s.tensions), s.cable_wrench, atol=1e-6
        )
        assert np.all(s.tensions >= point_mass.t_min - 1e-6)


def test_controlled_stops_work_and_elastic_ones_are_refused(point_mass) -> None:
    st = MotionState(point_mass.home_pose, np.array([0.3, 0, 0, 0, 0, 0]))
    for strategy in ("time_optimal", "shortest_feasible"):
        plan = plan_emergency_stop(point_mass, st, strategy, 10.0, 10.0)
        assert plan.status is StopStatus.FEASIBLE
        assert plan.stop_time == pytest.approx(2 * np.sqrt(0.3 / 10.0), abs=1e-9)
    with pytest.raises(UnsupportedError, match="6-DoF"):
        plan_emergency_stop(point_mass, st, "time_optimal", elastic=True)
    with pytest.raises(UnsupportedError, match="6-DoF"):
        plan_emergency_stop(point_mass, st, "immediate")


@pytest.mark.parametrize("strategy", ["time_optimal", "immediate"])
@pytest.mark.parametrize("mass", [5e-324, 1e-300, 1e-9])
def test_subnormal_or_tiny_mass_elastic_stop_is_an_input_error(strategy, mass) -> None:
    """Regression (12.8): elastic stop with mass 5e-324 raised LinAlgError (HTTP 500)."""
    romp = preset("romp")
    st = MotionState(np.array([0.0, 0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError) as err:
        plan_emergency_stop(romp, st, strategy, elastic=True, mass=mass)
    assert err.value.field == "mass"
    # without the elastic model a tiny mass is a (rigid) result
    plan = plan_emergency_stop(romp, st, "time_optimal", mass=mass)
    assert plan.status in (StopStatus.FEASIBLE, StopStatus.INFEASIBLE)


@pytest.mark.parametrize("mass", [0.0, -1.0, float("nan"), float("inf"), 1e300])
def test_invalid_stop_mass(mass) -> None:
    st = MotionState(np.array([0.0, 0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError) as err:
        plan_emergency_stop(preset("romp"), st, mass=mass)
    assert err.value.field == "mass"
