"""Simulated payload experiments with sagging cables: straight vs catenary estimation.

The data: a known payload (mass, CoM) at each pose, the anchor tensions that balance it with
the catenary statics (:func:`solvers.tension.sag.distribute_sag`, barycenter), the exit
tensions of those catenaries (what the winches read) plus Gaussian noise. The same readings
are then given to the payload estimator twice: once for the robot with catenary cables (the
measured tension at the exit, :mod:`solvers.estimation.sag`) and once for the same robot with
straight cables (the reading taken as the tension along the chord, the model the thesis uses).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from models.statics import gravity_wrench
from solvers.estimation.calibration import (
    CalibrationData,
    CalibrationModel,
    geometric_model,
    parse_fixed,
)
from solvers.estimation.calibration_sag import calibrate_any, sag_lengths
from solvers.estimation.payload.one_shot import estimate_payload
from solvers.estimation.payload.reduced import estimate_payload_reduced
from solvers.estimation.sag import straight_twin
from solvers.tension.sag import distribute_sag

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class SagPayloadData:
    """Noise-free readings of a payload at N poses with sagging cables.

    poses (N, 6) [m, rad]; exit_tensions, anchor_tensions (N, m) [N]; mass [kg]; com (3,) [m]
    (F_p); model the geometric model of the statics.
    """

    poses: Array
    exit_tensions: Array
    anchor_tensions: Array
    mass: float
    com: Array
    model: GeometricModel


def sag_payload_data(
    robot: Robot,
    poses: npt.ArrayLike,
    mass: float,
    com: npt.ArrayLike = (0.0, 0.0, 0.0),
    model: GeometricModel | None = None,
) -> SagPayloadData:
    """The catenary statics of a payload ``mass`` [kg] with CoM ``com`` (3,) [m] at ``poses``
    (N, 6): barycenter anchor tensions and the exit tensions of their catenaries. A pose
    without a feasible answer raises InvalidInputError naming ``poses``."""
    X = np.atleast_2d(np.asarray(poses, dtype=float))
    geo = robot.own_model if model is None else model
    s = np.asarray(com, dtype=float)
    tA, tB = np.empty((X.shape[0], robot.m)), np.empty((X.shape[0], robot.m))
    for k in range(X.shape[0]):
        w = gravity_wrench(robot, X[k], mass, s)
        d = distribute_sag(robot, X[k], wrench=w if robot.dof == 6 else w[:3], model=geo)
        if d.distribution.action != "none" or d.exit_tensions is None:
            raise InvalidInputError(f"pose {k}: no feasible sagging statics", "poses")
        tA[k], tB[k] = d.exit_tensions, d.distribution.tensions
    return SagPayloadData(X, tA, tB, float(mass), s, geo)


@dataclass(frozen=True)
class ModelErrors:
    """Errors of one estimator over noise draws: mass_bias, mass_rms [kg]; com_rms [m] (the
    norm of the CoM error, RMS over draws; NaN for a point mass); std_mass the mean reported
    std [kg]; chi2 the mean weighted residual per degree of freedom (≈ 1 when the model and
    the stated noise fit the data)."""

    mass_bias: float
    mass_rms: float
    com_rms: float
    std_mass: float
    chi2: float


def _one(robot: Robot, data: SagPayloadData, t: Array, sigma: float) -> tuple[float, Array, float]:
    if robot.dof == 6:
        e = estimate_payload(
            robot, data.poses, t, model=data.model, tension_std=sigma, bounds=False
        )
        return e.mass, e.com, e.std_mass
    r = estimate_payload_reduced(robot, data.poses, t, model=data.model, tension_std=sigma)
    return r.mass, np.full(3, np.nan), r.std_mass


def _chi2(robot: Robot, data: SagPayloadData, t: Array, sigma: float) -> float:
    """σ̂² / σ²: the residual's scale estimated with the stated noise unknown."""
    if robot.dof == 6:
        e = estimate_payload(robot, data.poses, t, model=data.model, tension_std=None, bounds=False)
        return float(e.sigma) ** 2 / sigma**2
    r = estimate_payload_reduced(robot, data.poses, t, model=data.model)
    return float(r.sigma) ** 2 / sigma**2


def compare_models(
    robot: Robot, data: SagPayloadData, sigma: float, draws: int, seed: int = 0
) -> dict[str, ModelErrors]:
    """Straight vs catenary estimates of the same noisy exit readings (σ [N] absolute,
    ``draws`` seeded draws): {"straight": …, "catenary": …}."""
    rng = np.random.default_rng(seed)
    models = {"straight": straight_twin(robot), "catenary": robot}
    out: dict[str, list[tuple[float, float, float, float]]] = {k: [] for k in models}
    for _ in range(draws):
        t = data.exit_tensions + sigma * rng.standard_normal(data.exit_tensions.shape)
        for name, r in models.items():
            m, c, sd = _one(r, data, t, sigma)
            ce = float(np.linalg.norm(c - data.com))
            out[name].append((m - data.mass, ce, sd, _chi2(r, data, t, sigma)))
    result = {}
    for name, rows in out.items():
        a = np.array(rows)
        result[name] = ModelErrors(
            mass_bias=float(a[:, 0].mean()),
            mass_rms=float(np.sqrt(np.mean(a[:, 0] ** 2))),
            com_rms=float(np.sqrt(np.mean(a[:, 1] ** 2))),
            std_mass=float(a[:, 2].mean()),
            chi2=float(a[:, 3].mean()),
        )
    return result


