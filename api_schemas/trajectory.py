"""Trajectory (point-to-point, path, sampled joint-space output) and emergency-stop wire types."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from api_schemas.common import (
    Acceleration,
    Coordinate,
    GeometricModel,
    Matrix,
    Point3,
    Pose,
    Twist,
    WireModel,
    Wrench,
)
from api_schemas.interference import MAX_MARGIN, MotionClearanceOut
from api_schemas.limits import MAX_MASS

Positive = Annotated[float, Field(ge=1e-6, le=1e4, allow_inf_nan=False)]
PerAxis = Positive | Annotated[list[Positive], Field(min_length=6, max_length=6)]


class LimitsIn(WireModel):
    """Per-coordinate limits on X = [p, φ] (ruckig vocabulary); scalar = all six."""

    max_velocity: PerAxis = Field(description="[m/s, rad/s]")
    max_acceleration: PerAxis = Field(description="[m/s², rad/s²]")
    max_jerk: PerAxis = Field(description="[m/s³, rad/s³]")


class MotionStateIn(WireModel):
    pose: Pose
    twist: Twist | None = Field(default=None, description="[ṗ m/s, ω rad/s]")
    acceleration: Acceleration | None = None


class SamplingOptions(WireModel):
    period: float = Field(default=0.002, ge=1e-4, le=1.0, description="control period [s]")
    model: GeometricModel = "II"
    feasibility: bool = Field(default=True, description="tension distribution at every sample")
    mass: float | None = Field(default=None, gt=0, le=MAX_MASS, description="load [kg]")
    external_wrench: Wrench | None = None
    friction: bool = True
    tension_method: str = "barycenter"
    decimate: int = Field(default=1, ge=1, le=10_000, description="return every k-th sample")
    include_samples: bool = True
    interference: bool = Field(
        default=False,
        description="also the minimum clearance of cables, platform and "
        "obstacles along the motion, with a proven bound",
    )
    interference_margin: float = Field(
        default=0.0,
        allow_inf_nan=False,
        ge=-MAX_MARGIN,
        le=MAX_MARGIN,
        description="[m] with interference",
    )


class PointToPointRequest(WireModel):
    current: MotionStateIn
    target: Pose
    limits: LimitsIn
    minimum_duration: float | None = Field(default=None, gt=0, le=3600)
    sampling: SamplingOptions = Field(default_factory=SamplingOptions)


class LineSegment(WireModel):
    type: Literal["line"] = "line"
    start: Annotated[list[Coordinate], Field(min_length=3, max_length=6)]
    end: Annotated[list[Coordinate], Field(min_length=3, max_length=6)]
    feed: float | None = Field(default=None, gt=0, le=100, description="speed cap [m/s]")


class ArcSegment(WireModel):
    type: Literal["arc"] = "arc"
    start: Point3
    via: Point3
    end: Point3


Segment = Annotated[LineSegment | ArcSegment, Field(discriminator="type")]


class PathRequest(WireModel):
    """Exactly one of: ``segments``, ``waypoints``, ``gcode``, ``reference``."""

    segments: Annotated[list[Segment], Field(min_length=1, max_length=1000)] | None = None
    waypoints: Annotated[list[Point3], Field(min_length=2, max_length=1000)] | None = None
    blend_radius: float = Field(default=0.0, ge=0, le=10)
    gcode: str | None = Field(default=None, max_length=200_000)
    start: Annotated[list[Coordinate], Field(min_length=3, max_length=6)] | None = None
    reference: Literal["romp_pick_and_place", "romp_pick_and_place_one_way", "rowc_line"] | None = (
        None
    )
    limits: LimitsIn | None = Field(default=None, description="required unless `reference`")
    duration: float | None = Field(default=None, gt=0, le=3600)
    timing: Literal["ruckig", "time_optimal"] = Field(
        default="ruckig",
        description="ruckig: jerk-limited time scaling; time_optimal: the fastest traversal with "
        "the tensions feasible at every node (optimal control, acceleration level, "
        "no jerk limit; `duration` does not apply; seconds to solve)",
    )
    sampling: SamplingOptions = Field(default_factory=SamplingOptions)


class Samples(BaseModel):
    """Sampled trajectory (N samples, m cables), every ``decimate``-th sample."""

    time: list[float]
    pose: Matrix
    twist: Matrix
    acceleration: Matrix
    cable_lengths: Matrix
    cable_rates: Matrix
    motor_positions: Matrix
    motor_velocities: Matrix
    feedforward_torques: list[list[float | None]] = Field(
        description="[N·m]; null where no tension set exists"
    )
    tensions: list[list[float | None]] = Field(description="[N]; null where infeasible")
    sample_status: list[int] = Field(description="0 feasible, 1 infeasible, 2 not checked")
    margins: list[float | None]


class TrajectoryResponse(BaseModel):
    status: str = Field(description="ok | invalid_input | position_limits | ... (ruckig)")
    kind: str
    duration: float
    message: str = ""
    n_samples: int
    feasibility: str = Field(description="feasible | infeasible | not_checked")
    first_infeasible: int
    min_margin: float | None
    clearance: MotionClearanceOut | None = Field(
        default=None,
        description="with sampling.interference: the minimum clearance along the motion",
    )
    samples: Samples | None = None


class EstopRequest(WireModel):
    state: MotionStateIn
    strategy: Literal["time_optimal", "window", "immediate", "shortest_feasible", "optimal"] = (
        "time_optimal"
    )
    max_jerk: float = Field(default=10.0, gt=0, le=1e4, description="[m/s³]")
    max_acceleration: float = Field(default=10.0, gt=0, le=1e4, description="[m/s²]")
    max_velocity: float | None = Field(
        default=None, gt=0, le=100, description="'optimal': per-axis speed limit [m/s]"
    )
    stop_objective: Literal["distance", "time", "weighted"] = Field(
        default="distance", description="'optimal': what the optimal-control stop minimises"
    )
    time_weight: float = Field(
        default=0.5,
        ge=0,
        le=1,
        description="'optimal', 'weighted': w in (1 − w) d/d_ref + w T/T_ref",
    )
    intervals: int = Field(
        default=40,
        ge=8,
        le=200,
        description="'optimal': jerk intervals of the optimal-control stop",
    )
    window: float | None = Field(default=None, gt=0, le=60, description="[s] for 'window'")
    feasibility: bool = True
    period: float = Field(default=0.002, ge=1e-4, le=0.1)
    model: GeometricModel = "II"
    mass: float | None = Field(default=None, gt=0, le=MAX_MASS)
    elastic: bool = False
    include_samples: bool = False
    interference: bool = Field(
        default=False,
        description="also check cables, platform and obstacles along the stop: "
        "a stop that hits something is not feasible (status "
        "'interference'; shortest_feasible avoids it)",
    )
    interference_margin: float = Field(
        default=0.0,
        allow_inf_nan=False,
        ge=-MAX_MARGIN,
        le=MAX_MARGIN,
        description="[m] with interference",
    )


class HoldOut(BaseModel):
    feasible: bool
    tensions: list[float] | None = Field(
        description="[N] the hold set; null unless feasible (the reply rule)"
    )
    residual: float


class ElasticOut(BaseModel):
    stop_time: float
    stop_distance: float
    max_displacement: float
    peak_increase: float
    slack: bool


class OptimalStopOut(BaseModel):
    """The optimal-control stop's report (strategy 'optimal')."""

    solver_status: str = Field(description="IPOPT's return status")
    solve_time: float = Field(description="IPOPT wall time [s]")
    iterations: int
    intervals: int
    verified: bool = Field(description="the OCP stop passed the dense check")
    used: bool = Field(
        description="the returned stop is the OCP's (else the best verified ruckig stop)"
    )
    ruckig_time: float = Field(description="best ruckig stop [s]")
    ruckig_distance: float = Field(description="best ruckig stop [m]")
    ocp_time: float | None = Field(description="[s]; null without a solution")
    ocp_distance: float | None = Field(description="[m]; null without a solution")
    gap_time: float | None = Field(description="(ruckig − ocp) / ruckig, time")
    gap_distance: float | None = Field(description="(ruckig − ocp) / ruckig, distance")


