"""Wire types of the model lifecycle: payload versions, applied calibrations, rollbacks,
version diffs and the active model (``/robots/{id}/payload``, ``…/calibrations/{cid}/apply``,
``…/rollback``, ``…/versions/{a}/diff/{b}``, ``…/model``)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, Field, model_validator

from api_schemas.common import GeometricModel, Point3, WireModel, bounded
from api_schemas.limits import MAX_INERTIA, MAX_MASS
from api_schemas.robots import RobotDetail

Vector3 = list[float]
#: one row of an inertia matrix, 3 finite values in [−MAX_INERTIA, MAX_INERTIA] [kg·m²]
InertiaRow = Annotated[
    list[Annotated[float, bounded(MAX_INERTIA)]], Field(min_length=3, max_length=3)
]


class PayloadEstimate(WireModel):
    """An estimator's output: the total moving mass and its CoM (POST …/estimation/payload)."""

    mass: float = Field(gt=0, le=MAX_MASS, description="total mass the cables carry [kg]")
    com: Point3 = Field(description="total CoM in F_p [m]")


class PayloadSetRequest(WireModel):
    """Set the current payload: by hand (``mass``, ``com``, ``inertia``: what the platform
    carries, added to the nominal platform) or from an ``estimate`` of the total."""

    mass: float | None = Field(default=None, ge=0, le=MAX_MASS, description="payload mass [kg]")
    com: Point3 | None = Field(default=None, description="payload CoM in F_p [m] (default: origin)")
    inertia: list[InertiaRow] | None = Field(
        default=None,
        min_length=3,
        max_length=3,
        description="payload inertia about its CoM in F_p (3×3) [kg·m²] (default: point mass)",
    )
    estimate: PayloadEstimate | None = None
    reason: str = Field(default="", max_length=500, description="why (kept in the history)")
    expected_version: int | None = Field(
        default=None, ge=0, description="the current payload version you saw (409 if moved)"
    )

    @model_validator(mode="after")
    def _one_source(self) -> PayloadSetRequest:
        if (self.mass is None) == (self.estimate is None):
            raise ValueError("give exactly one of mass or estimate")
        return self


class PayloadOut(BaseModel):
    robot_id: str
    version: int = Field(description="payload version (1, 2, …)")
    mass: float = Field(description="[kg]")
    com: Vector3 = Field(description="[m] in F_p")
    inertia: list[Vector3] = Field(description="[kg·m²] about its CoM in F_p")
    created_at: str
    provenance: dict[str, Any]


class PayloadVersions(BaseModel):
    versions: list[PayloadOut]


class ActiveModelOut(BaseModel):
    """What computes this robot's answers now."""

    tag: str = Field(description="'<id>@<robot version>+p<payload version>' (p0: none)")
    robot_version: int
    payload_version: int
    payload: PayloadOut | None
    total_mass: float = Field(description="platform + payload [kg]")
    total_com: Vector3 = Field(description="[m] in F_p")
    geometric_model: GeometricModel = Field(
        description="the robot's own geometric model, the default of every answer: II when "
        "its definition has swivel pulleys, else I"
    )


class ApplyCalibrationRequest(WireModel):
    """Each override names the one check it lifts; no override lifts a non-finite result."""

    allow_not_converged: bool = Field(
        default=False,
        description="apply a calibration whose status is 'stationary' (residual "
        "above what its encoder noise explains) or 'max_iterations'",
    )
    allow_poorly_determined: bool = Field(
        default=False,
        description="apply although some exit-point coordinates are poorly "
        "determined (identifiability report)",
    )
    allow_version_change: bool = Field(
        default=False,
        description="apply although the robot has a newer version than the one calibrated",
    )
    reason: str = Field(default="", max_length=500)


class VersionChange(BaseModel):
    field: str = Field(description="dotted path in the definition, e.g. cables[2].exit_point[0]")
    from_: Any = Field(alias="from")
    to: Any
    delta: float | None = None
    delta_mm: float | None = Field(default=None, description="lengths: the change in mm")

    model_config = {"populate_by_name": True}


class VersionDiff(BaseModel):
    robot_id: str
    from_version: int
    to_version: int
    changes: list[VersionChange]


class ApplyCalibrationResponse(BaseModel):
    robot: RobotDetail
    changes: list[VersionChange]


class RollbackRequest(WireModel):
    to_version: int = Field(ge=1)
    reason: str = Field(default="", max_length=500)


__all__ = [
    "ActiveModelOut",
    "ApplyCalibrationRequest",
    "ApplyCalibrationResponse",
    "PayloadEstimate",
    "PayloadOut",
    "PayloadSetRequest",
    "PayloadVersions",
    "RollbackRequest",
    "VersionChange",
    "VersionDiff",
]
