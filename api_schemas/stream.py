"""Websocket control-stream messages (``/api/v1/robots/{id}/stream``).

One :class:`StreamMessage` per control cycle, one reply per message carrying the same ``seq``:
a :class:`StreamReply` or, for a malformed or out-of-range message, a :class:`StreamErrorReply`
(the stream goes on). Encoding: JSON text frames, or msgpack binary frames (same field names),
negotiated at connect with the subprotocol ``cdpr.v1.json`` / ``cdpr.v1.msgpack`` or the query
parameter ``?encoding=json|msgpack``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from api_schemas.common import Acceleration, GeometricModel, Pose, Twist, Vector6, WireModel, Wrench

#: close codes of a refused stream (accepted, then closed at once with a reason)
CLOSE_POLICY = 1008  # bad or missing token, cross-origin page, invalid session parameter
CLOSE_UNKNOWN_ROBOT = 4404  # no robot with that id
CLOSE_INTERNAL_ERROR = 1011  # the server failed while opening the stream (logged)
#: close code of a running stream whose client left its replies unread: it held the
#: per-connection in-flight limit of unread replies for the slow-reader timeout
CLOSE_SLOW_READER = 4408
SUBPROTOCOL_JSON = "cdpr.v1.json"
SUBPROTOCOL_MSGPACK = "cdpr.v1.msgpack"
Encoding = Literal["json", "msgpack"]


class StreamMessage(WireModel):
    """The controller's state for one cycle."""

    seq: int = Field(ge=0, le=2**63 - 1, description="sequence number, echoed in the reply")
    pose: Pose
    twist: Twist | None = Field(default=None, description="[ṗ m/s, ω rad/s]")
    acceleration: Acceleration | None = Field(default=None, description="[p̈ m/s², ω̇ rad/s²]")
    external_wrench: Wrench | None = Field(default=None, description="w_e [N, N·m]")
    controller_force: Wrench | None = Field(default=None, description="f_c [N, N·m]")
    method: str | None = Field(default=None, description="distribution method (default: session's)")
    nu: float | None = Field(default=None, ge=0.0, lt=1.0, description="ν for the IS method")
    direction: Vector6 | None = Field(default=None, description="SOTDA direction d")
    model: GeometricModel | None = None


class StreamReply(BaseModel):
    """Tensions for one cycle. ``action`` is ``emergency_stop`` whenever they cannot be applied
    (infeasible, singular, solver_error, …); non-finite results are sent as zeros with
    ``status: "solver_error"``, never as null."""

    seq: int
    tensions: list[float] = Field(description="[N]")
    motor_torques: list[float] = Field(description="[N·m], motor side")
    status: str
    feasible: bool
    action: str = Field(description="'none' or 'emergency_stop'")
    compute_us: float = Field(description="server compute time for this message [µs]")
    message: str | None = Field(default=None, description="why, for a solver_error")
    model: str | None = Field(
        default=None, description="the model that computed it: '<robot id>@<robot version>"
                                  "+p<payload version>' (p0: no payload)")
    model_changed: bool = Field(
        default=False, description="true on the first reply computed with a new model "
                                   "(payload set, calibration applied, rollback)")


class StreamError(BaseModel):
    code: str
    message: str
    field: str | None = None


class StreamErrorReply(BaseModel):
    """A message that could not be answered with tensions (malformed, invalid, internal error):
    ``status`` is the error code and ``action`` always ``emergency_stop``."""

    seq: int | None
    status: str = Field(description="= error.code: malformed | invalid_input | internal_error")
    feasible: bool = False
    action: Literal["emergency_stop"] = "emergency_stop"
    error: StreamError