class EstopResponse(BaseModel):
    """An emergency-stop plan. ``status`` says what it achieved: ``feasible`` only when the
    tensions stay in bounds along the stop and (strategy window) the window is met; a window
    shorter than the time-optimal stop is ``window_not_met`` (``infeasible`` if the tensions
    fail too), with ``window_met: false`` either way."""

    strategy: str
    status: str = Field(
        description="feasible | infeasible | not_checked | window_not_met | "
        "no_feasible_stop | planning_failed | interference"
    )
    stop_time: float = Field(description="[s]")
    stop_distance: float = Field(description="[m]")
    stop_pose: list[float]
    peak_deceleration: float = Field(description="[m/s²]")
    max_jerk: float
    max_acceleration: float
    scale: float = Field(description="shortest_feasible: factor applied to max_jerk")
    acceleration_scale: float = Field(
        default=1.0, description="shortest_feasible: factor applied to max_acceleration"
    )
    message: str = ""
    feasibility: str
    min_margin: float | None
    window_met: bool | None = Field(
        default=None, description="strategy window: the stop ends within the window; else null"
    )
    violations: list[str] = Field(
        default_factory=list,
        description="why the plan is not feasible (worst tension "
        "sample, frame-box excursion, window not met)",
    )
    worst_time: float | None = Field(
        default=None, description="[s] time of the worst tension sample (null: not checked)"
    )
    worst_cable: int | None = Field(
        default=None,
        description="cable (1-based) at the worst tension sample (null: not checked or unknown)",
    )
    hold: HoldOut | None = None
    elastic: ElasticOut | None = None
    optimal: OptimalStopOut | None = None
    clearance: MotionClearanceOut | None = Field(
        default=None, description="with interference: the minimum clearance along the stop"
    )
    samples: Samples | None = None
