"""Calibration experiment design: expected accuracy from the identification
Jacobian, checked against a Monte Carlo of the self-calibration; greedy pose designer."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from solvers.estimation.calibration_sim import THESIS_POSITIONS, thesis_robot
from solvers.estimation.experiment_design import (
    design_png,
    design_poses,
    expected_accuracy,
    monte_carlo_accuracy,
    pose_blocks,
    reduced_information,
)
from tests.robots_testlib import point_mass_definition

ROBOT = thesis_robot()


@pytest.fixture(scope="module")
def design():
    return design_poses(ROBOT, 20, encoder_noise=1e-4, grid=4, tilt=0.5)


def test_level_thesis_poses_are_not_identifiable_without_orientations():
    """Tab. 3.6 poses all level, orientations unknown: the rotation / exit-point trade is a
    null space (docs/estimation.md finding 1) — reported before the experiment."""
    acc = expected_accuracy(ROBOT, THESIS_POSITIONS, 1e-4)
    assert acc.rank == acc.n_parameters - 4
    assert acc.max_exit_point_std == np.inf
    known = expected_accuracy(ROBOT, THESIS_POSITIONS, 1e-4, known_orientations=True)
    assert known.rank == known.n_parameters
    assert 1e-4 < known.max_exit_point_std < 1e-2


def test_designed_poses_are_feasible_and_better_than_random_tilts(design):
    assert design.poses.shape == (20, 6)
    assert design.feasible_candidates <= design.candidates
    assert np.all(np.isfinite(design.accuracy.std))
    rng = np.random.default_rng(0)
    tilted = np.c_[THESIS_POSITIONS[:20], rng.uniform(-0.15, 0.15, (20, 3))]
    base = expected_accuracy(ROBOT, tilted, 1e-4)
    assert design.accuracy.max_exit_point_std < 0.5 * base.max_exit_point_std
    # the greedy criterion grows with every pose once finite
    h = design.history[np.isfinite(design.history)]
    assert np.all(np.diff(h) > 0)
    # noise scales the std linearly
    acc2 = expected_accuracy(ROBOT, design.poses, 2e-4)
    np.testing.assert_allclose(acc2.std, 2 * design.accuracy.std, rtol=1e-9)


def test_expected_accuracy_matches_a_monte_carlo_of_the_calibration(design):
    """30 seeded calibrations with 0.1 mm encoder noise: the spread of every free exit-point
    coordinate matches the expected std (median ratio within 15 %; per coordinate the
    30-run spread itself scatters by ≈ 13 %)."""
    spread = monte_carlo_accuracy(ROBOT, design.poses, 1e-4, runs=30, seed=0)
    free = design.accuracy.exit_point_std > 0
    ratio = spread[free] / design.accuracy.exit_point_std[free]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.15)
    assert ratio.min() > 0.6
    assert ratio.max() < 1.5


def test_target_accuracy_with_known_orientations():
    d = design_poses(
        ROBOT, target_std=2e-3, encoder_noise=1e-4, known_orientations=True, grid=4, tilt=0.5
    )
    assert d.target_reached
    assert d.accuracy.max_exit_point_std <= 2e-3
    assert d.accuracy.n_poses >= 6  # counting rule with 3 unknowns per pose


def test_reduced_information_equals_the_full_jacobian_schur_complement():
    X = np.c_[THESIS_POSITIONS[:3], [[0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]]]
    Jt, Jx, _ = pose_blocks(ROBOT, X)
    info = reduced_information(Jt, Jx)
    for j in range(3):
        J = np.c_[Jt[j], Jx[j]]
        F = J.T @ J
        p = Jt.shape[2]
        schur = F[:p, :p] - F[:p, p:] @ np.linalg.pinv(F[p:, p:]) @ F[p:, :p]
        np.testing.assert_allclose(info[j], schur, atol=1e-8 * np.abs(schur).max())


def test_plot_and_invalid_inputs(design):
    png = design_png(ROBOT, design)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InvalidInputError) as err:
        design_poses(ROBOT, 5)  # fewer than the 13 poses of the counting rule
    assert err.value.field == "n_poses"
    with pytest.raises(InvalidInputError) as err:
        expected_accuracy(ROBOT, THESIS_POSITIONS, 0.0)
    assert err.value.field == "encoder_noise"
    with pytest.raises(InvalidInputError) as err:
        design_poses(ROBOT, 20, criterion="A")
    assert err.value.field == "criterion"


def test_design_size_and_point_mass_guards():
    from models.definition import robot_from_dict

    with pytest.raises(InvalidInputError) as err:
        design_poses(ROBOT, 200, grid=8, tilt=(0.1, 0.2, 0.3, 0.4, 0.5))
    assert err.value.field in ("grid", "n_poses")
    corners = [
        [0, 0, 3],
        [4, 0, 3],
        [4, 3, 3],
        [0, 3, 3],
        [2, 0, 3.5],
        [2, 3, 3.5],
        [0, 1.5, 2.5],
        [4, 1.5, 2.5],
    ]
    pm = robot_from_dict(point_mass_definition(corners, "pm"))
    with pytest.raises(InvalidInputError) as err:
        expected_accuracy(pm, THESIS_POSITIONS[:10] * 0.3 + [2, 1.5, 1.2], 1e-4)
    assert err.value.field == "known_orientations"
    d = design_poses(pm, 10, known_orientations=True, grid=4)
    assert d.poses.shape == (10, 6)
    assert np.all(d.poses[:, 3:] == 0.0)


def test_a_pose_on_an_exit_point_is_an_input_error():
    """A platform anchor on an exit point (zero-length cable) makes J non-finite: a field-named
    input error, never a hanging SVD."""
    P = np.c_[THESIS_POSITIONS, np.zeros((30, 3))]
    P[3, :3] = np.asarray(ROBOT.exit_points[0]) - np.asarray(ROBOT.anchor_points[0])
    with pytest.raises(InvalidInputError) as err:
        expected_accuracy(ROBOT, P, 1e-4)
    assert err.value.field == "poses"
