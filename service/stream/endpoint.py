"""Websocket control stream: ``/api/v1/robots/{robot_id}/stream``.

Protocol (see docs/service.md):

* Connect with the bearer token (``Authorization`` header, or ``?token=`` for clients that cannot
  set headers). Encoding: subprotocol ``cdpr.v1.json`` / ``cdpr.v1.msgpack`` or
  ``?encoding=json|msgpack`` (default JSON). Session defaults for ``method``, ``nu``, ``model``
  can be given as query parameters; a message may override them.
* One message per control cycle (:class:`api_schemas.StreamMessage`), one reply per message with
  the same ``seq`` (:class:`api_schemas.StreamReply`), or a :class:`api_schemas.StreamErrorReply`
  for a malformed / out-of-range message or an unexpected failure; the stream goes on. Every
  reply that does not carry applicable tensions says ``action: "emergency_stop"`` with a
  ``status`` and null ``tensions`` / ``motor_torques`` (the reply rule, service/convert.py
  ``reply_tensions``): error replies (status = the error code), solver failures
  (``solver_error``) and singular / infeasible / unstable physics (the solver's status, the
  informative solution in ``diagnostic_tensions``).
* Refusals (bad token, cross-origin page, unknown robot, bad ``nu`` / ``method`` / ``model`` /
  ``encoding``, a method that cannot serve this robot, e.g. a polygon method on a robot of
  redundancy above 4) accept the websocket and close it at once with the documented code and
  a reason (1008 policy / invalid parameter, 4404 unknown robot), so a client sees the code,
  not a bare HTTP 403. What is served is the capability table's (solvers/capabilities.py):
  the vertex methods run on the compiled kernel for spatial robots of redundancy 2, on the
  full path elsewhere while it enumerates at most ``STREAM_MAX_CANDIDATES`` vertex candidates
  C(m, r)·2^r per message, and are refused above it (spatial r = 4: 3360) with the reason and
  the per-message cost measured at open.
* One reader loop, sequential: each message is decoded, solved inline (tens of µs, never a job)
  and answered before the next is read, so replies are never reordered. Each connection has a
  bounded share (service/stream/flow.py): at most ``stream_max_in_flight`` replies held unread
  before its socket is no longer read, a close with 4408 for a client that stops reading, and
  a yield to the event loop between the frames of a backlog.
* ``?check_interference=true`` (and ``interference_margin`` [m], default 0): every reply
  also carries the pose's worst clearance and its pair (``clearance``, ``clearance_pair``);
  below the margin its status is ``interference`` with ``action: "emergency_stop"``, no
  tensions (the candidate in ``diagnostic_tensions``). Refused at open (1008, the reason)
  when the check's cost model (pairs × per-pair constant, solvers/interference/worst.py) is
  above its per-message budget.
* Per-stream state: a ``DistributionContext`` (warm starts, continuity along the path).
* Pre-warming (``stream_prewarm_us``, off by default): a control loop sends at a steady period,
  and after each idle gap the first solve runs on caches that the rest of the host cooled
  (measured: 3–4× its back-to-back cost). With the setting, the reader learns the stream's
  period and, that long before the next message is due, rehearses the last one (decode, the
  same solve on the same context, encode; the reply is discarded and the context's state left
  as it was), so the real message finds the code and the data warm. A message that arrives
  first cancels the rehearsal. The streams of one loop share their rehearsals (:data:`WARM`):
  a stream whose robot and method another stream answered or rehearsed less than the lead
  before skips its own, so N streams do not cost N extra solves per period, each in the
  middle of another stream's round trip.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections.abc import Callable, Hashable
from typing import Any

import msgpack
import numpy as np
import orjson
from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from pydantic import ValidationError

from api_schemas.interference import MAX_MARGIN
from api_schemas.limits import MAX_ANGLE, MAX_POSITION, MAX_WRENCH
from api_schemas.stream import (
    CLOSE_INTERNAL_ERROR,
    CLOSE_POLICY,
    CLOSE_SLOW_READER,
    CLOSE_UNKNOWN_ROBOT,
    SUBPROTOCOL_JSON,
    SUBPROTOCOL_MSGPACK,
    StreamMessage,
)
from models.errors import CdprError, InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel
from service.convert import reply_tensions, safe_tensions
from service.errors import ServiceError, is_solver_failure, loc_to_field
from service.registry import RegistryError, RobotNotFound
from service.security.auth import (
    REVOKED_CLOSE_CODE,
    REVOKED_REASON,
    StreamAccess,
    authorize_stream,
    security_of,
)
from service.settings import STREAM_METHODS, is_loopback
from service.state import AppState
from service.stream.flow import (
    Cadence,
    FlowLimits,
    Outbox,
    Share,
    WarmMarks,
    backlog,
    bound_buffers,
    protocol_of,
)
from solvers.capabilities import require, stream_method_refusal
from solvers.interference.worst import check_pose, check_refusal
from solvers.tension import (
    DEFAULT_DIRECTION,
    DistributionContext,
    Method,
    StreamSolver,
    distribute,
)

log = logging.getLogger("cdpr.stream")

#: the methods a stream serves: those with a bounded per-message cost (service/settings.py);
#: the iterative and dense ones (QP, LP, sotda_exact, sotda_grid) are REST-only
_METHODS: dict[str, Method] = {m.value: m for m in Method if m.value in STREAM_METHODS}
_FIELDS = frozenset(StreamMessage.model_fields)
_FAST_KEYS = frozenset({"seq", "pose", "external_wrench", "controller_force"})
_SEQ_MAX = 2**63 - 1
_DEFAULT_FLOW = FlowLimits()
INTERFERENCE = "interference"  # the reply status of a pose below the interference margin
#: the solves this process's event loop ran lately, shared by its streams' rehearsals (one
#: loop per process answers streams: the HTTP app's or the stream plane's)
WARM = WarmMarks()


def _json_loads(frame: str | bytes) -> Any:
    """orjson (≈ 5× faster) with the standard library's semantics where they differ: orjson
    turns integers beyond 64 bits into floats and rejects NaN/Infinity literals, so those
    frames are decoded again by :func:`json.loads` (and then refused by the schema)."""
    try:
        raw = orjson.loads(frame)
    except orjson.JSONDecodeError:
        return json.loads(frame)
    if type(raw) is dict and type(raw.get("seq")) is float:
        return json.loads(frame)
    return raw


def _vec6(v: Any, lim: float) -> bool:
    """A list of 6 plain int/float in [−lim, lim] (so finite): what the schema accepts."""
    if type(v) is not list or len(v) != 6:
        return False
    for x in v:
        tx = type(x)
        if (tx is not float and tx is not int) or not -lim <= x <= lim:
            return False
    return True


def _fast_fields(raw: Any) -> tuple[int, Any, Any, Any] | None:
    """(seq, pose, external_wrench, controller_force) when ``raw`` is a plain message the
    schema certainly accepts (seq, pose, optional wrenches, other fields absent or null);
    None: let :class:`StreamMessage` decide (and produce the precise error)."""
    if type(raw) is not dict:
        return None
    if not raw.keys() <= _FAST_KEYS:  # one C-level check for the usual message
        for k, v in raw.items():
            if k not in _FAST_KEYS and (v is not None or k not in _FIELDS):
                return None
    seq = raw.get("seq")
    if type(seq) is not int or not 0 <= seq <= _SEQ_MAX:
        return None
    pose: Any = raw.get("pose")
    if not _vec6(pose, MAX_POSITION):
        return None
    if abs(pose[3]) > MAX_ANGLE or abs(pose[4]) > MAX_ANGLE or abs(pose[5]) > MAX_ANGLE:
        return None
    we = raw.get("external_wrench")
    if we is not None and not _vec6(we, MAX_WRENCH):
        return None
    fc = raw.get("controller_force")
    if fc is not None and not _vec6(fc, MAX_WRENCH):
        return None
    return seq, pose, we, fc


#: why a robot with catenary cables has no stream: its distribution is a fixed point over m
#: catenaries and distributions (bench/bench_catenary.py: tens of ms per message here, some
#: 100× a straight solve), beyond a control cycle (under 120 bytes: a close reason)
SAG_REFUSAL = (
    "catenary cables cost tens of ms per message, beyond a control cycle: use POST /distribute"
)


class _BadMessage(Exception):
    def __init__(self, code: str, message: str, field: str | None) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.field = field


class StreamSession:
    """State and per-message computation of one stream (no I/O here; unit-testable)."""

    def __init__(
        self,
        state: AppState,
        robot_id: str,
        encoding: str,
        method: str,
        nu: float,
        model: GeometricModel | None,
        pin: tuple[int | None, int | None] = (None, None),
        interference: tuple[bool, float] = (False, 0.0),
    ) -> None:
        # the active model (newest robot version + current payload), or the pinned versions
        # (RobotNotFound when one is gone: the stream is refused with 4404)
        self.models = state.models
        self.pinned = pin != (None, None)
        self._generation = state.models.generation  # read before the model: no change missed
        self.active = state.models.pinned(robot_id, *pin)
        self.tag = self.active.tag
        self.robot = self.active.robot
        if self.robot.sags:
            raise UnsupportedError(SAG_REFUSAL, field="cable_model")
        self.robot_id = robot_id
        self.encoding = encoding
        self.method = self._method(method)
        self.nu = nu
        # None: the robot's own geometric model (II with pulleys), followed across versions
        self.requested_model = model
        self.model: GeometricModel = model or self.robot.own_model
        self._announce = True  # the first reply names the geometric model
        self.direction = DEFAULT_DIRECTION
        require("stream", self.robot)  # the capability table: refused at open, with the reason
        self.context = DistributionContext(self.robot)
        warmup_stream(self.robot, self.method, nu, self.model, self.context)
        refused = stream_method_refusal(self.method.value, self.robot.motion, self.robot.redundancy)
        if refused is not None:  # past the full path's bound: the reason and what it costs
            cost = full_path_cost(self.robot, self.method, nu, self.model, self.context)
            raise UnsupportedError(f"{refused}, measured {1e3 * cost:.1f} ms", field="method")
        self.solver = StreamSolver(self.robot, self.context)
        # the optional per-message interference check (?check_interference=true): refused at
        # open when its cost model is above the per-message budget (solvers/interference/worst.py)
        self.check_interference, self.interference_margin = interference
        if self.check_interference:
            why = check_refusal(self.robot)
            if why is not None:
                raise UnsupportedError(why, field="check_interference")
            check_pose(self.robot, self.robot.home_pose, model=self.model)  # warm
        self._cycle_pose: Any = None  # the pose and geometric model of the message being solved
        self._cycle_model: GeometricModel = self.model
        self._packer = msgpack.Packer(use_bin_type=True)
        self.deadline_s = state.settings.stream_deadline_us * 1e-6
        # lock-free per-message figures (service/stream/metrics.py)
        self._cycles = state.metrics.stream_cycles.series(robot_id, encoding, self.deadline_s)
        self._errors = state.metrics.stream_errors
        self.messages = 0
        self._last: tuple[int, Any, Any, Any] | None = None  # the last plain message's fields
        self._last_frame: str | bytes | None = None
        self.rehearsals = 0

    @staticmethod
    def _method(name: str) -> Method:
        try:
            return _METHODS[name]
        except KeyError:
            known = name in {m.value for m in Method}
            why = (
                f"method '{name}' has no bounded per-message cost and is not served on "
                "the stream (use POST …/distribute)"
                if known
                else f"unknown method '{name}'"
            )
            raise _BadMessage(
                "invalid_input", f"{why}; stream methods: {sorted(_METHODS)}", "method"
            ) from None

    def _follow_model(self) -> bool:
        """At a message boundary, once :attr:`ModelState.generation` moved (a model was set
        here, or service/stream/model_watch.py found one moved in the database): switch to a new
        active
        model (payload set, calibration applied, rollback) unless pinned; True when this message
        is the first one computed with it (its reply announces ``model_changed``)."""
        self._generation = self.models.generation  # before the read: a later change is seen
        if self.pinned:
            return False
        try:
            active = self.models.active(self.robot_id)
        except RegistryError:  # the robot was deleted under a running stream: keep its model
            return False
        if active.tag == self.tag:
            return False
        self.active = active
        self.tag = active.tag
        self.robot = active.robot
        self.model = self.requested_model or self.robot.own_model
        self.context = DistributionContext(self.robot)
        warmup_stream(self.robot, self.method, self.nu, self.model, self.context)
        self.solver = StreamSolver(self.robot, self.context)
        log.info("stream follows a new model", extra={"robot": self.robot_id, "model": active.tag})
        return True

    # -- codec ----------------------------------------------------------------------------
    def decode(self, frame: str | bytes) -> Any:
        try:
            if isinstance(frame, bytes) and self.encoding == "msgpack":
                return msgpack.unpackb(frame, raw=False)
            return _json_loads(frame)
        except Exception as exc:
            raise _BadMessage("malformed", f"cannot decode the message: {exc}", None) from None

    def encode(self, obj: dict[str, Any]) -> str | bytes:
        if self.encoding == "msgpack":
            return self._packer.pack(obj)
        try:
            return orjson.dumps(obj).decode()  # the replies hold finite floats only
        except TypeError:  # an echoed seq beyond 64 bits (error replies): the slow encoder
            return json.dumps(obj, separators=(",", ":"))

    # -- one cycle ------------------------------------------------------------------------
    def handle(self, frame: str | bytes) -> str | bytes:
        """Decode, solve and encode the reply for one message (always returns a reply)."""
        t0 = time.perf_counter()
        seq: int | None = None
        self._last = None  # set again by a message that takes the lean path
        try:
            raw = self.decode(frame)
            if type(raw) is dict:
                s = raw.get("seq")
                seq = s if type(s) is int else None  # not bool (an int subclass)
            changed = self.models.generation != self._generation and self._follow_model()
            if self.robot.sags:  # followed to a version with sagging cables
                raise _BadMessage("invalid_input", SAG_REFUSAL, "cable_model")
            reply = self._solve(raw, t0)
            if self.check_interference:
                self._check(reply, t0)
            if changed:
                reply["model_changed"] = True
            if changed or self._announce:  # once, not per cycle
                reply["geometric_model"] = self.model
                self._announce = False
        except _BadMessage as exc:
            reply = self._error(seq, exc.code, exc.message, exc.field)
        except CdprError as exc:
            reply = self._error(seq, "invalid_input", exc.message, exc.field)
        except Exception as exc:  # never let one message kill the stream
            log.exception("stream message failed", extra={"robot": self.robot_id, "seq": seq})
            if is_solver_failure(exc) and seq is not None:
                reply = self._solver_failure(seq, exc, t0)
            else:
                reply = self._error(seq, "internal_error", "internal error", None)
        self._cycles.record(time.perf_counter() - t0)
        self.messages += 1
        self._last_frame = frame
        return self.encode(reply)

    def rehearse(self) -> bool:
        """Run the last plain message's cycle again without answering it: decode its frame,
        the same lean solve on the same context, encode the reply, discard it. The context's
        state is restored (the tensions continuity follows stay those of the real message;
        the same inputs give the same numbers), no metric counts it. False (nothing done) when
        the last message did not take the lean path."""
        last, frame = self._last, self._last_frame
        if last is None or frame is None:
            return False
        t0 = time.perf_counter()
        ctx = self.context
        previous = ctx.previous
        try:
            _fast_fields(self.decode(frame))
            r = self.solver.solve(
                last[1], last[2], last[3], self.method, self.nu, self.direction, self.model
            )
            if r is not None:
                self.encode(
                    self._reply(
                        last[0],
                        r.tensions,
                        r.motor_torques,
                        r.status,
                        r.feasible,
                        r.action,
                        t0,
                        r.diagnostic_tensions,
                    )
                )
        except Exception:  # a rehearsal never fails a stream: stop rehearsing this one
            log.debug("stream rehearsal failed", exc_info=True)
            self._last = None
            return False
        finally:
            ctx.previous = previous
        self.rehearsals += 1
        return True

    def _error(self, seq: int | None, code: str, message: str, field: str | None) -> dict[str, Any]:
        """An error reply: no tensions to apply, so ``action: "emergency_stop"``."""
        self._errors.labels(self.robot_id, code).inc()
        return {
            "seq": seq,
            "status": code,
            "feasible": False,
            "action": "emergency_stop",
            "error": {"code": code, "message": message, "field": field},
        }

    def _solver_failure(self, seq: int, exc: BaseException, t0: float) -> dict[str, Any]:
        """A numerical library failed inside the solver: the REST answer's shape and rule
        (no tensions, ``solver_error``, ``emergency_stop``; service/routes/tension.py)."""
        self._errors.labels(self.robot_id, "solver_error").inc()
        return {
            "seq": seq,
            "tensions": None,
            "motor_torques": None,
            "diagnostic_tensions": None,
            "status": "solver_error",
            "feasible": False,
            "action": "emergency_stop",
            "compute_us": round((time.perf_counter() - t0) * 1e6, 1),
            "message": f"solver failed ({type(exc).__name__})",
            "model": self.tag,
        }

    def _reply(
        self,
        seq: int,
        tensions: list[float] | None,
        torques: list[float] | None,
        status: str,
        feasible: bool,
        action: str,
        t0: float,
        diagnostic: list[float] | None = None,
    ) -> dict[str, Any]:
        """One distribution reply under the reply rule (service/convert.py
        ``reply_tensions``): numbers in ``tensions`` / ``motor_torques`` only when applicable;
        non-finite tensions or torques make it ``solver_error`` + ``emergency_stop``."""
        if feasible and action == "none" and tensions is not None and torques is not None:
            # a finite total proves both vectors finite (one check, usually)
            m = self.robot.m
            if len(tensions) == m == len(torques) and (
                math.isfinite(sum(tensions) + sum(torques))
                or (safe_tensions(tensions, m)[1] and safe_tensions(torques, m)[1])
            ):
                return {
                    "seq": seq,
                    "tensions": tensions,
                    "motor_torques": torques,
                    "diagnostic_tensions": None,
                    "status": status,
                    "feasible": True,
                    "action": "none",
                    "compute_us": round((time.perf_counter() - t0) * 1e6, 1),
                    "model": self.tag,
                }
            status, diagnostic = "solver_error", None
        if diagnostic is not None and not (
            len(diagnostic) == self.robot.m and safe_tensions(diagnostic, self.robot.m)[1]
        ):
            diagnostic = None
        # tensions that cannot be applied always ask for a stop, and are never sent as such
        _, _, diagnostic = reply_tensions(status, "emergency_stop", diagnostic, None)
        return {
            "seq": seq,
            "tensions": None,
            "motor_torques": None,
            "diagnostic_tensions": diagnostic,
            "status": status,
            "feasible": False,
            "action": "emergency_stop",
            "compute_us": round((time.perf_counter() - t0) * 1e6, 1),
            "model": self.tag,
        }

    def _check(self, reply: dict[str, Any], t0: float) -> None:
        """The interference check of the message's pose (``check_interference``): the worst
        clearance and its pair into ``reply``; below the margin the status ``interference``,
        no applicable tensions (the candidate as ``diagnostic_tensions``), a stop."""
        try:
            c = check_pose(
                self.robot,
                self._cycle_pose,
                margin=self.interference_margin,
                model=self._cycle_model,
            )
        except InvalidInputError as exc:  # no cable geometry at this pose (anchor on a sheave)
            reply["message"] = f"clearance not computed: {exc.message}"
            return
        reply["clearance"] = c.worst if math.isfinite(c.worst) else None
        reply["clearance_pair"] = c.pair
        if c.interference:
            candidate = (
                reply["tensions"]
                if reply["tensions"] is not None
                else reply.get("diagnostic_tensions")
            )
            reply.update(
                tensions=None,
                motor_torques=None,
                diagnostic_tensions=candidate,
                status=INTERFERENCE,
                feasible=False,
                action="emergency_stop",
                message=f"{c.pair} clearance {c.worst * 1e3:.3f} mm below the margin "
                f"{c.margin * 1e3:g} mm",
            )
        reply["compute_us"] = round((time.perf_counter() - t0) * 1e6, 1)

    def _solve(self, raw: Any, t0: float) -> dict[str, Any]:
        fast = _fast_fields(raw)
        if fast is not None and self.check_interference:
            self._cycle_pose, self._cycle_model = fast[1], self.model
        if fast is not None:  # plain message: the lean kernel path (None: not applicable)
            r = self.solver.solve(
                fast[1], fast[2], fast[3], self.method, self.nu, self.direction, self.model
            )
            if r is not None:
                self._last = fast
                return self._reply(
                    fast[0],
                    r.tensions,
                    r.motor_torques,
                    r.status,
                    r.feasible,
                    r.action,
                    t0,
                    r.diagnostic_tensions,
                )
        try:
            msg = StreamMessage.model_validate(raw)
        except ValidationError as exc:
            err = exc.errors()[0]
            raise _BadMessage(
                "invalid_input", str(err.get("msg", "invalid")), loc_to_field(err.get("loc", ()))
            ) from None
        method = self._method(msg.method) if msg.method is not None else self.method
        self._cycle_pose, self._cycle_model = msg.pose, msg.model or self.model
        d = distribute(
            self.robot,
            np.asarray(msg.pose, dtype=float),
            external_wrench=msg.external_wrench,
            twist=msg.twist,
            acceleration=msg.acceleration,
            controller_force=msg.controller_force,
            method=method,
            nu=self.nu if msg.nu is None else msg.nu,
            direction=self.direction if msg.direction is None else msg.direction,
            model=msg.model or self.model,
            context=self.context,
        )
        if d.action == "none":
            return self._reply(
                msg.seq,
                d.tensions.tolist(),
                d.motor_torques.tolist(),
                d.status.value,
                d.feasible,
                d.action,
                t0,
            )
        diagnostic = d.diagnostic_tensions
        return self._reply(
            msg.seq,
            None,
            None,
            d.status.value,
            False,
            d.action,
            t0,
            None if diagnostic is None else diagnostic.tolist(),
        )


def full_path_cost(
    robot: Any, method: Method | str, nu: float, model: GeometricModel, context: DistributionContext
) -> float:
    """Wall time [s] of one full-path solve at the home pose (after :func:`warmup_stream`): the
    per-message cost a refused stream would have had, named in its close reason."""
    t0 = time.perf_counter()
    with contextlib.suppress(InvalidInputError):
        distribute(
            robot,
            np.asarray(robot.home_pose, dtype=float),
            method=method,
            nu=nu,
            model=model,
            context=context,
        )
    context.previous = None
    return time.perf_counter() - t0


def warmup_stream(
    robot: Any,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    model: GeometricModel = "I",
    context: DistributionContext | None = None,
) -> None:
    """One throw-away solve at the home pose so the first control cycle does not pay for lazy
    set-up (kernel compilation, context caches); done before the stream is accepted. The
    context keeps its caches but forgets the tensions of this solve.

    Raises:
        UnsupportedError: the method cannot serve this robot at any pose (a polygon method
            above the largest redundancy, …): the stream is refused at open (1008, the
            reason), not answered with an error per message."""
    ctx = context if context is not None else DistributionContext(robot)
    with contextlib.suppress(InvalidInputError):
        distribute(
            robot,
            np.asarray(robot.home_pose, dtype=float),
            method=method,
            nu=nu,
            model=model,
            context=ctx,
        )
    ctx.previous = None


def _negotiate(ws: WebSocket) -> tuple[str, str | None]:
    """(encoding, subprotocol to accept)."""
    offered = list(ws.scope.get("subprotocols") or [])
    if SUBPROTOCOL_MSGPACK in offered:
        return "msgpack", SUBPROTOCOL_MSGPACK
    if SUBPROTOCOL_JSON in offered:
        return "json", SUBPROTOCOL_JSON
    return ws.query_params.get("encoding", "json"), None


class _Refused(Exception):
    """The stream is refused: accept, then close with ``code`` and ``reason``."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


