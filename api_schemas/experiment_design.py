"""Calibration experiment design: expected accuracy of a pose set, and a pose-set designer."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field

from api_schemas.common import CalibrationModelName, Pose, WireModel
from api_schemas.limits import MAX_MASS

FixedCoordinate = Annotated[str, Field(pattern=r"^A[1-9][0-9]?[xyz]$", max_length=4)]


class DesignOptions(WireModel):
    """Options shared by both requests (the calibration's own vocabulary)."""

    encoder_noise: float = Field(
        1e-4,
        gt=0.0,
        le=1.0,
        allow_inf_nan=False,
        description="std of the encoder length noise on Δl [m]",
    )
    model: CalibrationModelName = "M1"
    fixed: Annotated[list[FixedCoordinate], Field(min_length=6, max_length=6)] = Field(
        default_factory=lambda: ["A2x", "A2y", "A2z", "A3y", "A3z", "A4z"],
        description="exit-point coordinates held fixed (the frame gauge; Tab. 3.5 default)",
    )
    known_orientations: bool = Field(
        False,
        description="orientations measured (levelled "
        "platform / inclinometer): only positions are unknown",
    )
    mass: float | None = Field(
        None,
        gt=0.0,
        le=MAX_MASS,
        allow_inf_nan=False,
        description="platform + load [kg] for the wrench-feasibility of "
        "candidates and M3's elongation (default the robot's)",
    )


class AccuracyRequest(DesignOptions):
    """Expected accuracy of a self-calibration with these poses (the first is the reference)."""

    poses: Annotated[list[Pose], Field(min_length=2, max_length=300)]


class DesignRequest(DesignOptions):
    """Pick poses inside the wrench-feasible workspace: ``n_poses`` of them, or as many as the
    ``target_std`` on every exit-point coordinate needs (≤ max_poses), or both."""

    n_poses: int | None = Field(None, ge=2, le=200)
    target_std: float | None = Field(
        None, gt=0.0, le=1.0, allow_inf_nan=False, description="target largest exit-point std [m]"
    )
    max_poses: int = Field(60, ge=2, le=200)
    criterion: Literal["D", "E"] = Field(
        "D", description="D: max log det of the information; E: max its smallest eigenvalue"
    )
    grid: int = Field(6, ge=2, le=8, description="candidate positions per axis")
    tilt: Annotated[
        list[Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]],
        Field(min_length=1, max_length=5),
    ] = Field(
        default_factory=lambda: [0.15, 0.3, 0.5],
        description="candidate tilt magnitudes about x, y, z [rad] (0: level only)",
    )
    candidates: Annotated[list[Pose], Field(min_length=2, max_length=5000)] | None = Field(
        None, description="your own candidate poses instead of the grid"
    )


class ExpectedAccuracyOut(BaseModel):
    """Expected std per parameter [m | rad] (null: not identifiable from this pose set)."""

    parameter_names: list[str]
    std: list[float | None]
    exit_point_std: list[list[float | None]] = Field(description="(m, 3) [m], 0 = fixed")
    initial_length_std: list[float | None]
    max_exit_point_std: float | None = Field(description="[m]; null: not identifiable")
    rank: int
    n_parameters: int
    smallest_singular_value: float
    log_det: float | None
    poorly_determined: list[str]
    encoder_noise: float
    n_poses: int
    model: CalibrationModelName
    not_identifiable: list[str] = Field(
        default_factory=list,
        description="what no pose set identifies on this robot (a "
        "planar robot: the exit points' height, the poses' z, φx, φy)",
    )


class DesignResponse(BaseModel):
    poses: list[list[float]] = Field(
        description="(n, 6) designed poses; the first is the reference pose"
    )
    accuracy: ExpectedAccuracyOut
    criterion: str
    history: list[float | None] = Field(description="criterion after each added pose")
    candidates: int
    feasible_candidates: int
    target_std: float | None
    target_reached: bool
