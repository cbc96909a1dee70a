"""Simulator of the thesis' self-calibration experiment (§3.3.5, Tab. 3.4–3.8, Fig. 3.2–3.7).

Setup (transcribed from the thesis): ROMP with the CAD exit points A of Tab. 3.4 (the truth)
and the approximate A_0 of Tab. 3.4 (the guess, with the fixed coordinates set to their true
values since they define the frame, Fig. 3.2); the 30 platform positions of Tab. 3.6 with zero
orientation; pose guesses = truth + uniform position errors of up to 200 mm (seeded; orientation
guesses zero); l_0 guesses 4 m; tensions from the static equilibrium with W_II at the true poses
for a 1000 kg platform (closed-form distribution about the mid tension (t_min + t_max)/2);
Δl_ij = l_ij − l_i1 from the chosen data model (M1, M2, or M3 with the elastic elongation).

Errors (Eq. 3.21): D_A = A − A*, D_l = l_0 − l_0*, D_X = X − X*.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from models.kinematics import cable_lengths, wrench_matrix
from models.presets import preset
from models.robot import Robot
from models.statics import gravity_wrench
from solvers.estimation.calibration import (
    DEFAULT_FIXED,
    CalibrationData,
    CalibrationModel,
    CalibrationResult,
    calibrate,
    check_calibration_model,
    geometric_model,
    parse_fixed,
)

Array = npt.NDArray[np.float64]

#: Tab. 3.4, CAD exit points A (m), rows A_1..A_8.
THESIS_EXIT_POINTS = np.array(
    [
        [1.659, -2.850, 3.221],
        [1.350, -3.159, 3.221],
        [-1.350, -3.159, 3.221],
        [-1.659, -2.850, 3.221],
        [-1.659, 2.850, 3.221],
        [-1.350, 3.159, 3.221],
        [1.350, 3.159, 3.221],
        [1.659, 2.850, 3.221],
    ]
)

#: Tab. 3.4, approximate exit points A_0 (m) used as the starting point.
THESIS_EXIT_POINTS_GUESS = np.array(
    [
        [1.8, -2.7, 3.1],
        [1.3, -3.0, 3.1],
        [-1.3, -3.0, 3.1],
        [-1.8, -2.7, 3.1],
        [-1.8, 2.7, 3.1],
        [-1.3, 3.0, 3.1],
        [1.3, 3.0, 3.1],
        [1.8, 2.7, 3.1],
    ]
)

#: Tab. 3.6, the 30 platform positions (m); orientations are zero.
THESIS_POSITIONS = np.array(
    [
        [0.500, 0.500, 0.500],
        [-0.166, 1.513, 1.761],
        [0.441, -1.607, 1.960],
        [-1.000, -0.316, 0.884],
        [-0.395, 1.832, 1.445],
        [-0.706, 0.133, 1.950],
        [-0.815, 0.768, 1.446],
        [-0.627, -0.738, 0.790],
        [-0.309, 0.746, 1.665],
        [-0.206, 1.339, 1.895],
        [0.078, -1.927, 1.627],
        [-0.162, 1.001, 2.400],
        [0.370, 1.955, 1.756],
        [-0.591, 0.993, 2.326],
        [0.756, -0.878, 0.947],
        [-0.945, 1.157, 0.951],
        [0.341, -1.587, 2.153],
        [-0.165, -0.208, 1.416],
        [0.117, 1.634, 0.998],
        [-0.719, -0.826, 2.370],
        [-0.604, -0.849, 1.326],
        [0.601, -1.480, 2.051],
        [0.937, -1.923, 2.007],
        [-0.373, 0.715, 2.290],
        [0.385, -1.153, 1.823],
        [0.753, -0.938, 2.052],
        [0.789, -0.034, 1.328],
        [-0.830, -1.787, 1.186],
        [-0.922, 0.296, 2.313],
        [-0.660, -1.413, 1.471],
    ]
)

THESIS_MASS = 1000.0  # [kg], the M3 case of §3.3.5
THESIS_LENGTH_GUESS = 4.0  # [m]
THESIS_POSE_ERROR = 0.2  # [m], largest position error of the pose guesses


@dataclass(frozen=True, eq=False)
class SimulatedCalibration:
    """Generated experiment: the true robot, true values and the solver's data."""

    robot: Robot
    data_model: CalibrationModel
    true_exit_points: Array  # (m, 3)
    true_initial_lengths: Array  # (m,) l_i1 of the data model [m]
    true_poses: Array  # (n, 6)
    lengths: Array  # (n, m) data-model lengths (what the encoders would see + l_0) [m]
    tensions: Array  # (n, m) [N]
    elongations: Array  # (n, m) elastic elongation (M3), else zeros [m]
    data: CalibrationData