async def _authorize(ws: WebSocket, state: AppState, robot_id: str) -> StreamAccess:
    """Who may open this stream (credentials: service/security/auth.py): :class:`_Refused` (1008)
    for a
    bad or missing token or scope, or a cross-origin page (:func:`_check_origin`)."""
    try:
        access = await authorize_stream(ws, state, robot_id)
    except ServiceError as exc:
        raise _Refused(CLOSE_POLICY, exc.message) from None
    _check_origin(ws, state)
    return access


def _check_origin(ws: WebSocket, state: AppState) -> None:
    """Without a configured token, a browser page (it sends ``Origin``) may open the stream only
    from the server's own loopback origin (:func:`own_loopback_origins`: the console served by
    this very server) or an origin in ``stream_origins`` / ``cors_origins``: else any site open
    in a browser on the host could drive the robot through the loopback server. Clients that
    send no ``Origin`` (controllers, the Python client) are not browsers and pass."""
    if state.token is not None or security_of(state).tokens.configured:  # named tokens too
        return
    origin = ws.headers.get("origin")
    if origin is None or origin in own_loopback_origins(ws.scope.get("server")):
        return
    allowed = {*state.settings.stream_origins, *state.settings.cors_origins}
    if origin not in allowed and "*" not in allowed:
        raise _Refused(
            CLOSE_POLICY,
            f"origin {origin[:60]} not allowed (no token configured; "
            "allow it with CDPR_STREAM_ORIGINS)",
        )


