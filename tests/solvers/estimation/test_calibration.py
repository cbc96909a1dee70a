"""Self-calibration (thesis §3.3, Eq. 3.1–3.20, Tab. 3.4–3.8) on the simulated thesis setup."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

from models.errors import InvalidInputError
from models.kinematics import cable_lengths
from solvers.estimation import (
    THESIS_TABLE_FIXED,
    THESIS_TEXT_FIXED,
    CalibrationData,
    CalibrationStatus,
    calibrate,
    ipopt_available,
    minimum_poses,
    simulate_calibration_data,
    simulate_calibration_experiment,
    thesis_robot,
)
from solvers.estimation.calibration import parse_fixed

# Thesis (Fig. 3.4–3.7, Tab. 3.7): M1/M1 |D_A| ≈ 45 mm, M2/M2 14 mm, |D_l| < 1e-7 mm.
SAME_MODEL_DA = {"M1": 0.10, "M2": 0.014, "M3": 0.014}


def test_pose_count_condition():
    """n ≥ (4m − 6)/(m − 6): 13 poses for m = 8 (Eq. 3.14)."""
    assert minimum_poses(8) == 13
    assert minimum_poses(12) == 7
    with pytest.raises(InvalidInputError):
        minimum_poses(6)
    sim = simulate_calibration_data("M1")
    d = sim.data
    short = replace(
        d,
        delta_lengths=d.delta_lengths[:12],
        pose_guesses=d.pose_guesses[:12],
        tensions=d.tensions[:12],
    )
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, short, "M1")
    assert err.value.field == "data.delta_lengths"
    assert "13" in err.value.message
    ok = replace(
        d,
        delta_lengths=d.delta_lengths[:13],
        pose_guesses=d.pose_guesses[:13],
        tensions=d.tensions[:13],
    )
    assert calibrate(sim.robot, ok, "M1", known_orientations=True).residual_max < 1e-9


@pytest.mark.parametrize("model", ["M1", "M2", "M3"])
def test_same_model_converges_like_the_thesis(model):
    """Data and solver from the same model: residual at solver precision, l_0 exact, A within
    the thesis' accuracy; the identifiability report shows why A is not exact: constant
    (zero) orientation in all 30 poses leaves a null space (Fig. 3.4–3.7)."""
    rep = simulate_calibration_experiment(model, model, seed=0)
    res = rep.result
    assert res.status is CalibrationStatus.CONVERGED
    assert res.residual_max < 1e-12
    assert rep.max_D_l < 1e-10  # thesis: < 1e-7 mm
    assert rep.max_D_A < SAME_MODEL_DA[model]
    assert rep.max_D_A < 0.5 * np.abs(rep.initial_D_A).max()  # improved on the guess
    idf = res.identifiability
    p = len(idf.parameter_names)
    assert p == 4 * 8 + 6 * 30 - 6
    assert idf.rank < p  # degenerate: a family of exact solutions
    assert idf.null_directions.shape == (p, p - idf.rank)
    assert len(idf.poorly_determined) > 0
    assert res.solve_time < 5.0


@pytest.mark.parametrize("model", ["M1", "M2", "M3"])
def test_known_orientations_recover_the_truth(model):
    """Holding the (level) orientations known removes the null space: A, l_0, X exact."""
    rep = simulate_calibration_experiment(model, model, seed=1, known_orientations=True)
    assert rep.result.status is CalibrationStatus.CONVERGED
    assert rep.max_D_A < 1e-9
    assert rep.max_D_l < 1e-9
    assert rep.max_D_X_position < 1e-9
    idf = rep.result.identifiability
    assert idf.rank == len(idf.parameter_names)
    assert idf.poorly_determined == ()


@pytest.mark.parametrize(("data_model", "solve_model"), [("M2", "M1"), ("M3", "M1"), ("M3", "M2")])
def test_cross_model_cases_degrade(data_model, solve_model):
    """Thesis Tab. 3.7–3.8: a simpler solver model stalls with a 1e-6–1e-5 m² residual and
    large exit-point errors (up to ~900 mm for M2 data with M1)."""
    rep = simulate_calibration_experiment(data_model, solve_model, seed=0)
    same = simulate_calibration_experiment(data_model, data_model, seed=0)
    res = rep.result
    assert res.status is not CalibrationStatus.CONVERGED
    assert 1e-7 < res.cost < 1e-3
    assert rep.max_D_A > 0.1
    assert rep.max_D_A > 10 * same.max_D_A
    assert rep.max_D_l > 1e-3


def test_gauge_of_the_text_fixed_set():
    """{A2x, A2y, A2z, A3x, A3z, A4z} (§3.3.2 text) leaves the yaw about A2 free to first order
    for ROMP (A2→A3 along x): one near-zero singular value even with known orientations;
    Tab. 3.5's {…, A3y, …} does not."""
    text = simulate_calibration_experiment(
        "M1", "M1", fixed=THESIS_TEXT_FIXED, known_orientations=True
    )
    table = simulate_calibration_experiment(
        "M1", "M1", fixed=THESIS_TABLE_FIXED, known_orientations=True
    )
    p = len(text.result.identifiability.parameter_names)
    assert text.result.identifiability.rank == p - 1
    assert table.result.identifiability.rank == p
    assert text.result.identifiability.condition_number > 1e3 * (
        table.result.identifiability.condition_number
    )


