"""Websocket control-stream messages (``/api/v1/robots/{id}/stream``).

One :class:`StreamMessage` per control cycle, one reply per message carrying the same ``seq``:
a :class:`StreamReply` or, for a malformed or out-of-range message, a :class:`StreamErrorReply`
(the stream goes on). Encoding: JSON text frames, or msgpack binary frames (same field names),
negotiated at connect with the subprotocol ``cdpr.v1.json`` / ``cdpr.v1.msgpack`` or the query
parameter ``?encoding=json|msgpack``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from api_schemas.common import (
    Acceleration,
    Direction,
    GeometricModel,
    Pose,
    Twist,
    WireModel,
    Wrench,
)

#: close codes of a refused stream (accepted, then closed at once with a reason)
CLOSE_POLICY = 1008  # bad or missing token, cross-origin page, invalid session parameter
CLOSE_UNKNOWN_ROBOT = 4404  # no robot with that id
CLOSE_INTERNAL_ERROR = 1011  # the server failed while opening the stream (logged)
#: close codes of an open stream
CLOSE_NORMAL = 1000  # the client closed the stream
CLOSE_REVOKED = 4401  # the stream's token was revoked or rotated: closed before the next reply
#: close code of a running stream whose client left its replies unread: it held the
#: per-connection in-flight limit of unread replies for the slow-reader timeout
CLOSE_SLOW_READER = 4408
SUBPROTOCOL_JSON = "cdpr.v1.json"
SUBPROTOCOL_MSGPACK = "cdpr.v1.msgpack"
Encoding = Literal["json", "msgpack"]

#: the closed sets of the stream's fields (the AsyncAPI document's enums; the tests hold the
#: solver's statuses, the server's error codes and its stream methods to them)
REPLY_STATUSES = (
    "feasible",
    "degenerate",
    "out_of_bounds",
    "infeasible",
    "singular",
    "unstable",
    "solver_error",
    "interference",
)
ERROR_STATUSES = ("malformed", "invalid_input", "internal_error")
ACTIONS = ("none", "emergency_stop")
STREAM_METHODS = (
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_corners",
    "intermediate",
)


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
    direction: Direction | None = Field(default=None, description="SOTDA direction d")
    model: GeometricModel | None = None


class StreamReply(BaseModel):
    """Tensions for one cycle, under the reply rule of every tension answer: only a reply with
    ``action: "none"`` (status feasible or degenerate) carries ``tensions`` and
    ``motor_torques``, inside [t_min, t_max] exactly; any other reply (infeasible, singular,
    unstable, solver_error — a non-finite result is a solver_error — and interference, when
    the stream checks clearances) has them null (msgpack: nil) and ``action:
    "emergency_stop"``, with the informative solution, if any, in ``diagnostic_tensions``."""

    # ``model_changed`` is a wire name; pydantic < 2.10 reserves the ``model_`` prefix
    model_config = ConfigDict(protected_namespaces=())

    seq: int
    tensions: list[float] | None = Field(
        description="[N] the command; null unless action is 'none'"
    )
    motor_torques: list[float] | None = Field(
        description="[N·m] motor side, the command; null unless action is 'none'"
    )
    diagnostic_tensions: list[float] | None = Field(
        default=None,
        description="[N] not a command: the informative solution of an "
        "infeasible, out_of_bounds or unstable reply; else null",
    )
    status: str
    feasible: bool
    action: str = Field(description="'none' or 'emergency_stop'")
    compute_us: float = Field(description="server compute time for this message [µs]")
    message: str | None = Field(default=None, description="why, for a solver_error")
    model: str | None = Field(
        default=None,
        description="the model that computed it: '<robot id>@<robot version>"
        "+p<payload version>' (p0: no payload)",
    )
    model_changed: bool = Field(
        default=False,
        description="true on the first reply computed with a new model "
        "(payload set, calibration applied, rollback)",
    )
    clearance: float | None = Field(
        default=None,
        description="with ?check_interference=true: the pose's worst clearance [m]; "
        "status interference (action emergency_stop, no tensions) when below the margin",
    )
    clearance_pair: str | None = Field(
        default=None, description="with ?check_interference=true: the worst clearance's pair"
    )
    geometric_model: GeometricModel | None = Field(
        default=None,
        description="on the first reply and on each model_changed one: the "
        "geometric model of the session (the robot's own unless the "
        "stream was opened with ?model=)",
    )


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