def own_loopback_origins(server: tuple[str, int | None] | list[Any] | None) -> frozenset[str]:
    """The origins of pages this server itself serves on a loopback socket: for a server
    listening on 127.0.0.1:P (or ::1), ``http://127.0.0.1:P``, ``http://localhost:P`` and
    ``http://[::1]:P``. Empty for a socket that is not loopback, or no socket at all (in-process
    tests): a page of another host, or of another port on this one, is never among them (a
    DNS-rebound name carries its own host name in ``Origin``, not one of these)."""
    if not server or len(server) < 2 or server[1] is None:
        return frozenset()
    host, port = str(server[0]), int(server[1])
    if not is_loopback(host):
        return frozenset()
    return frozenset(
        {f"http://127.0.0.1:{port}", f"http://localhost:{port}", f"http://[::1]:{port}"}
    )


#: the ``?model=`` values a stream accepts
_GEOMETRIC_MODELS: dict[str, GeometricModel] = {"I": "I", "II": "II"}


def _session_parameters(ws: WebSocket, encoding: str) -> tuple[float, GeometricModel | None]:
    """(nu, model) from the query (model None: the robot's own); :class:`_Refused` (1008)
    naming the bad parameter."""
    q = ws.query_params
    if encoding not in ("json", "msgpack"):
        raise _Refused(CLOSE_POLICY, "invalid encoding: must be json or msgpack")
    try:
        nu = float(q.get("nu", "0"))
    except ValueError:
        raise _Refused(CLOSE_POLICY, "invalid nu: not a number") from None
    if not 0.0 <= nu < 1.0:
        raise _Refused(CLOSE_POLICY, "invalid nu: must be in [0, 1)")
    raw = q.get("model")
    if raw is None:
        return nu, None
    model = _GEOMETRIC_MODELS.get(raw)
    if model is None:
        raise _Refused(CLOSE_POLICY, "invalid model: must be I or II")
    return nu, model


