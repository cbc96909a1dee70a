"""Planar self-calibration against simulated data with known truth (planar4, planar5).

The truth is the preset's geometry; the data its exact in-plane lengths at poses spread over
the workspace (θ varied), the guesses perturbed (exit points ±5 cm in the plane, poses ±3 cm /
±0.05 rad, l_0 +10 cm). Noise-free: every in-plane exit point, l_0 and pose to 1e-9. Noisy
(σ = 0.1 mm): the errors over repeated draws match the expected accuracy (planar_expected_
accuracy, 25 %), and every report names what a planar robot cannot identify.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError
from models.presets import preset
from models.robot import Robot
from solvers.estimation.calibration import CalibrationData
from solvers.estimation.calibration_planar import (
    PLANAR_FIXED,
    calibrate_planar,
    planar_expected_accuracy,
    planar_minimum_poses,
    simulate_planar_data,
)
from tests.robots_testlib import planar5_definition


def _poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.zeros((n, 6))
    X[:, 0] = rng.uniform(-0.3, 0.3, n)
    X[:, 1] = rng.uniform(-0.2, 0.2, n)
    X[:, 5] = rng.uniform(-0.25, 0.25, n)
    return X


def _guesses(robot: Robot, X: np.ndarray, l1: np.ndarray, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    A = np.array(robot.exit_points, dtype=float)
    free = np.ones((robot.m, 2), bool)
    free[0, :], free[1, 1] = False, False  # PLANAR_FIXED keeps the truth there
    A[:, :2] += np.where(free, rng.uniform(-0.05, 0.05, (robot.m, 2)), 0.0)
    Xg = X.copy()
    Xg[:, [0, 1]] += rng.uniform(-0.03, 0.03, (len(X), 2))
    Xg[:, 5] += rng.uniform(-0.05, 0.05, len(X))
    return A, Xg, l1 + 0.1


@pytest.mark.parametrize("name", ["planar4", "planar5"])
def test_noise_free_recovers_the_truth(name: str) -> None:
    robot = preset(name) if name == "planar4" else robot_from_dict(planar5_definition())
    n = planar_minimum_poses(robot.m) + 4
    X = _poses(n, 0)
    dl, l1 = simulate_planar_data(robot, X)
    A, Xg, l0 = _guesses(robot, X, l1, 1)
    res = calibrate_planar(robot, CalibrationData(dl, Xg, l0, A))
    assert res.status.value == "converged", res
    np.testing.assert_allclose(res.exit_points, robot.exit_points, atol=1e-9)
    np.testing.assert_allclose(res.initial_lengths, l1, atol=1e-9)
    np.testing.assert_allclose(res.poses, X, atol=1e-9)
    assert "A1z" in res.not_identifiable
    assert "pose φx" in res.not_identifiable
    assert res.identifiability.rank == len(res.identifiability.parameter_names)


def test_noisy_errors_match_the_expected_accuracy() -> None:
    """σ = 1e-4 m, 60 draws: the RMS error of every free exit coordinate is within 25 % of
    the expected std (on average over the coordinates) and no error exceeds 5 std."""
    robot = preset("planar4")
    X = _poses(16, 2)
    sigma = 1e-4
    acc = planar_expected_accuracy(robot, X, sigma)
    assert acc.rank == acc.n_parameters
    assert "A3z" in acc.not_identifiable
    expected = np.array(
        [
            acc.exit_point_std[i][k]
            for i in range(robot.m)
            for k in (0, 1)
            if acc.exit_point_std[i][k]
        ]
    )
    errors = []
    for draw in range(60):
        dl, l1 = simulate_planar_data(robot, X, encoder_noise=sigma, seed=100 + draw)
        A, Xg, l0 = _guesses(robot, X, l1, draw)
        res = calibrate_planar(robot, CalibrationData(dl, Xg, l0, A), encoder_noise=sigma)
        assert res.status.value == "converged", res.status
        err = (res.exit_points - robot.exit_points)[:, :2].ravel()
        errors.append(err[np.abs(err) > 0])
    E = np.array(errors)
    rms = np.sqrt((E**2).mean(axis=0))
    assert np.mean(rms / expected) == pytest.approx(1.0, abs=0.25)
    assert (np.abs(E) < 5 * expected).all()


def test_too_few_poses_and_bad_gauge_are_named() -> None:
    robot = preset("planar4")
    X = _poses(5, 0)
    dl, l1 = simulate_planar_data(robot, X)
    with pytest.raises(InvalidInputError) as exc:
        calibrate_planar(robot, CalibrationData(dl, X, l1))
    assert exc.value.field == "data.delta_lengths"
    with pytest.raises(InvalidInputError) as exc:
        planar_expected_accuracy(robot, _poses(12, 0), fixed=("A1x", "A1y", "A1z"))
    assert exc.value.field == "fixed"
    assert PLANAR_FIXED == ("A1x", "A1y", "A2y")
