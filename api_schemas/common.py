"""Shared wire types: vectors, poses, errors, statuses.

Units are SI (m, rad, N, N·m, kg, s). A pose on the wire is ``[x, y, z, φx, φy, φz]`` with
XYZ Euler angles, R = Rz·Ry·Rx. A wrench is ``[fx, fy, fz, mx, my, mz]`` in the base frame.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
Vector6 = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]
def _angles_in_range(pose: list[float]) -> list[float]:
    if any(abs(a) > 2 * math.pi for a in pose[3:]):
        raise ValueError("orientation angles must lie in [-2π, 2π] rad")
    return pose


Pose = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False, ge=-1e4, le=1e4)]],
    Field(min_length=6, max_length=6,
          description="[x, y, z] m (|.| ≤ 1e4), [φx, φy, φz] rad (|.| ≤ 2π), R = Rz·Ry·Rx"),
    AfterValidator(_angles_in_range),
]
Wrench = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False, ge=-1e7, le=1e7)]],
    Field(min_length=6, max_length=6, description="[fx, fy, fz] N, [mx, my, mz] N·m, base frame"),
]
Twist = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False, ge=-1e3, le=1e3)]],
    Field(min_length=6, max_length=6, description="[ṗ m/s, ω rad/s], |.| ≤ 1e3"),
]
Acceleration = Annotated[
    list[Annotated[float, Field(allow_inf_nan=False, ge=-1e5, le=1e5)]],
    Field(min_length=6, max_length=6, description="[p̈ m/s², ω̇ rad/s²], |.| ≤ 1e5"),
]
Matrix = list[list[float]]
GeometricModel = Literal["I", "II"]


class WireModel(BaseModel):
    """Base of every request: unknown fields are rejected (fail loudly)."""

    model_config = ConfigDict(extra="forbid")


class ErrorDetail(BaseModel):
    code: str = Field(description="machine-readable error code, e.g. 'invalid_input', 'not_found'")
    message: str
    field: str | None = Field(default=None, description="dotted path of the offending input")


class ErrorResponse(BaseModel):
    """Body of every 4xx/5xx answer."""

    error: ErrorDetail
    errors: list[ErrorDetail] = Field(default_factory=list, description="all validation errors")


class Health(BaseModel):
    status: Literal["ok", "not_ready"]
    version: str
    detail: dict[str, str] = Field(default_factory=dict)