def _interference_parameters(ws: WebSocket) -> tuple[bool, float]:
    """``?check_interference=true&interference_margin=M`` [m]: check every message's pose for
    interference (default false, margin 0); :class:`_Refused` (1008) naming a bad value."""
    q = ws.query_params
    flag = q.get("check_interference", "false").lower()
    if flag not in ("true", "false", "1", "0"):
        raise _Refused(CLOSE_POLICY, "invalid check_interference: must be true or false")
    try:
        margin = float(q.get("interference_margin", "0"))
    except ValueError:
        raise _Refused(CLOSE_POLICY, "invalid interference_margin: not a number") from None
    if not (math.isfinite(margin) and abs(margin) <= MAX_MARGIN):
        raise _Refused(
            CLOSE_POLICY, f"invalid interference_margin: must be within ±{MAX_MARGIN:g} m"
        )
    return flag in ("true", "1"), margin


def _pinned_versions(ws: WebSocket) -> tuple[int | None, int | None]:
    """``?robot_version=N&payload_version=M``: compute with these versions for the whole
    stream (``payload_version=0``: no payload) instead of following the active model."""
    out: list[int | None] = []
    for name in ("robot_version", "payload_version"):
        raw = ws.query_params.get(name)
        if raw is None:
            out.append(None)
            continue
        if not raw.isdigit() or len(raw) > 9 or (name == "robot_version" and int(raw) < 1):
            raise _Refused(CLOSE_POLICY, f"invalid {name}: a version number")
        out.append(int(raw))
    return out[0], out[1]


