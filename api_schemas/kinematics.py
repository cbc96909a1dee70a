"""Geometry, wrench matrix and cable lengths wire types."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from api_schemas.common import OWN_MODEL, GeometricModel, Matrix, Pose, WireModel
from api_schemas.tension import DistributionMethod


class PoseRequest(WireModel):
    pose: Pose | None = Field(default=None, description="default: the robot's home pose")
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)


class GeometryResponse(BaseModel):
    """Cable geometry at one pose; per-cable rows in cable order."""

    pose: list[float]
    model: GeometricModel
    lengths: list[float] = Field(description="l_i exit point (incl. pulley wrap) to anchor [m]")
    free_lengths: list[float] = Field(description="straight part A'_i -> B_i [m]")
    wrap_lengths: list[float] = Field(description="part wound on the sheave [m]")
    unit_vectors: Matrix = Field(description="(m, 3) u_i from B_i towards A'_i")
    exit_points: Matrix = Field(description="(m, 3) effective exit points A'_i [m]")
    anchors: Matrix = Field(description="(m, 3) R b_i in F_b [m]")
    motor_positions: list[float] = Field(description="q_i = R l_i / r_w [rad]")


class WrenchMatrixResponse(BaseModel):
    pose: list[float]
    model: GeometricModel
    matrix: Matrix = Field(description="W (6, m): columns [u_i ; (R b_i) x u_i]")
    singular_values: list[float]
    rank: int
    condition_number: float


class CableLengthsRequest(WireModel):
    poses: list[Pose] = Field(min_length=1, description="batch of poses (N, 6)")
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    method: DistributionMethod = Field(
        default="barycenter",
        description="catenary cables only: the distribution method whose "
        "tensions fix the sag at each pose (the unstrained lengths depend on the tensions)",
    )


class CableLengthsResponse(BaseModel):
    model: GeometricModel
    lengths: Matrix = Field(
        description="(N, m) [m] geometric: exit point to anchor (chord and sheave wrap)"
    )
    motor_positions: Matrix = Field(description="(N, m) [rad] of the geometric lengths")
    cable_model: Literal["straight", "catenary"] = "straight"
    unstrained_lengths: list[list[float] | None] | None = Field(
        default=None,
        description="catenary cables only: (N, m) [m] the unstrained lengths the "
        "winches pay out (catenary + sheave wrap + dead length) at the tensions of `method`; "
        "null for a pose without an applicable distribution (see `statuses`)",
    )
    statuses: list[str] | None = Field(
        default=None, description="catenary cables only: the distribution status per pose"
    )


class SagCheckRequest(WireModel):
    points: list[list[float]] = Field(
        min_length=1,
        description="(N, 3) positions [m] (zero orientation) or (N, 6) poses "
        "[m, rad] over which the straight model is compared with the catenary",
    )
    tension_tolerance: float = Field(
        default=0.01, gt=0, lt=1, description="[-] relative to the catenary's anchor tensions"
    )
    length_tolerance: float = Field(
        default=1e-3, gt=0, le=10, description="[m] on the unstrained lengths"
    )
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    method: DistributionMethod = Field(
        default="barycenter", description="the distribution method of both models"
    )


class SagCheckResponse(BaseModel):
    negligible: bool = Field(
        description="every pose within both tolerances, and no pose feasible in one model only"
    )
    reason: str
    worst_tension_error: float | None = Field(
        description="[-] the largest relative tension "
        "error of the straight model (null: no pose "
        "with an answer in both models)"
    )
    worst_length_error: float | None = Field(
        description="[m] the largest unstrained-length error of the straight model"
    )
    tension_errors: list[float | None] = Field(description="(N,) [-] per pose")
    length_errors: list[float | None] = Field(description="(N,) [m] per pose")
    disagree: list[bool] = Field(description="(N,) feasible in one model only")
    max_sag_ratio: list[float | None] = Field(
        description="(N,) [-] the largest mid-span sag / chord over the cables"
    )
