"""Clearance wire types: cable–cable, cable–platform, cable–obstacle and platform–obstacle
clearances at poses (``POST /robots/{id}/clearance``).

A clearance is the distance between two solids' surfaces [m] (cables are capsules of their
diameter; the platform and obstacles are the robot definition's convex shapes); negative means
they overlap, floored at −(sum of the ball radii) once the solids' cores meet. A pose
``interference`` when its smallest clearance is below ``margin``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from api_schemas.common import OWN_MODEL, FiniteFloat, GeometricModel, Pose, WireModel

#: bound on a requested margin [m]
MAX_MARGIN = 10.0
ClearanceDetail = Literal["pairs", "worst"]
PairKind = Literal["cable_cable", "cable_platform", "cable_obstacle", "platform_obstacle"]
InterferenceVerdict = Literal["clear", "interference"]


class ClearanceRequest(WireModel):
    poses: list[Pose] | None = Field(
        default=None, min_length=1, description="poses (N, 6); default: the home pose"
    )
    margin: float = Field(
        default=0.0,
        allow_inf_nan=False,
        ge=-MAX_MARGIN,
        le=MAX_MARGIN,
        description="a pose interferes when a clearance is below this [m]",
    )
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    detail: ClearanceDetail = Field(
        default="pairs",
        description="'pairs': every pair's clearance per pose; 'worst': the smallest per pose only",
    )


class ClearancePair(BaseModel):
    """One checked pair (the order of ``pairs`` is the order of every per-pose list)."""

    kind: PairKind
    cables: list[int] = Field(description="0-based cable indices (two, one or none)")
    obstacle: str | None = Field(default=None, description="the obstacle's name")
    crossing: bool = Field(
        default=False, description="declared in crossing_cables (checked in 3-D all the same)"
    )
    label: str


class PoseClearance(BaseModel):
    status: InterferenceVerdict
    worst: float | None = Field(description="smallest clearance [m]; null: nothing to check")
    worst_pair: int | None = Field(description="index into pairs of the smallest clearance")
    worst_points: list[list[FiniteFloat]] | None = Field(
        default=None, description="(2, 3) closest points of that pair in F_b [m]"
    )
    clearances: list[float] | None = Field(
        default=None, description="per pair [m] (detail 'pairs')"
    )


class ClearanceResponse(BaseModel):
    model: GeometricModel
    margin: float
    pairs: list[ClearancePair]
    poses: list[PoseClearance]
    interference: bool = Field(description="some pose interferes")
    worst: float | None = Field(description="smallest clearance over all poses [m]")
    worst_pose: int | None = Field(description="index of the pose where it occurs")
    worst_pair: int | None = Field(description="index into pairs where it occurs")


class MotionClearanceOut(BaseModel):
    """The minimum clearance along a motion (a stop plan checked for interference), with a
    proven lower bound between the evaluated instants."""

    status: Literal["clear", "interference", "unresolved"]
    margin: float = Field(description="[m]")
    min_clearance: float | None = Field(description="smallest evaluated clearance [m]")
    lower_bound: float | None = Field(description="no instant has a smaller clearance [m]")
    time: float = Field(description="[s] where the smallest evaluated clearance occurs")
    pair: str | None = Field(default=None, description="its pair, e.g. 'cables[0]–column'")
    evaluations: int = Field(description="poses evaluated")
