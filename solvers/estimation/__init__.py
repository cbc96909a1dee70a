"""Estimation and calibration with CasADi (thesis §2.5, §2.7, §3.3; design §6.4).

Public API (stable; the service calls these):

Payload (mass and CoM of platform + payload from tensions, Eq. 2.56–2.57; package
:mod:`solvers.estimation.payload`)::

    estimate_payload(robot, poses (N, 6) | (6,), tensions (N, m) | (m,), *, model="I",
                     accelerations=None, bounds=True, tension_std=None, min_mass=1e-3,
                     prior_com=None, twists=None, inertia_passes=0,
                     tension_noise="absolute" | "relative",
                     tension_at="exit" | "anchor") -> PayloadEstimate
        PayloadEstimate(mass, com (3,), std_mass, std_com (3,), covariance (4, 4),
                        observable (3,) bool, com_status, status: PayloadStatus, residual,
                        sigma, samples, residual_rms)
    estimate_payload_series(robot, poses, tensions, *, window=1, model="I",
                            accelerations=None, bounds=True, tension_std=None, min_mass=1e-3,
                            prior_com=None, twists=None, tension_noise="absolute",
                            tension_at="exit") -> PayloadSeries
    RecursivePayloadEstimator(robot, forgetting=0.99, model="I", *, bounds=True,
                              tension_std=None, min_mass=1e-3, prior_com=None,
                              tension_at="exit")
        .update(pose, tensions, acceleration=None, twist=None) -> PayloadEstimate;
        .estimate(), .reset()
    tensions_from_torques(robot, torques, cable_rates=None, *, friction=True) -> (..., m)

    min_mass: lower mass bound [kg] (with bounds); prior_com (3,) [m]: the CoM prior that the
    unobservable components keep (default the robot's platform.com). tension_at: where a
    robot with sagging cables (cable_model catenary) measures its tensions; each cable's
    catenary then gives its pull on the platform (:mod:`solvers.estimation.sag`).

Forward kinematics (NLLS on the loop closure, warm-started)::

    ForwardKinematics(robot, model="I", elastic=False).solve(lengths (m,), guess=None,
                      tensions=None) -> FKResult(pose, status: FKStatus, residual, residuals,
                      iterations)

Self-calibration (M1 / M2 / M3, Eq. 3.1–3.20)::

    calibrate(robot, data: CalibrationData, model="M1", fixed=DEFAULT_FIXED, multistart=1, *,
              equilibrium=False, known_orientations=False, seed=0, ..., solver="lm",
              exit_point_bound=0.5, ipopt_tol=1e-12) -> CalibrationResult
        solver: "lm" | "ipopt" (CALIBRATION_SOLVERS; bounded NLP, ipopt_available())
        CalibrationData(delta_lengths (n, m), pose_guesses (n, 6), initial_lengths_guess (m,),
                        exit_points_guess=None, tensions=None)
        CalibrationResult(exit_points, initial_lengths, poses, status: CalibrationStatus, cost,
                          residual_max, residual_rms, iterations, evaluations,
                          first_order_optimality, identifiability: IdentifiabilityReport, ...)
        a robot with sagging cables: the catenary measurement model
        (:func:`solvers.estimation.calibration_sag.calibrate_sag`, data.tensions required)
    minimum_poses(m, n_fixed=6) -> int            # Eq. 3.14: 13 for m = 8
    simulate_calibration_experiment(data_model, solve_model, seed=0, *, fixed, multistart,
                                    encoder_noise, tension_noise, mass, dead_length,
                                    equilibrium, known_orientations) -> CalibrationReport
        CalibrationReport(D_A (m, 3), D_l (m,), D_X (n, 6), max_D_A, max_D_l,
                          max_D_X_position, result, simulation, initial_D_A, initial_D_X)

Calibration experiment design (before the experiment, :mod:`experiment_design`)::

    expected_accuracy(robot, poses (n, 6), encoder_noise=1e-4, *, model="M1", fixed,
                      known_orientations=False, mass=None) -> ExpectedAccuracy
        std per parameter from the identification Jacobian (sandwich covariance; inf where a
        pose set cannot identify a parameter), max exit-point std, rank, D/E criteria.
    design_poses(robot, n_poses=None, *, encoder_noise, target_std=None, max_poses=60,
                 criterion="D" | "E", candidates=None, grid=5, tilt=0.5, ...) -> PoseDesign
        greedy D-/E-optimal poses inside the wrench-feasible workspace; design_png(robot, d).

Symbolic models: :mod:`solvers.estimation.casadi_models` (IGM I/II and W as CasADi
expressions, equal to :mod:`models.kinematics` to machine precision).
"""

from solvers.estimation.calibration import (
    CALIBRATION_MODELS,
    CALIBRATION_SOLVERS,
    DEFAULT_FIXED,
    THESIS_TABLE_FIXED,
    THESIS_TEXT_FIXED,
    CalibrationData,
    CalibrationResult,
    CalibrationStatus,
    IdentifiabilityReport,
    identifiability,
    ipopt_available,
    minimum_poses,
)
from solvers.estimation.calibration_sag import calibrate_any as calibrate
from solvers.estimation.calibration_sim import (
    CalibrationReport,
    SimulatedCalibration,
    simulate_calibration_data,
    simulate_calibration_experiment,
    thesis_robot,
)
from solvers.estimation.experiment_design import (
    ExpectedAccuracy,
    PoseDesign,
    design_png,
    design_poses,
    expected_accuracy,
)
from solvers.estimation.forward_kinematics import FKResult, FKStatus, ForwardKinematics
from solvers.estimation.payload import (
    Observability,
    PayloadEstimate,
    PayloadSeries,
    PayloadStatus,
    RecursivePayloadEstimator,
    estimate_payload,
    estimate_payload_series,
    tensions_from_torques,
)

__all__ = [
    "CALIBRATION_MODELS",
    "CALIBRATION_SOLVERS",
    "DEFAULT_FIXED",
    "THESIS_TABLE_FIXED",
    "THESIS_TEXT_FIXED",
    "CalibrationData",
    "CalibrationReport",
    "CalibrationResult",
    "CalibrationStatus",
    "ExpectedAccuracy",
    "FKResult",
    "FKStatus",
    "ForwardKinematics",
    "IdentifiabilityReport",
    "Observability",
    "PayloadEstimate",
    "PayloadSeries",
    "PayloadStatus",
    "PoseDesign",
    "RecursivePayloadEstimator",
    "SimulatedCalibration",
    "calibrate",
    "design_png",
    "design_poses",
    "estimate_payload",
    "estimate_payload_series",
    "expected_accuracy",
    "identifiability",
    "ipopt_available",
    "minimum_poses",
    "simulate_calibration_data",
    "simulate_calibration_experiment",
    "tensions_from_torques",
    "thesis_robot",
]