async def _refuse(ws: WebSocket, subprotocol: str | None, refusal: _Refused) -> None:
    """Accept and close at once: the client sees the close code and reason (closing before
    the accept would be a bare HTTP 403 on uvicorn)."""
    log.info("stream refused", extra={"code": refusal.code, "reason": refusal.reason})
    await ws.accept(subprotocol=subprotocol)
    # a close reason is at most 123 bytes (RFC 6455 §5.5)
    reason = refusal.reason.encode()[:120].decode(errors="ignore")
    await ws.close(code=refusal.code, reason=reason)


async def serve_stream(ws: WebSocket, robot_id: str) -> None:
    """The websocket endpoint (HTTP app and the dedicated stream plane, service/stream/plane.py):
    authenticate, negotiate, set the session up off the loop, then answer message by message."""
    state: AppState = ws.app.state.cdpr
    encoding, subprotocol = _negotiate(ws)
    try:
        access = await _authorize(ws, state, robot_id)
        nu, model = _session_parameters(ws, encoding)
        # set-up (context, free-pair choice, a warm-up solve: ~1-2 ms) off the event loop,
        # so that opening a stream never delays the replies of the running ones
        pin = _pinned_versions(ws)
        interference = _interference_parameters(ws)
        session = await asyncio.to_thread(
            StreamSession,
            state,
            robot_id,
            encoding,
            ws.query_params.get("method", "barycenter"),
            nu,
            model,
            pin,
            interference,
        )
    except _Refused as exc:
        await _refuse(ws, subprotocol, exc)
        return
    except RegistryError as exc:
        code = CLOSE_UNKNOWN_ROBOT if isinstance(exc, RobotNotFound) else CLOSE_POLICY
        await _refuse(ws, subprotocol, _Refused(code, exc.message))
        return
    except (_BadMessage, CdprError) as exc:
        field = getattr(exc, "field", None)
        await _refuse(
            ws,
            subprotocol,
            _Refused(CLOSE_POLICY, f"invalid {field}: {exc.message}" if field else exc.message),
        )
        return
    except Exception:  # a bug while opening: logged once, the client sees 1011
        log.exception("stream open failed", extra={"robot": robot_id})
        await _refuse(ws, subprotocol, _Refused(CLOSE_INTERNAL_ERROR, "internal error"))
        return
    await ws.accept(subprotocol=subprotocol)
    state.metrics.streams_open.inc()
    log.info("stream opened", extra={"robot": robot_id, "encoding": encoding})
    access.opened(encoding=encoding)
    close_code = 1000
    watch = contextlib.nullcontext() if session.pinned else state.models.watch.watching(robot_id)
    try:
        with watch:
            prewarm_us = state.settings.stream_prewarm_us
            close_code = await _pump(
                ws,
                access,
                session.handle,
                flow_limits(state),
                session.rehearse if prewarm_us else None,
                (prewarm_us or 0.0) * 1e-6,
                (robot_id, session.method.value),
            )
    except WebSocketDisconnect:
        pass
    finally:
        state.metrics.streams_open.dec()
        log.info("stream closed", extra={"robot": robot_id, "messages": session.messages})
        access.closed(session.messages, close_code)


