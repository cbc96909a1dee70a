"""Shared wire types: vectors, poses, errors, statuses.

Units are SI (m, rad, N, N·m, kg, s). A pose on the wire is ``[x, y, z, φx, φy, φz]`` with
XYZ Euler angles, R = Rz·Ry·Rx. A wrench is ``[fx, fy, fz, mx, my, mz]`` in the base frame.
Every bound on a physical magnitude comes from :mod:`api_schemas.limits`.

Numbers in answers are always finite: a value the service cannot compute is either typed
``float | None`` (null = undefined, documented on the field) or turns the whole answer into a
status (distributions: ``action: "emergency_stop"``); NaN is never sent as null where the schema
says number.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from api_schemas.limits import (
    MAX_ACCELERATION,
    MAX_ANGLE,
    MAX_CABLE_RATE,
    MAX_CABLES,
    MAX_POSITION,
    MAX_TENSION,
    MAX_TORQUE,
    MAX_TWIST,
    MAX_WRENCH,
)


def bounded(limit: float) -> Any:
    """A finite float in [−limit, limit] (pydantic field constraint)."""
    return Field(allow_inf_nan=False, ge=-limit, le=limit)


FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
Vector6 = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]
Coordinate = Annotated[float, bounded(MAX_POSITION)]  # [m]
Tension = Annotated[float, bounded(MAX_TENSION)]  # [N]
Torque = Annotated[float, bounded(MAX_TORQUE)]  # [N·m]
CableRate = Annotated[float, bounded(MAX_CABLE_RATE)]  # [m/s]
Point3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3)]  # [m]


def _angles_in_range(pose: list[float]) -> list[float]:
    if any(abs(a) > MAX_ANGLE for a in pose[3:]):
        raise ValueError("orientation angles must lie in [-2π, 2π] rad")
    return pose


Pose = Annotated[
    list[Annotated[float, bounded(MAX_POSITION)]],
    Field(
        min_length=6,
        max_length=6,
        description=f"[x, y, z] m (|.| ≤ {MAX_POSITION:g}), [φx, φy, φz] rad (|.| ≤ 2π), "
        "R = Rz·Ry·Rx",
    ),
    AfterValidator(_angles_in_range),
]
Wrench = Annotated[
    list[Annotated[float, bounded(MAX_WRENCH)]],
    Field(
        min_length=6,
        max_length=6,
        description=f"[fx, fy, fz] N, [mx, my, mz] N·m, base frame, |.| ≤ {MAX_WRENCH:g}",
    ),
]
Direction = Annotated[
    tuple[Annotated[float, bounded(MAX_WRENCH)], ...],
    Field(
        min_length=6,
        max_length=6,
        description="SOTDA probe direction δw = [fx, fy, fz] N, [mx, my, mz] N·m (twist space "
        f"for the objective), |.| ≤ {MAX_WRENCH:g}, not all zero",
    ),
]
#: the default SOTDA direction: one immutable object, so validation shares it instead of
#: deep-copying a list per request, and the kernel finds its probe for it cached by identity
SOTDA_DIRECTION: tuple[float, ...] = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
Twist = Annotated[
    list[Annotated[float, bounded(MAX_TWIST)]],
    Field(min_length=6, max_length=6, description=f"[ṗ m/s, ω rad/s], |.| ≤ {MAX_TWIST:g}"),
]
Acceleration = Annotated[
    list[Annotated[float, bounded(MAX_ACCELERATION)]],
    Field(
        min_length=6, max_length=6, description=f"[p̈ m/s², ω̇ rad/s²], |.| ≤ {MAX_ACCELERATION:g}"
    ),
]
Tensions = Annotated[
    list[Tension],
    Field(min_length=1, max_length=MAX_CABLES, description=f"(m,) [N], |.| ≤ {MAX_TENSION:g}"),
]
Torques = Annotated[
    list[Torque],
    Field(min_length=1, max_length=MAX_CABLES, description=f"(m,) [N·m], |.| ≤ {MAX_TORQUE:g}"),
]
CableRates = Annotated[
    list[CableRate],
    Field(min_length=1, max_length=MAX_CABLES, description=f"(m,) [m/s], |.| ≤ {MAX_CABLE_RATE:g}"),
]
Lengths = Annotated[
    list[Coordinate],
    Field(min_length=1, max_length=MAX_CABLES, description=f"(m,) [m], |.| ≤ {MAX_POSITION:g}"),
]
Matrix = list[list[float]]
GeometricModel = Literal["I", "II"]
#: the description of every request's ``model`` field (None: the robot's own)
OWN_MODEL = (
    "geometric model: I (point exits) or II (swivel pulleys); default: the robot's own "
    "(II when its definition has pulleys, else I), named in the answer"
)
#: self-calibration models (solvers.estimation.calibration.CalibrationModel: M1 point exits,
#: M2 swivel pulleys, M3 pulleys + cable elasticity)
CalibrationModelName = Literal["M1", "M2", "M3"]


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
    request_id: str | None = Field(
        default=None,
        description="500 answers: the id under which the error was logged (also "
        "the X-Request-ID header)",
    )


class Health(BaseModel):
    status: Literal["ok", "not_ready"]
    version: str
    detail: dict[str, str] = Field(default_factory=dict)
