"""Wrench-feasible workspace map wire types (thesis §1.1.1, §5.1)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator

from api_schemas.common import OWN_MODEL, Coordinate, GeometricModel, Point3, WireModel, bounded
from api_schemas.interference import MAX_MARGIN
from api_schemas.limits import MAX_ANGLE, MAX_WRENCH

Count = Annotated[int, Field(ge=1, le=1000)]
BoxVector6 = Annotated[
    list[Annotated[float, bounded(MAX_WRENCH)]], Field(min_length=6, max_length=6)
]
Angle = Annotated[float, bounded(MAX_ANGLE)]
Orientation = Annotated[list[Angle], Field(min_length=3, max_length=3)]


class Box6(WireModel):
    """A box of 6-vectors (wrenches [N, N·m] or accelerations [m/s², rad/s²])."""

    min: BoxVector6
    max: BoxVector6


class Box3(WireModel):
    min: Point3
    max: Point3


class GridRegion(WireModel):
    kind: Literal["grid"] = "grid"
    box: Box3 | None = Field(default=None, description="default: the robot's frame box")
    shape: Annotated[list[Count], Field(min_length=3, max_length=3)] = [10, 10, 10]
    inset: Coordinate = Field(default=0.0, ge=0.0, description="shrink the box on every side [m]")


class SliceRegion(WireModel):
    kind: Literal["slice"] = "slice"
    box: Box3 | None = None
    axis: Literal["x", "y", "z"] = "z"
    value: Coordinate | None = Field(default=None, description="level along axis [m]")
    shape: Annotated[list[Count], Field(min_length=2, max_length=2)] = [30, 30]
    inset: Coordinate = Field(default=0.0, ge=0.0, description="shrink the in-plane extent [m]")


class PointsRegion(WireModel):
    kind: Literal["points"] = "points"
    points: Annotated[
        list[Annotated[list[Coordinate], Field(min_length=3, max_length=6)]], Field(min_length=1)
    ] = Field(description="(N, 3) positions [m] or (N, 6) poses [m, rad] (angles within ±2π)")

    @field_validator("points")
    @classmethod
    def _angles_bounded(cls, points: list[list[float]]) -> list[list[float]]:
        for i, row in enumerate(points):
            for j, value in enumerate(row[3:], start=3):
                if abs(value) > MAX_ANGLE:
                    raise ValueError(f"points[{i}][{j}]: an angle beyond ±{MAX_ANGLE:g} rad")
        return points


Region = Annotated[GridRegion | SliceRegion | PointsRegion, Field(discriminator="kind")]


class MapOptions(WireModel):
    """What every workspace map request sets: where, which wrenches, which robot variant."""

    region: Region = Field(default_factory=GridRegion)
    external_wrench_box: Box6 | None = Field(default=None, description="[N, N·m], vertex check")
    acceleration_box: Box6 | None = Field(default=None, description="[m/s², rad/s²], zero twist")
    remove_cable: int | None = Field(
        default=None, ge=0, le=63, description="0-based index of a failed cable"
    )
    wrench_closure: bool = Field(default=False, description="t_max -> ∞")
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    tolerance: float = Field(default=1e-6, ge=0.0, le=1e3, description="[N]")
    include_points: bool = Field(default=True, description="return the per-point arrays")
    plot: bool = Field(default=False, description="render a PNG (jobs: GET /jobs/{id}/plot.png)")
    interference: bool = Field(
        default=False,
        description="add the clearance layers: per point clear (no clearance of cables, platform "
        "and obstacles below interference_margin), feasible_and_clear, worst_clearance; off: "
        "the answer is the wrench-feasible map alone",
    )
    interference_margin: float = Field(
        default=0.0,
        allow_inf_nan=False,
        ge=-MAX_MARGIN,
        le=MAX_MARGIN,
        description="[m] a pose is clear when every clearance is at least this (interference)",
    )


class WorkspaceRequest(MapOptions):
    orientations: Annotated[list[Orientation], Field(max_length=64)] | None = Field(
        default=None, description="(K, 3) XYZ Euler [rad] tried at every point (default: zero)"
    )
    orientation_mode: Literal["all", "any"] = "all"


MAX_ORIENTATIONS = 10_000  # orientations of one orientation-workspace request


class OrientationWorkspaceRequest(MapOptions):
    """Constant-orientation, total-orientation or maximum-tilt map (solvers/workspace/orientation).

    The set of orientations is a cone of platform tilts: rings at tilt 0, θ/rings, …, θ
    (θ = ``half_angle``), ``azimuths`` tilt directions per ring, each with every yaw of ``yaws``:
    K = len(yaws) · (1 + rings · azimuths) orientations at every position."""

    kind: Literal["constant", "total", "max_tilt"] = Field(
        default="max_tilt",
        description="constant: ``orientation`` only; total: feasible for "
        "the whole cone; max_tilt: the largest feasible ring tilt at every position",
    )
    orientation: Orientation = Field(
        default=[0.0, 0.0, 0.0], description="XYZ Euler [rad] (kind constant)"
    )
    half_angle: float = Field(
        default=0.3,
        ge=0.0,
        le=1.4,
        allow_inf_nan=False,
        description="largest tilt of the cone [rad]",
    )
    yaws: Annotated[list[Angle], Field(min_length=1, max_length=36)] = Field(
        default=[0.0], description="yaw angles about the tilted platform axis [rad]"
    )
    rings: int = Field(default=3, ge=1, le=90, description="tilt levels above 0")
    azimuths: int = Field(default=8, ge=1, le=360, description="tilt directions per ring")

    @property
    def n_orientations(self) -> int:
        return 1 if self.kind == "constant" else len(self.yaws) * (1 + self.rings * self.azimuths)

    @field_validator("azimuths")
    @classmethod
    def _bounded_set(cls, azimuths: int, info: ValidationInfo) -> int:
        yaws, rings = info.data.get("yaws") or [0.0], info.data.get("rings") or 1
        k = len(yaws) * (1 + rings * azimuths)
        if info.data.get("kind") != "constant" and k > MAX_ORIENTATIONS:
            raise ValueError(
                f"len(yaws) · (1 + rings · azimuths) = {k} orientations > {MAX_ORIENTATIONS}"
            )
        return azimuths


class WorkspaceResponse(BaseModel):
    status: Literal["complete", "cancelled"]
    kind: str
    shape: list[int]
    n_points: int
    feasible_fraction: float
    feasible_volume: float | None = Field(description="[m³] (grids)")
    feasible_area: float | None = Field(description="[m²] (slices)")
    lp_fallbacks: int
    elapsed_s: float
    points: list[list[float]] | None = None
    feasible: list[bool] | None = None
    margin: list[float | None] | None = Field(
        default=None, description="[N] largest uniform slack; null = ±inf (closure / no solution)"
    )
    plot_png_base64: str | None = Field(default=None, description="PNG when plot=true")
    interference_margin: float | None = Field(
        default=None, description="[m] the margin of the clear layer (null: interference off)"
    )
    clear_fraction: float | None = Field(
        default=None, description="clear points / evaluated points (interference)"
    )
    feasible_and_clear_fraction: float | None = Field(
        default=None, description="wrench-feasible and clear points / evaluated points"
    )
    clear: list[bool] | None = Field(
        default=None,
        description="per point: no clearance below interference_margin (with orientations: at "
        "every one for orientation_mode 'all', at one at least for 'any')",
    )
    feasible_and_clear: list[bool] | None = Field(
        default=None,
        description="per point: wrench-feasible and clear (at the same orientation for 'any')",
    )
    worst_clearance: list[float | None] | None = Field(
        default=None,
        description="[m] per point, the smallest clearance of any pair: exact where it is below "
        "interference_margin, a lower bound (bounding spheres) above it — the clear verdict is "
        "exact either way; over orientations the minimum ('all') or the maximum ('any'); "
        "null = nothing to check",
    )


class OrientationWorkspaceResponse(WorkspaceResponse):
    """A WorkspaceResponse (feasible = for every orientation of the set; margin = the worst over
    it) plus the set and the largest feasible tilt at every point."""

    orientation_kind: Literal["constant", "total", "max_tilt"]
    n_orientations: int
    n_poses: int = Field(description="points × orientations evaluated")
    tilt_angles: list[float] = Field(description="[rad] tilt of each ring (0 first)")
    tilt_reached_fraction: list[float] = Field(
        description="per ring: fraction of the points whose cone up to that tilt is feasible"
    )
    max_tilt: list[float | None] | None = Field(
        default=None, description="[rad] per point; null = not even the upright platform"
    )
    max_clear_tilt: list[float | None] | None = Field(
        default=None,
        description="[rad] per point (interference): the largest ring tilt whose whole cone is "
        "feasible and clear; null = not even the upright platform. In this map clear means "
        "clear at every orientation of the set",
    )