async def _pump(
    ws: WebSocket,
    access: StreamAccess,
    answer: Callable[[str | bytes], str | bytes],
    limits: FlowLimits = _DEFAULT_FLOW,
    rehearse: Callable[[], object] | None = None,
    lead_s: float = 0.0,
    warm_key: Hashable | None = None,
    marks: WarmMarks = WARM,
) -> int:
    """The reader loop of an accepted stream: each frame is answered by ``answer`` before the
    next is read, in arrival order, within the connection's bounded share of the loop
    (service/stream/flow.py: the in-flight limit, the slow-reader close, a yield between frames
    of a backlog). With ``rehearse``, that is called ``lead_s`` [s] before the next frame is
    due (the stream's learnt period, :class:`Cadence`), unless the frame comes first, or
    another stream with the same ``warm_key`` (robot, method) was answered or rehearsed on this
    loop less than ``lead_s`` before (``marks``: the code is warm already). Returns the close
    code (1000: the client left; 4401: token revoked; 4408: a slow reader)."""
    proto = protocol_of(ws._receive)
    outbox = Outbox(None if proto is None else proto.transport)
    bound_buffers(outbox.transport, limits)
    share = Share(limits.backlog_share)
    loop = asyncio.get_running_loop()
    cadence = Cadence(lead_s) if rehearse is not None else None
    timer: asyncio.TimerHandle | None = None

    def rehearse_unless_warm() -> None:
        if rehearse is None:
            return
        if warm_key is None:
            rehearse()
        elif marks.due(warm_key, loop.time(), lead_s):
            rehearse()
            marks.ran(warm_key, loop.time())

    try:
        while True:
            message = await ws.receive()
            if timer is not None:
                timer.cancel()
                timer = None
            if cadence is not None:
                cadence.arrived(loop.time())
            if message["type"] == "websocket.disconnect":
                return 1000
            if access.revoked():  # one int compare until the token table changes
                await ws.close(code=REVOKED_CLOSE_CODE, reason=REVOKED_REASON)
                return REVOKED_CLOSE_CODE
            frame = message.get("bytes")
            if frame is None:
                frame = message.get("text", "")
            t0 = time.perf_counter()
            reply = answer(frame)
            if warm_key is not None:
                marks.ran(warm_key, loop.time())
            before = outbox.buffered()
            if before and outbox.held:  # a backlog: the send may wait for the client
                if not await _send_within(ws, reply, limits.slow_reader_timeout_s):
                    return await _close_slow_reader(ws, outbox)
            elif isinstance(reply, bytes):
                await ws.send_bytes(reply)
            else:
                await ws.send_text(reply)
            if outbox.wrote(before) >= limits.max_in_flight and not await outbox.drained_below(
                limits.max_in_flight, limits.slow_reader_timeout_s
            ):
                return await _close_slow_reader(ws, outbox)
            if backlog(proto):  # frames wait: every other connection first, and the share
                await share.turn(time.perf_counter() - t0, True)
                continue
            share.idle()
            if cadence is not None and rehearse is not None:
                now = loop.time()
                at = cadence.rehearsal_at(now)
                if at is not None:
                    timer = loop.call_at(at, rehearse_unless_warm)
    finally:
        if timer is not None:
            timer.cancel()
        if outbox.peak:
            access.held_peak = max(access.held_peak, outbox.peak)