__all__ = [
    "ModelErrors",
    "SagPayloadData",
    "compare_models",
    "CalibrationErrors",
    "SagCalibrationData",
    "compare_calibrations",
    "sag_payload_data",
    "simulate_sag_calibration",
    "straight_twin",
]


# -- self-calibration ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SagCalibrationData:
    """A simulated self-calibration experiment with sagging cables.

    data (CalibrationData: Δl from the catenaries' paid-out lengths + encoder noise, the exit
    tensions as the measured tensions, perturbed guesses); true_exit_points (m, 3) [m];
    true_initial_lengths (m,) [m] (l* at pose 1); true_poses (n, 6)."""

    data: CalibrationData
    true_exit_points: Array
    true_initial_lengths: Array
    true_poses: Array


def simulate_sag_calibration(
    robot: Robot,
    poses: npt.ArrayLike,
    model: CalibrationModel = "M1",
    *,
    fixed: Sequence[str] = ("A2x", "A2y", "A2z", "A3y", "A3z", "A4z"),
    seed: int = 0,
    encoder_noise: float = 0.0,
    exit_point_error: float = 0.02,
    pose_error: float = 0.05,
) -> SagCalibrationData:
    """Encoder data of a sagging robot at ``poses`` (n, 6) under its own platform's weight
    (barycenter of the catenary statics): Δl_ij = l*_ij − l*_i1 (+ N(0, σ²) off pose 1),
    guesses off by ±``exit_point_error`` (free coordinates) and ±``pose_error`` (positions)
    [m], uniform, seeded."""
    X = np.atleast_2d(np.asarray(poses, dtype=float))
    geo = geometric_model(model)
    tA = np.empty((X.shape[0], robot.m))
    for k in range(X.shape[0]):
        d = distribute_sag(robot, X[k], model=geo)
        if d.distribution.action != "none" or d.exit_tensions is None:
            raise InvalidInputError(f"pose {k}: no feasible sagging statics", "poses")
        tA[k] = d.exit_tensions
    A = np.asarray(robot.exit_points, dtype=float)
    L = sag_lengths(robot, A, X, tA, model)
    rng = np.random.default_rng(seed)
    dl = L - L[0]
    dl[1:] += encoder_noise * rng.standard_normal(dl[1:].shape)
    free = np.ones(3 * robot.m, bool)
    free[list(parse_fixed(fixed, robot.m))] = False
    A0 = A.ravel().copy()
    A0[free] += rng.uniform(-exit_point_error, exit_point_error, int(free.sum()))
    X0 = X.copy()
    X0[:, :3] += rng.uniform(-pose_error, pose_error, (X.shape[0], 3))
    data = CalibrationData(
        delta_lengths=dl,
        pose_guesses=X0,
        initial_lengths_guess=L[0] + rng.uniform(-0.1, 0.1, robot.m),
        exit_points_guess=A0.reshape(robot.m, 3),
        tensions=tA,
    )
    return SagCalibrationData(data, A, L[0].copy(), X)


@dataclass(frozen=True)
class CalibrationErrors:
    """One calibration of simulated sag data: status, rank (of the Jacobian at the
    solution, over its parameter count), residual_std [m], the largest errors of the exit
    points, l_0 and the pose positions [m], and the largest expected exit-point std
    (identifiability report × σ; inf where not identifiable) [m]."""

    status: str
    rank: str
    residual_std: float
    max_exit_point_error: float
    max_initial_length_error: float
    max_position_error: float
    max_exit_point_std: float


def compare_calibrations(
    robot: Robot,
    poses: npt.ArrayLike,
    model: CalibrationModel,
    fixed: Sequence[str],
    *,
    encoder_noise: float = 0.0,
    seed: int = 0,
    known_orientations: bool = False,
) -> dict[str, CalibrationErrors]:
    """The same simulated sag data (:func:`simulate_sag_calibration`) calibrated with the
    straight ``model`` and with the catenary one: {"straight": …, "catenary": …}."""
    sim = simulate_sag_calibration(
        robot, poses, model, fixed=fixed, seed=seed, encoder_noise=encoder_noise
    )
    out = {}
    for name, r in (("straight", straight_twin(robot)), ("catenary", robot)):
        res = calibrate_any(
            r,
            sim.data,
            model,
            fixed,
            known_orientations=known_orientations,
            encoder_noise=encoder_noise,
        )
        rep = res.identifiability
        free = [k for k, nm in enumerate(rep.parameter_names) if nm.startswith("A")]
        std = rep.std_per_unit_noise[free] * encoder_noise
        out[name] = CalibrationErrors(
            status=res.status.value,
            rank=f"{rep.rank}/{rep.parameter_names.__len__()}",
            residual_std=res.residual_std,
            max_exit_point_error=float(np.abs(res.exit_points - sim.true_exit_points).max()),
            max_initial_length_error=float(
                np.abs(res.initial_lengths - sim.true_initial_lengths).max()
            ),
            max_position_error=float(np.abs(res.poses[:, :3] - sim.true_poses[:, :3]).max()),
            max_exit_point_std=float(std.max()) if std.size else 0.0,
        )
    return out