def test_scipy_least_squares_cross_check():
    """scipy least_squares on a numpy residual (models.kinematics) finds the same solution."""
    sim = simulate_calibration_data("M2", seed=2)
    rob, d = sim.robot, sim.data
    casadi_res = calibrate(rob, d, "M2", known_orientations=True)
    fixed = list(parse_fixed(THESIS_TABLE_FIXED, rob.m))
    free = [k for k in range(3 * rob.m) if k not in fixed]
    a0 = d.exit_points_guess.ravel()
    orient = d.pose_guesses[:, 3:]

    def residual(x):
        a = a0.copy()
        a[free] = x[: len(free)]
        l0 = x[len(free) : len(free) + rob.m]
        P = x[len(free) + rob.m :].reshape(-1, 3)
        r = replace(rob, exit_points=a.reshape(rob.m, 3))
        return (cable_lengths(r, np.c_[P, orient], "II") - (l0 + d.delta_lengths)).ravel()

    x0 = np.concatenate([a0[free], d.initial_lengths_guess, d.pose_guesses[:, :3].ravel()])
    sp = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    a_sp = a0.copy()
    a_sp[free] = sp.x[: len(free)]
    assert np.abs(a_sp.reshape(rob.m, 3) - casadi_res.exit_points).max() < 1e-7
    assert np.abs(sp.x[len(free) : len(free) + rob.m] - casadi_res.initial_lengths).max() < 1e-7
    assert np.abs(casadi_res.exit_points - sim.true_exit_points).max() < 1e-9


def test_encoder_noise_and_reported_uncertainty():
    """With 0.05 mm encoder noise the errors are of the size the identifiability report
    predicts (std per unit noise × noise)."""
    noise = 5e-5
    rep = simulate_calibration_experiment(
        "M2", "M2", seed=4, encoder_noise=noise, known_orientations=True
    )
    res = rep.result
    assert res.status is CalibrationStatus.CONVERGED  # residual at the noise floor
    assert res.residual_rms < 3 * noise
    std = res.identifiability.std_per_unit_noise * noise
    names = res.identifiability.parameter_names
    free = [k for k, nm in enumerate(names) if nm.startswith("A")]
    da = np.array(
        [rep.D_A.ravel()[3 * (int(names[k][1:-1]) - 1) + "xyz".index(names[k][-1])] for k in free]
    )
    ratio = np.abs(da) / std[free]
    assert np.mean(ratio < 3.0) > 0.8
    assert rep.max_D_A < 0.02


def test_equilibrium_equations_estimate_mass():
    """Optional static equilibrium rows with force sensors: mass (1000 kg) and CoM recovered."""
    rep = simulate_calibration_experiment(
        "M3", "M3", seed=0, known_orientations=True, equilibrium=True
    )
    res = rep.result
    assert res.status is CalibrationStatus.CONVERGED
    assert res.mass == pytest.approx(1000.0, rel=1e-9)
    assert np.abs(res.com).max() < 1e-9
    assert rep.max_D_A < 1e-9


