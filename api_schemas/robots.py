"""Robot registry wire types."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field, model_validator

from api_schemas.common import WireModel

RobotId = str
RobotFileFormat = Literal["json", "yaml"]
ROBOT_ID_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"


class RobotDefinitionUpload(WireModel):
    """A robot-definition file (format ``cdpr-robot`` v1), either parsed (``definition``) or as
    text (``text`` with ``format`` 'json' or 'yaml'). Exactly one of the two."""

    definition: dict[str, Any] | None = Field(default=None, description="parsed definition mapping")
    text: str | None = Field(default=None, max_length=1_000_000, description="JSON or YAML text")
    format: RobotFileFormat = "json"

    @model_validator(mode="after")
    def _one_source(self) -> RobotDefinitionUpload:
        if (self.definition is None) == (self.text is None):
            raise ValueError("give exactly one of 'definition' or 'text'")
        return self


class RobotCreateRequest(RobotDefinitionUpload):
    id: str | None = Field(
        default=None,
        pattern=ROBOT_ID_PATTERN,
        description="registry id; default: the definition's name (lower-cased)",
    )


class RobotUpdateRequest(RobotDefinitionUpload):
    expected_version: int | None = Field(
        default=None,
        ge=1,
        description="the version being replaced (optimistic concurrency; or the If-Match header)",
    )


class RobotSummary(BaseModel):
    id: str
    name: str
    version: int
    kind: str
    dof: int
    motion: str = Field(
        default="spatial", description="spatial (6 DoF) | point_mass (x, y, z) | planar (x, y, θ)"
    )
    cable_model: Literal["straight", "catenary"] = Field(
        default="straight",
        description="straight (massless) or catenary (sagging cables of "
        "linear mass cable_material.linear_mass [kg/m]): what /distribute computes with",
    )
    cables: int
    redundancy: int
    preset: bool = Field(description="built-in, read-only")
    created_at: str = Field(description="ISO 8601, UTC")
    provenance: dict[str, Any] = Field(default_factory=dict)
    warnings: list[str] = Field(
        default_factory=list,
        description="what the definition check accepted but found suspicious at the home pose "
        "(crossing cables: a wrong pairing of exit and platform points?, a nearly "
        "singular W, a home pose no tensions within the limits can hold)",
    )


class RobotCapability(BaseModel):
    """One row of the capability table for this robot: a capability, the surfaces it names
    (routes below /api/v1/robots/{id}, the stream, Python names), whether it is served, and
    the reason of a refusal (or which methods of a served capability are refused)."""

    capability: str
    surfaces: list[str]
    served: bool
    reason: str | None = None
    methods: list[str] | None = Field(
        default=None,
        description="distribute and stream only: the tension-selection methods "
        "this robot is served (the others are refused 422, or at the stream's open)",
    )


class RobotDetail(RobotSummary):
    definition: dict[str, Any]
    home_pose: list[float]
    reference_poses: dict[str, list[float]]
    capabilities: list[RobotCapability] = Field(
        default_factory=list,
        description="what this robot can be asked: every capability, "
        "served or refused (422 unsupported) with the reason",
    )


class RobotList(BaseModel):
    robots: list[RobotSummary]


class RobotVersions(BaseModel):
    id: str
    versions: list[RobotSummary]


class Deleted(BaseModel):
    id: str
    deleted: Literal[True] = True