async def _send_within(ws: WebSocket, reply: str | bytes, timeout_s: float) -> bool:
    """Send ``reply``; False when the transport stayed paused for ``timeout_s`` [s]."""
    try:
        async with asyncio.timeout(timeout_s):
            if isinstance(reply, bytes):
                await ws.send_bytes(reply)
            else:
                await ws.send_text(reply)
    except TimeoutError:
        return False
    return True


async def _close_slow_reader(ws: WebSocket, outbox: Outbox) -> int:
    """Close a connection whose client stopped reading (4408 ``slow reader``) and abort its
    transport: the close frame cannot get through a full buffer, and what the connection holds
    is given back at once."""
    log.warning(
        "stream closed: the client does not read its replies",
        extra={"held": outbox.held, "buffered": outbox.buffered()},
    )
    with contextlib.suppress(Exception):
        async with asyncio.timeout(0.5):
            await ws.close(code=CLOSE_SLOW_READER, reason="slow reader")
    if outbox.transport is not None:
        outbox.transport.abort()
    return CLOSE_SLOW_READER


def flow_limits(state: AppState) -> FlowLimits:
    """The per-connection limits of the settings (``stream_max_in_flight``,
    ``stream_slow_reader_timeout_s``)."""
    s = state.settings
    return FlowLimits(s.stream_max_in_flight, s.stream_slow_reader_timeout_s)