@dataclass(frozen=True, eq=False)
class CalibrationReport:
    """One experiment: data model, solve model, the result and the errors of Eq. 3.21.

    D_A (m, 3), D_l (m,), D_X (n, 6) [m, rad]; max_D_A, max_D_l, max_D_X_position [m] (abs);
    initial_D_A, initial_D_X (the errors of the guesses, Fig. 3.2).
    """

    data_model: CalibrationModel
    solve_model: CalibrationModel
    result: CalibrationResult
    simulation: SimulatedCalibration
    D_A: Array
    D_l: Array
    D_X: Array
    initial_D_A: Array
    initial_D_X: Array
    max_D_A: float
    max_D_l: float
    max_D_X_position: float


@lru_cache(maxsize=8)
def thesis_robot(dead_length: float = 0.0) -> Robot:
    """ROMP with the Tab. 3.4 exit points (equal to the preset's) and the given dead length
    (cached, so the CasADi functions built for it are reused)."""
    base = preset("romp")
    return replace(
        base,
        exit_points=_frozen(THESIS_EXIT_POINTS),
        dead_lengths=_frozen(np.full(base.m, float(dead_length))),
    )


def _frozen(a: npt.ArrayLike) -> Array:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


def equilibrium_tensions(robot: Robot, poses: Array, mass: float) -> Array:
    """Tensions (n, m) balancing gravity of ``mass`` (CoM at P) with W_II: the closed-form
    distribution t = t_c − W⁺ (W t_c + w_g) about t_c = (t_min + t_max) / 2."""
    W = wrench_matrix(robot, poses, "II")
    w = gravity_wrench(robot, poses, mass, np.zeros(3))
    t_c = 0.5 * (robot.t_min + robot.t_max)
    rhs = np.einsum("nij,j->ni", W, t_c) + w
    return t_c - np.einsum("nij,nj->ni", np.linalg.pinv(W), rhs)


