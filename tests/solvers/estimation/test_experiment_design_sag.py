"""Calibration design for sagging cables (solvers/estimation/experiment_design.py with a
catenary robot): the expected accuracy is the sandwich of the sag calibration's own Jacobian
at the sagging statics' tensions; it predicts the Monte-Carlo spread of ``calibrate_sag`` on
simulated data, and tends to the straight model's as the linear mass vanishes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError
from models.presets import preset, sagging_definition, sagging_preset
from models.robot import Robot
from solvers.estimation import experiment_design as ed
from solvers.estimation.calibration import _Layout, parse_fixed
from solvers.estimation.calibration_sag import SagProblem, design_tensions

CAMERA4 = sagging_preset("camera4")
ROMP = sagging_preset("romp")
CAMERA4_GAUGE = ("A2x", "A2y", "A2z", "A3x", "A3z", "A4z")  # A2 → A3 runs along y
ROMP_GAUGE = ("A2x", "A2y", "A2z", "A3y", "A3z", "A4z")

#: the predicted std and the Monte-Carlo spread agree within this factor (pooled RMS of the
#: normalised errors over the free exit-point coordinates and the draws)
MC_FACTOR = 2.0


def _positions(n: int, lo: list[float], hi: list[float], seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(lo, hi, (n, 3)), np.zeros((n, 3))]


CAMERA4_POSES = _positions(30, [-45, -28, 5], [45, 28, 35])
ROMP_POSES = _positions(12, [-0.6, -0.6, 0.4], [0.6, 0.6, 1.6])


def test_accuracy_is_the_sandwich_of_the_calibration_jacobian() -> None:
    """ROMP M3, orientations estimated (tilted poses): the covariance equals the one
    assembled here from SagProblem.jacobian over the whole layout (pinv, reference rows
    exact) at the barycenter exit tensions."""
    X = _positions(14, [-0.6, -0.6, 0.4], [0.6, 0.6, 1.6], seed=2)
    X[:, 3:] = np.random.default_rng(3).uniform(-0.1, 0.1, (14, 3))
    acc = ed.expected_accuracy(ROMP, X, 1e-5, model="M3", fixed=ROMP_GAUGE)
    t = design_tensions(ROMP, X, "M3")
    fixed = parse_fixed(ROMP_GAUGE, ROMP.m)
    free = tuple(k for k in range(3 * ROMP.m) if k not in fixed)
    lay = _Layout(ROMP.m, X.shape[0], fixed, free, False, False)
    a = ROMP.exit_points.ravel()
    prob = SagProblem(ROMP, lay, a, X, t, "M3", "exit", np.zeros(X.size // 6 * ROMP.m))
    x = np.concatenate([a[list(free)], np.zeros(ROMP.m), X.ravel()])
    J = prob.jacobian(x)
    Jp = np.linalg.pinv(J, rcond=1e-8)
    D = np.ones(J.shape[0])
    D[: ROMP.m] = 0.0
    cov = 1e-10 * (Jp * D) @ Jp.T
    assert acc.parameter_names == lay.names()
    assert np.all(np.isfinite(acc.std))
    np.testing.assert_allclose(acc.covariance, cov, rtol=1e-6, atol=1e-9 * np.abs(cov).max())


def test_vanishing_linear_mass_gives_the_straight_accuracy() -> None:
    """Linear mass 1e-13 kg/m: the catenary's sensitivities are the chord's (the elastic
    factor 1/(1 + τ/E S) ≈ 1 − 1e-4 aside), so the expected std equals the straight M1's
    (CasADi model) to 1 %."""
    light = robot_from_dict(sagging_definition("romp", 1e-13))
    straight = preset("romp")
    kw: dict[str, Any] = {"model": "M1", "fixed": ROMP_GAUGE, "known_orientations": True}
    sag = ed.expected_accuracy(light, ROMP_POSES, 1e-5, **kw)
    ref = ed.expected_accuracy(straight, ROMP_POSES, 1e-5, **kw)
    assert light.sags
    assert not straight.sags
    np.testing.assert_allclose(sag.std, ref.std, rtol=1e-2)


@pytest.mark.parametrize(
    ("robot", "poses", "gauge", "model", "noise", "runs"),
    [
        (ROMP, ROMP_POSES, ROMP_GAUGE, "M3", 1e-5, 4),
        (CAMERA4, CAMERA4_POSES, CAMERA4_GAUGE, "M1", 1e-4, 6),
    ],
    ids=["romp", "camera4"],
)
def test_predicted_std_matches_monte_carlo(
    robot: Robot, poses: np.ndarray, gauge: tuple[str, ...], model: Any, noise: float, runs: int
) -> None:
    """A few seeded draws of simulated sag data calibrated by calibrate_sag (ROMP 12 poses,
    camera4 30): the errors divided by the predicted std have an RMS within MC_FACTOR of 1
    (pooled over the free exit-point coordinates: 4 × 18 (ROMP) or 6 × 6 (camera4) values)."""
    acc = ed.expected_accuracy(
        robot, poses, noise, model=model, fixed=gauge, known_orientations=True
    )
    err = ed.monte_carlo_sag_errors(
        robot, poses, noise, runs=runs, model=model, fixed=gauge, known_orientations=True
    )
    free = acc.exit_point_std > 0
    assert np.all(np.isfinite(acc.exit_point_std))
    z = err[:, free] / acc.exit_point_std[free]
    rms = float(np.sqrt(np.mean(z**2)))
    assert 1 / MC_FACTOR < rms < MC_FACTOR, rms


def test_design_for_a_sagging_robot() -> None:
    """ROMP with given candidates: the design keeps the feasible ones, its accuracy is the
    expected accuracy of the chosen poses; a pose without a feasible sagging statics is 422 on
    poses, too many candidates on grid."""
    cand = _positions(14, [-0.6, -0.6, 0.4], [0.6, 0.6, 1.6], seed=5)
    kw: dict[str, Any] = {"model": "M3", "fixed": ROMP_GAUGE, "known_orientations": True}
    d = ed.design_poses(ROMP, 8, encoder_noise=1e-5, candidates=cand, **kw)
    assert d.poses.shape == (8, 6)
    assert d.feasible_candidates == 14
    ref = ed.expected_accuracy(ROMP, d.poses, 1e-5, **kw)
    np.testing.assert_allclose(d.accuracy.std, ref.std, rtol=1e-9)
    assert np.isfinite(d.history[-1])
    outside = ROMP_POSES.copy()
    outside[3, :3] = [0.0, 0.0, 40.0]  # far above the frame: no statics
    with pytest.raises(InvalidInputError) as ex:
        ed.expected_accuracy(ROMP, outside, 1e-5, **kw)
    assert ex.value.field == "poses"
    with pytest.raises(InvalidInputError) as ex:
        ed.design_poses(ROMP, 8, encoder_noise=1e-5, grid=8, **kw)
    assert ex.value.field == "grid"
