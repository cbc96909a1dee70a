"""Trajectories of a planar robot: point-to-point moves and paths in x, y, θ stay in
the plane, are sampled with tensions that balance the planar dynamics (W t = b, 3 rows), and
moves along z, φx, φy are refused naming the field."""

from __future__ import annotations

import numpy as np
import pytest

import solvers.trajectory as tr
from models.errors import InvalidInputError
from models.kinematics import cable_lengths, wrench_matrix
from models.presets import preset
from solvers.trajectory import FeasibilityStatus, Limits, MotionState, Path, StopStatus, line

LIMITS = Limits.uniform(0.5, 1.0, 10.0)


@pytest.fixture(scope="module")
def planar4():
    return preset("planar4")


def test_point_to_point_in_x_y_theta(planar4) -> None:
    X0 = planar4.home_pose
    target = X0 + [0.3, 0.2, 0, 0, 0, 0.05]
    traj = tr.plan_point_to_point(planar4, X0, target, LIMITS)
    s = tr.sample(planar4, traj)
    assert s.feasibility is FeasibilityStatus.FEASIBLE
    np.testing.assert_array_equal(s.pose[:, 2:5], 0.0)  # never leaves the plane
    np.testing.assert_allclose(s.pose[-1], target, atol=1e-12)
    np.testing.assert_array_equal(s.twist[:, 2:5], 0.0)
    W = wrench_matrix(planar4, s.pose)
    assert s.cable_wrench.shape == (s.n, 3)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", W, s.tensions), s.cable_wrench, atol=1e-6)
    b_expected = np.stack(
        [
            2.0 * s.acceleration[:, 0],
            2.0 * s.acceleration[:, 1],
            planar4.platform.inertia[2, 2] * s.acceleration[:, 5],
        ],
        axis=1,
    )
    np.testing.assert_allclose(s.cable_wrench, b_expected, atol=1e-9)  # CoM at P, no gravity
    np.testing.assert_allclose(s.cable_lengths, cable_lengths(planar4, s.pose), atol=1e-12)
    assert np.all(s.tensions >= planar4.t_min - 1e-6)
    assert np.all(s.tensions <= planar4.t_max + 1e-6)
    for method in ("qp_min_norm", "closed_form_improved"):
        assert (
            tr.sample(planar4, traj, tension_method=method).feasibility
            is FeasibilityStatus.FEASIBLE
        )


@pytest.mark.parametrize(("coord", "field"), [(2, "target"), (3, "target"), (4, "target")])
def test_moves_out_of_the_plane_are_refused(planar4, coord, field) -> None:
    target = planar4.home_pose.copy()
    target[coord] = 0.05
    with pytest.raises(InvalidInputError, match="off the plane") as err:
        tr.plan_point_to_point(planar4, planar4.home_pose, target, LIMITS)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("kind", "field"),
    [
        ("pose", "current.pose"),
        ("twist", "current.twist"),
        ("acceleration", "current.acceleration"),
    ],
)
def test_states_out_of_the_plane_are_refused(planar4, kind, field) -> None:
    parts = {"pose": planar4.home_pose.copy(), "twist": np.zeros(6), "acceleration": np.zeros(6)}
    parts[kind][3] = 0.02
    state = MotionState(parts["pose"], parts["twist"], parts["acceleration"])
    with pytest.raises(InvalidInputError) as err:
        tr.plan_point_to_point(planar4, state, planar4.home_pose, LIMITS)
    assert err.value.field == field


def test_paths_stay_in_the_plane(planar4) -> None:
    X0 = planar4.home_pose
    traj = tr.plan_path(
        planar4,
        Path(
            (
                line(X0, X0 + [0.3, 0, 0, 0, 0, 0.05]),
                line(X0 + [0.3, 0, 0, 0, 0, 0.05], X0 + [0.3, 0.25, 0, 0, 0, 0.0]),
            )
        ),
        LIMITS,
    )
    s = tr.sample(planar4, traj)
    assert s.feasibility is FeasibilityStatus.FEASIBLE
    np.testing.assert_array_equal(s.pose[:, 2:5], 0.0)
    with pytest.raises(InvalidInputError) as err:
        tr.plan_path(planar4, Path((line(X0, X0 + [0.3, 0, 0.1, 0, 0, 0]),)), LIMITS)
    assert err.value.field == "path"


def test_controlled_stop_in_the_plane(planar4) -> None:
    st = MotionState(planar4.home_pose, np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.1]))
    plan = tr.plan_emergency_stop(planar4, st, "time_optimal", 10.0, 10.0)
    assert plan.status is StopStatus.FEASIBLE
    assert plan.stop_time == pytest.approx(2 * np.sqrt(0.3 / 10.0), abs=1e-9)
    with pytest.raises(InvalidInputError) as err:
        tr.plan_emergency_stop(
            planar4,
            MotionState(planar4.home_pose, np.array([0.3, 0, 0.1, 0, 0, 0])),
            "time_optimal",
            10.0,
            10.0,
        )
    assert err.value.field == "state.twist"