def test_multistart_and_input_errors():
    sim = simulate_calibration_data("M1", seed=0)
    res = calibrate(sim.robot, sim.data, "M1", multistart=3, known_orientations=True)
    assert len(res.restarts) == 3
    assert res.cost == pytest.approx(min(res.restarts))
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, replace(sim.data, tensions=None), "M3")
    assert err.value.field == "data.tensions"
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, sim.data, "M4")
    assert err.value.field == "model"
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, sim.data, "M1", fixed=("A9x",))
    assert err.value.field == "fixed"
    bad = CalibrationData(
        delta_lengths=np.zeros((30, 7)),
        pose_guesses=np.zeros((30, 6)),
        initial_lengths_guess=np.full(8, 4.0),
    )
    with pytest.raises(InvalidInputError) as err:
        calibrate(thesis_robot(), bad)
    assert err.value.field == "data.delta_lengths"


@pytest.mark.skipif(not ipopt_available(), reason="CasADi built without IPOPT")
def test_ipopt_bounded_calibration():
    """solver='ipopt': bounded NLP (A within ±0.5 m of the guess, l_0 > 0) reaches the LM
    solution on the well-posed case; tight bounds are respected (the solution sits on them)."""
    sim = simulate_calibration_data("M2")
    res = calibrate(sim.robot, sim.data, "M2", known_orientations=True, solver="ipopt")
    assert res.status is CalibrationStatus.CONVERGED
    assert np.abs(res.exit_points - sim.true_exit_points).max() < 1e-7
    assert np.abs(res.initial_lengths - sim.true_initial_lengths).max() < 1e-7
    guess = np.asarray(sim.data.exit_points_guess)
    assert np.abs(res.exit_points - guess).max() <= 0.5 + 1e-9
    bound = 0.2 * np.abs(sim.true_exit_points - guess).max()
    tight = calibrate(
        sim.robot, sim.data, "M2", known_orientations=True, solver="ipopt", exit_point_bound=bound
    )
    assert np.abs(tight.exit_points - guess).max() <= bound + 1e-7
    assert np.abs(tight.exit_points - guess).max() >= bound - 1e-6  # active
    assert np.all(tight.initial_lengths > 0)
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, sim.data, "M2", solver="newton")
    assert err.value.field == "solver"


@pytest.mark.parametrize("noise", [1e-6, 1e-5, 2.5e-4])
def test_noise_floor_verdict(noise):
    """A calibration told its encoder noise converges at the noise floor (the residual std it
    implies matches the noise), and the errors are of the size the noise explains; told a noise
    ten times too low, the same data end 'stationary' (the residual is not explained)."""
    rep = simulate_calibration_experiment(
        "M1", "M1", seed=3, encoder_noise=noise, known_orientations=True
    )
    res = rep.result
    assert res.status is CalibrationStatus.CONVERGED
    assert res.encoder_noise == noise
    assert res.degrees_of_freedom == 30 * 8 - res.identifiability.rank
    assert 0.7 * noise < res.residual_std <= res.noise_limit
    assert res.noise_limit < 1.3 * noise
    std = res.identifiability.std_per_unit_noise * noise
    assert rep.max_D_A < 6 * float(std[: res.identifiability.rank].max())
    low = calibrate(
        rep.simulation.robot,
        rep.simulation.data,
        "M1",
        known_orientations=True,
        encoder_noise=noise / 10,
    )
    assert low.status is CalibrationStatus.STATIONARY
    assert low.residual_std > low.noise_limit


def test_noise_scaled_stopping_rule_and_input():
    """The noise-scaled rule stops LM once the cost cannot drop by 1e-9 σ² ν any more: fewer
    iterations than the absolute rules alone, the same solution to far below the noise."""
    sim = simulate_calibration_data("M1", seed=3, encoder_noise=1e-5)
    told = calibrate(sim.robot, sim.data, "M1", known_orientations=True, encoder_noise=1e-5)
    blind = calibrate(
        sim.robot, sim.data, "M1", known_orientations=True, encoder_noise=1e-5, noise_ftol=0.0
    )
    assert told.iterations < blind.iterations
    assert np.abs(told.exit_points - blind.exit_points).max() < 1e-3 * 1e-5
    with pytest.raises(InvalidInputError) as err:
        calibrate(sim.robot, sim.data, "M1", encoder_noise=-1.0)
    assert err.value.field == "encoder_noise"
