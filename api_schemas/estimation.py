"""Payload estimation (one-shot and streaming sessions), forward kinematics, self-calibration."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from api_schemas.common import (
    OWN_MODEL,
    Acceleration,
    CableRates,
    CalibrationModelName,
    GeometricModel,
    Lengths,
    Matrix,
    Point3,
    Pose,
    Tensions,
    Torques,
    WireModel,
)
from api_schemas.limits import MAX_CABLES, MAX_TENSION


class PayloadRequest(WireModel):
    """Mass and CoM from N samples: poses (N, 6) with tensions (N, m) [N], or motor torques
    (N, m) [N·m] (+ cable rates (N, m) [m/s] for the friction correction)."""

    poses: Annotated[list[Pose], Field(min_length=1, max_length=100_000)]
    tensions: Annotated[list[Tensions], Field(max_length=100_000)] | None = None
    torques: Annotated[list[Torques], Field(max_length=100_000)] | None = None
    cable_rates: Annotated[list[CableRates], Field(max_length=100_000)] | None = None
    friction: bool = True
    accelerations: Annotated[list[Acceleration], Field(max_length=100_000)] | None = None
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    bounds: bool = Field(default=True, description="m > 0, CoM inside the platform box")
    tension_std: float | None = Field(default=None, gt=0, le=MAX_TENSION, description="[N]")
    tension_at: Literal["exit", "anchor"] | None = Field(
        default=None,
        description="catenary robots: where the tensions are measured, exit (default: "
        "winch or exit sensor) or anchor (platform load cell); straight cables: no effect",
    )


class PayloadResponse(BaseModel):
    mass: float = Field(description="[kg]")
    com: list[float | None] = Field(description="s_p in F_p [m]; null where undefined")
    std_mass: float | None
    std_com: list[float | None]
    observable: list[bool]
    com_status: list[str]
    status: str = Field(
        description="ok | partially_observable | bounds_active | no_data | solver_failed"
    )
    residual: float | None
    sigma: float | None
    samples: float
    parameters: list[str] | None = Field(
        default=None,
        description="3-DoF robots: the identified parameters θ (point mass: "
        "mass; planar: mass, first_moment_x, first_moment_y, inertia_normal)",
    )
    parameter_observable: list[bool] | None = Field(
        default=None, description="3-DoF robots: per parameter of θ, identified by the data"
    )
    inertia_normal: float | None = Field(
        default=None,
        description="planar robots: inertia about the plane's normal through "
        "the platform origin P [kg·m²] (needs angular accelerations)",
    )
    std_inertia_normal: float | None = Field(default=None, description="[kg·m²]")


class SessionCreateRequest(WireModel):
    forgetting: float = Field(default=0.99, gt=0.0, le=1.0)
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    bounds: bool = True
    tension_std: float | None = Field(default=None, gt=0, le=MAX_TENSION, description="[N]")
    tension_at: Literal["exit", "anchor"] | None = Field(
        default=None,
        description="catenary robots: where the tensions are measured, exit (default: "
        "winch or exit sensor) or anchor (platform load cell); straight cables: no effect",
    )


class SessionSample(WireModel):
    """One measurement: the pose and the measured tensions (m,) [N], |t| ≤ MAX_TENSION (a
    sample outside the physical range is refused with 422, never stored)."""

    pose: Pose
    tensions: Tensions
    acceleration: Acceleration | None = None


class SessionUpdateRequest(WireModel):
    samples: Annotated[list[SessionSample], Field(min_length=1, max_length=10_000)]


class SessionInfo(BaseModel):
    id: str
    robot_id: str
    robot_version: int
    created_at: str
    updated_at: str
    samples: int
    config: dict[str, Any]
    estimate: PayloadResponse | None = None
    skipped_samples: list[int] = Field(
        default_factory=list,
        description="seq of stored samples the replay after a restart could not absorb (invalid "
        "under today's limits or refused by the estimator): skipped, not fatal",
    )


class ForwardKinematicsRequest(WireModel):
    lengths: Lengths = Field(description="measured cable lengths (m,) [m]")
    guess: Pose | None = Field(default=None, description="warm start (default: home pose)")
    tensions: Tensions | None = Field(default=None, description="[N], for elastic FK")
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    elastic: bool = False


class ForwardKinematicsResponse(BaseModel):
    pose: list[float] | None = Field(
        description="[m, rad]; null when the solve failed (diverged): a failed solve has no pose"
    )
    status: str = Field(description="converged | inconsistent | max_iterations | failed")
    residual: float | None = Field(
        description="‖loop-closure residual‖∞ [m]; with catenary "
        "cables the platform's unbalanced wrench ‖r‖∞ [N, N·m]"
    )
    iterations: int
    cable_model: str = Field(
        default="straight",
        description="straight | catenary: with "
        "catenary cables the lengths are the unstrained total lengths "
        "(as /cable-lengths' unstrained_lengths) and the pose is where "
        "their catenaries balance the platform",
    )
    anchor_tensions: list[float | None] | None = Field(
        default=None, description="catenary cables: τ_B (m,) [N] at the pose"
    )
    sag_ratio: list[float | None] | None = Field(
        default=None, description="catenary cables: mid-span sag / chord (m,) [-]"
    )


class CalibrationDataIn(WireModel):
    delta_lengths: Annotated[list[Lengths], Field(min_length=2, max_length=1000)] = Field(
        description="(n, m) encoder length changes relative to pose 1 [m]"
    )
    pose_guesses: Annotated[list[Pose], Field(min_length=2, max_length=1000)]
    initial_lengths_guess: Lengths = Field(description="l_0 guess (m,) [m]")
    exit_points_guess: Annotated[list[Point3], Field(max_length=MAX_CABLES)] | None = None
    tensions: Annotated[list[Tensions], Field(max_length=1000)] | None = None
    encoder_noise: float = Field(
        default=0.0,
        ge=0,
        le=0.1,
        description="std of the i.i.d. encoder noise on "
        "delta_lengths [m]; the stopping rules and the converged verdict scale with it "
        "(0: exact data, residual floor 1e-9 m)",
    )


class CalibrationSimulation(WireModel):
    """Thesis experiment (§3.4): simulated data on the ROMP geometry, then a solve."""

    data_model: CalibrationModelName = "M1"
    encoder_noise: float = Field(default=0.0, ge=0, le=0.1, description="[m]")
    tension_noise: float = Field(default=0.0, ge=0, le=1e3, description="[N]")


class CalibrationRequest(WireModel):
    """Exactly one of ``data`` (measurements) or ``simulate`` (thesis experiment)."""

    data: CalibrationDataIn | None = None
    simulate: CalibrationSimulation | None = None
    model: CalibrationModelName = "M1"
    multistart: int = Field(default=1, ge=1, le=32)
    equilibrium: bool = False
    known_orientations: bool = False
    seed: int = Field(default=0, ge=0, le=2**31 - 1)


class CalibrationOut(BaseModel):
    status: str = Field(description="converged | stationary | max_iterations | failed")
    model: CalibrationModelName
    exit_points: Matrix = Field(description="(m, 3) calibrated A_i [m]")
    initial_lengths: list[float] = Field(description="l_0 (m,) [m]")
    poses: Matrix
    cost: float | None
    residual_max: float | None
    residual_rms: float | None
    iterations: int
    solve_time: float
    condition_number: float | None
    poorly_determined: list[str]
    encoder_noise: float = Field(default=0.0, description="the stated encoder noise std [m]")
    residual_std: float | None = Field(
        default=None, description="noise std the length residuals imply, sqrt(Σr²/ν) [m]"
    )
    noise_limit: float | None = Field(
        default=None, description="largest residual_std for 'converged' [m]"
    )
    errors: dict[str, Any] | None = Field(
        default=None, description="simulated experiments: max |ΔA|, |Δl_0|, |ΔX| [m]"
    )
    not_identifiable: list[str] = Field(
        default_factory=list,
        description="what this robot's calibration can never identify "
        "(a planar robot: the exit points' height, the poses' z, φx, φy)",
    )


class CalibrationRecord(BaseModel):
    id: str
    robot_id: str
    robot_version: int
    job_id: str | None
    created_at: str
    result: CalibrationOut


class CalibrationList(BaseModel):
    calibrations: list[CalibrationRecord]