def _same(frame: str | bytes) -> str | bytes:
    return frame


async def serve_echo(ws: WebSocket, robot_id: str) -> None:
    """Benchmark reference (registered only with ``CDPR_STREAM_ECHO=true``; bench/
    bench_service.py): the stream's open checks and reader loop, answering every frame with
    itself. Its round trip is what the server stack and the client cost without a session."""
    state: AppState = ws.app.state.cdpr
    _, subprotocol = _negotiate(ws)
    try:
        access = await _authorize(ws, state, robot_id)
    except _Refused as exc:
        await _refuse(ws, subprotocol, exc)
        return
    await ws.accept(subprotocol=subprotocol)
    with contextlib.suppress(WebSocketDisconnect):
        await _pump(ws, access, _same, flow_limits(state))


STREAM_PATH = "/robots/{robot_id}/stream"


ECHO_PATH = "/robots/{robot_id}/stream-echo"


def register_stream(router: APIRouter, echo: bool = False) -> None:
    """Add the stream endpoint to ``router`` (mounted under /api/v1); with ``echo`` (the
    ``stream_echo`` setting, for benchmarks) also :func:`serve_echo` at :data:`ECHO_PATH`."""
    router.add_api_websocket_route(STREAM_PATH, serve_stream)
    if echo:
        router.add_api_websocket_route(ECHO_PATH, serve_echo)
