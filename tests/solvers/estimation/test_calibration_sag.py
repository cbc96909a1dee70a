"""Self-calibration with sagging cables (solvers/estimation/calibration_sag.py): encoder data
simulated with the catenary statics (unstrained paid-out lengths at barycenter tensions) are
fitted exactly by the catenary measurement model and not by the straight one."""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError
from models.presets import sagging_definition, sagging_preset
from solvers.estimation import calibrate, expected_accuracy
from solvers.estimation.calibration_sag import sag_lengths, straight_lengths
from solvers.estimation.sag_sim import compare_calibrations, simulate_sag_calibration
from solvers.tension.sag import sag_lengths as statics_lengths

CAMERA4 = sagging_preset("camera4")
ROMP = sagging_preset("romp")
CAMERA4_GAUGE = ("A2x", "A2y", "A2z", "A3x", "A3z", "A4z")  # A2 → A3 runs along y
ROMP_GAUGE = ("A2x", "A2y", "A2z", "A3y", "A3z", "A4z")


def _positions(n: int, lo: list[float], hi: list[float], seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(lo, hi, (n, 3)), np.zeros((n, 3))]


CAMERA4_POSES = _positions(30, [-45, -28, 5], [45, 28, 35])
ROMP_POSES = _positions(30, [-0.6, -0.6, 0.4], [0.6, 0.6, 1.6])


def test_measurement_model_is_the_statics_paid_out_length():
    """l* + dead length = the sagging statics' unstrained lengths (solvers.tension.sag)."""
    for robot, X, model in ((CAMERA4, CAMERA4_POSES[:4], "M1"), (ROMP, ROMP_POSES[:4], "M3")):
        ref = statics_lengths(robot, X, model="I" if model == "M1" else "II")
        L = sag_lengths(robot, robot.exit_points, X, ref.exit_tensions, model)
        np.testing.assert_allclose(L + robot.dead_lengths, ref.unstrained_lengths, atol=1e-9)


def test_vanishing_linear_mass_is_the_straight_model():
    """Linear mass 1e-13 kg/m: l* equals M1's chord / (1 + τ/E S) and M3's to O((τ/E S)²)."""
    light = robot_from_dict(sagging_definition("romp", 1e-13))
    t = np.full((4, light.m), 900.0)
    L = sag_lengths(light, light.exit_points, ROMP_POSES[:4], t, "M3")
    M3 = straight_lengths(light, light.exit_points, ROMP_POSES[:4], t, "M3")
    eps, eps0 = (
        900.0 / light.stiffness_coefficients,
        light.pretension / light.stiffness_coefficients,
    )
    # M3 takes the stretch from the pretension, linearised; the catenary S / (1 + ε) from zero
    S = M3 + light.dead_lengths
    diff = L - M3
    assert np.abs(diff + S * eps0).max() < 1.5 * float((S * (eps**2 + eps0**2)).max())
    assert np.abs(diff + S * eps0).max() > 0.3 * float((S * (eps**2 - eps * eps0)).min())


def test_camera4_catenary_calibration_exact_straight_biased():
    """camera4 (point mass, known orientations), noise-free sag data: the catenary model
    recovers the exit points, l_0 and the positions to 1e-8 m and converges; the straight
    model cannot fit them (stationary, residual tens of mm)."""
    res = compare_calibrations(
        CAMERA4, CAMERA4_POSES, "M1", CAMERA4_GAUGE, known_orientations=True, seed=1
    )
    cat, st = res["catenary"], res["straight"]
    assert cat.status == "converged"
    assert cat.max_exit_point_error < 1e-8
    assert cat.max_initial_length_error < 1e-8
    assert cat.max_position_error < 1e-8
    assert st.status == "stationary"
    assert st.residual_std > 1e-2
    assert st.max_exit_point_error > 1.0


def test_romp_catenary_calibration_exact_straight_biased():
    """ROMP (steel), noise-free: M3 with straight cables leaves ≈ 5 mm on the exit points
    (residual ≈ 15 µm); the catenary model is exact."""
    res = compare_calibrations(ROMP, ROMP_POSES, "M3", ROMP_GAUGE, known_orientations=True)
    cat, st = res["catenary"], res["straight"]
    assert cat.status == "converged"
    assert cat.max_exit_point_error < 1e-9
    assert 1e-3 < st.max_exit_point_error < 2e-2
    assert st.residual_std > 5e-6


def test_noise_verdict_and_field_errors():
    """With encoder noise the residual std matches it (converged); missing tensions and the
    equilibrium rows are refused naming the field; the expected accuracy answers."""
    sim = simulate_sag_calibration(ROMP, ROMP_POSES, "M3", fixed=ROMP_GAUGE, encoder_noise=1e-5)
    r = calibrate(ROMP, sim.data, "M3", ROMP_GAUGE, known_orientations=True, encoder_noise=1e-5)
    assert r.status.value == "converged"
    assert r.residual_std == pytest.approx(1e-5, rel=0.3)
    err = np.abs(r.exit_points - sim.true_exit_points).ravel()
    std = r.identifiability.std_per_unit_noise[: err.size - len(ROMP_GAUGE)] * 1e-5
    assert err.max() < 5 * std.max()
    from dataclasses import replace

    with pytest.raises(InvalidInputError) as ex:
        calibrate(ROMP, replace(sim.data, tensions=None), "M3", ROMP_GAUGE)
    assert ex.value.field == "data.tensions"
    with pytest.raises(InvalidInputError) as ex:
        calibrate(ROMP, sim.data, "M3", ROMP_GAUGE, equilibrium=True)
    assert ex.value.field == "equilibrium"
    acc = expected_accuracy(ROMP, ROMP_POSES, 1e-4, known_orientations=True)
    assert np.all(np.isfinite(acc.exit_point_std))


@pytest.mark.parametrize("known", [True, False])
def test_grouped_jacobian_matches_column_differences(known):
    """The grouped central differences of SagProblem equal plain per-column central
    differences of the residual (ROMP model II, 8 poses; tilted when orientations are
    estimated) to 1e-6 of ‖J‖."""
    from solvers.estimation.calibration import _Layout, parse_fixed
    from solvers.estimation.calibration_sag import SagProblem

    X = ROMP_POSES[:8].copy()
    if not known:
        X[:, 3:] = np.random.default_rng(4).uniform(-0.1, 0.1, (8, 3))
    sim = simulate_sag_calibration(ROMP, X, "M3", fixed=ROMP_GAUGE)
    fixed = parse_fixed(ROMP_GAUGE, ROMP.m)
    free = tuple(k for k in range(3 * ROMP.m) if k not in fixed)
    lay = _Layout(ROMP.m, 8, fixed, free, False, known)
    a = sim.data.exit_points_guess.ravel()
    prob = SagProblem(
        ROMP,
        lay,
        a,
        sim.data.pose_guesses,
        sim.data.tensions,
        "M3",
        "exit",
        sim.data.delta_lengths.ravel(),
    )
    pd = lay.pose_dofs
    x = np.concatenate(
        [a[list(free)], sim.data.initial_lengths_guess, sim.data.pose_guesses[:, :pd].ravel()]
    )
    J = prob.jacobian(x)
    fd = np.empty_like(J)
    for k in range(x.size):
        h = 1e-6 if k < lay.n_a + ROMP.m or (k - lay.n_a - ROMP.m) % pd < 3 else 1e-7
        xp, xn = x.copy(), x.copy()
        xp[k] += h
        xn[k] -= h
        fd[:, k] = (prob.residual(xp) - prob.residual(xn)) / (2 * h)
    assert np.abs(J - fd).max() <= 1e-6 * np.abs(J).max()