def simulate_calibration_data(
    data_model: CalibrationModel = "M1",
    *,
    seed: int = 0,
    robot: Robot | None = None,
    mass: float = THESIS_MASS,
    pose_error: float = THESIS_POSE_ERROR,
    encoder_noise: float = 0.0,
    tension_noise: float = 0.0,
    fixed: tuple[str, ...] = DEFAULT_FIXED,
    positions: npt.ArrayLike | None = None,
) -> SimulatedCalibration:
    """Generate the thesis experiment's data from ``data_model`` (M1, M2, M3).

    encoder_noise [m] and tension_noise [N]: i.i.d. Gaussian std added to Δl and t (seeded).
    """
    data_model = check_calibration_model(data_model, "data_model")
    rob = thesis_robot() if robot is None else robot
    rng = np.random.default_rng(seed)
    P = THESIS_POSITIONS if positions is None else np.asarray(positions, dtype=float)
    n = P.shape[0]
    X = np.c_[P, np.zeros((n, 3))]
    t = equilibrium_tensions(rob, X, mass)
    lengths = cable_lengths(rob, X, geometric_model(data_model))
    elong = np.zeros_like(lengths)
    if data_model == "M3":
        elong = (lengths + rob.dead_lengths) * (t - rob.pretension) / rob.stiffness_coefficients
        lengths = lengths - elong
    dl = lengths - lengths[0]
    if encoder_noise > 0:
        dl = dl + rng.normal(0.0, encoder_noise, dl.shape)
        dl[0] = 0.0
    t_meas = t + (rng.normal(0.0, tension_noise, t.shape) if tension_noise > 0 else 0.0)
    guess_X = X.copy()
    guess_X[:, :3] += rng.uniform(-pose_error, pose_error, (n, 3))
    A_guess = THESIS_EXIT_POINTS_GUESS.copy()
    idx = list(parse_fixed(fixed, rob.m))
    A_guess.ravel()[idx] = np.asarray(rob.exit_points).ravel()[idx]
    data = CalibrationData(
        delta_lengths=dl,
        pose_guesses=guess_X,
        initial_lengths_guess=np.full(rob.m, THESIS_LENGTH_GUESS),
        exit_points_guess=A_guess,
        tensions=t_meas,
    )
    return SimulatedCalibration(
        robot=rob,
        data_model=data_model,
        true_exit_points=np.asarray(rob.exit_points).copy(),
        true_initial_lengths=lengths[0].copy(),
        true_poses=X,
        lengths=lengths,
        tensions=t,
        elongations=elong,
        data=data,
    )


def simulate_calibration_experiment(
    data_model: CalibrationModel = "M1",
    solve_model: CalibrationModel = "M1",
    seed: int = 0,
    *,
    fixed: tuple[str, ...] = DEFAULT_FIXED,
    multistart: int = 1,
    encoder_noise: float = 0.0,
    tension_noise: float = 0.0,
    mass: float = THESIS_MASS,
    dead_length: float = 0.0,
    equilibrium: bool = False,
    known_orientations: bool = False,
    progress: Callable[[float], None] | None = None,
) -> CalibrationReport:
    """Generate data with ``data_model``, self-calibrate with ``solve_model`` (told the
    simulated ``encoder_noise``): Eq. 3.21 errors (``progress``: as :func:`calibrate`'s)."""
    rob = thesis_robot(float(dead_length))
    sim = simulate_calibration_data(
        data_model,
        seed=seed,
        robot=rob,
        mass=mass,
        encoder_noise=encoder_noise,
        tension_noise=tension_noise,
        fixed=fixed,
    )
    res = calibrate(
        rob,
        sim.data,
        solve_model,
        fixed=fixed,
        multistart=multistart,
        equilibrium=equilibrium,
        known_orientations=known_orientations,
        seed=seed,
        progress=progress,
        encoder_noise=encoder_noise,
    )
    D_A = sim.true_exit_points - res.exit_points
    D_l = sim.true_initial_lengths - res.initial_lengths
    D_X = sim.true_poses - res.poses
    assert sim.data.exit_points_guess is not None
    return CalibrationReport(
        data_model=data_model,
        solve_model=solve_model,
        result=res,
        simulation=sim,
        D_A=D_A,
        D_l=D_l,
        D_X=D_X,
        initial_D_A=sim.true_exit_points - sim.data.exit_points_guess,
        initial_D_X=sim.true_poses - sim.data.pose_guesses,
        max_D_A=float(np.abs(D_A).max()),
        max_D_l=float(np.abs(D_l).max()),
        max_D_X_position=float(np.abs(D_X[:, :3]).max()),
    )


__all__ = [
    "THESIS_EXIT_POINTS",
    "THESIS_EXIT_POINTS_GUESS",
    "THESIS_LENGTH_GUESS",
    "THESIS_MASS",
    "THESIS_POSE_ERROR",
    "THESIS_POSITIONS",
    "CalibrationReport",
    "SimulatedCalibration",
    "equilibrium_tensions",
    "simulate_calibration_data",
    "simulate_calibration_experiment",
    "thesis_robot",
]
