"""The OPC UA methods of a robot: the REST routes' own domain calls behind OPC UA arguments.

``Distribute(Pose, ExternalWrench, Method, Nu)`` builds the REST request
(:class:`api_schemas.tension.DistributionRequest`, so the same validation) and answers what
``POST /robots/{id}/distribute`` answers (service/routes/tension.py ``_distribute``: the same
solver call, the same reply rule of service/convert.py): outputs ``Tensions`` [N] (empty unless
``Action`` is ``none``), ``DiagnosticTensions`` [N] (the candidate of an infeasible,
out_of_bounds or unstable answer; else empty), ``Status`` (TensionStatus), ``Action``
(SafetyAction), ``Message`` and ``Model`` (the active model's tag, ``rowc@3+p2``).

``PlanStop(Pose, Twist, Strategy, Window)`` is ``POST /robots/{id}/emergency-stop`` (the route
function itself, in a worker thread): outputs ``Distance`` [m], ``Time`` [s], ``Status``
(StopStatus) and ``Message``.

``SetPayload(Mass, Com, Reason)`` is ``PUT /robots/{id}/payload`` by hand (``configure``
scope, committed to the audit trail before the answer): outputs ``PayloadVersion`` and
``Model``.

Empty arrays and strings mean "not given" (the REST defaults: the home pose, no external wrench,
``barycenter``). Bad input is a Bad status code, never a crash: the call's status
(``BadInvalidArgument``, ``BadTypeMismatch``, ``BadNotFound``, ``BadUserAccessDenied``,
``BadInternalError``) with, per input argument, its own status and a diagnostic whose
``AdditionalInfo`` says what is wrong (``Pose: List should have at least 6 items …``); a call
refused as a whole (scope, arity, a fault of the service) carries its reason on every argument.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from asyncua import ua
from pydantic import ValidationError

from api_schemas.interference import ClearanceRequest
from api_schemas.model import PayloadSetRequest
from api_schemas.tension import DistributionRequest, DistributionResponse
from api_schemas.trajectory import EstopRequest
from service.errors import loc_to_field, map_exception
from service.opcua.access import (
    STATUS_CODES,
    CallRefused,
    audit_call,
    authorize_call,
    commit_call,
    current_caller,
)
from service.opcua.nodes import ACTIONS, STATUSES, STOP_STATUSES, Types
from service.registry import RobotRecord
from service.routes.interference import clearance
from service.routes.model import set_payload
from service.routes.tension import _distribute
from service.routes.trajectory import emergency_stop
from service.security.auth import Security
from service.security.scopes import route_rule
from service.security.tokens import Identity
from service.settings import STREAM_METHODS
from service.state import AppState

log = logging.getLogger("cdpr.opcua")

_NUMERIC = frozenset(
    {
        ua.VariantType.Double,
        ua.VariantType.Float,
        ua.VariantType.Int16,
        ua.VariantType.Int32,
        ua.VariantType.Int64,
        ua.VariantType.UInt16,
        ua.VariantType.UInt32,
        ua.VariantType.Int64,
        ua.VariantType.Byte,
        ua.VariantType.SByte,
    }
)


@dataclass(frozen=True)
class Arg:
    """One input or output argument: its name, DataType, array or scalar, and meaning."""

    name: str
    datatype: ua.NodeId | int
    array: bool
    description: str
    field: str = ""  # the REST request field it fills

    def argument(self) -> ua.Argument:
        dtype = self.datatype if isinstance(self.datatype, ua.NodeId) else ua.NodeId(self.datatype)
        return ua.Argument(
            Name=self.name,
            DataType=dtype,
            ValueRank=1 if self.array else -1,
            ArrayDimensions=[0] if self.array else [],
            Description=ua.LocalizedText(self.description),
        )


DOUBLE, STRING, INT64 = ua.ObjectIds.Double, ua.ObjectIds.String, ua.ObjectIds.Int64
BOOLEAN = ua.ObjectIds.Boolean

DISTRIBUTE_IN = (
    Arg(
        "Pose",
        DOUBLE,
        True,
        "[x, y, z] m, [φx, φy, φz] rad (R = Rz·Ry·Rx); empty: the home pose",
        "pose",
    ),
    Arg(
        "ExternalWrench",
        DOUBLE,
        True,
        "w_e: [fx, fy, fz] N, [mx, my, mz] N·m, base frame (gravity is added); empty: none",
        "external_wrench",
    ),
    Arg(
        "Method", STRING, False, "tension method (as REST's 'method'); empty: barycenter", "method"
    ),
    Arg("Nu", DOUBLE, False, "ν of the intermediate solution, 0 ≤ ν < 1", "nu"),
)
STOP_IN = (
    Arg("Pose", DOUBLE, True, "the current pose: [x, y, z] m, [φx, φy, φz] rad", "state"),
    Arg("Twist", DOUBLE, True, "the current twist: [ṗ m/s, ω rad/s]; empty: at rest", "state"),
    Arg(
        "Strategy",
        STRING,
        False,
        "REST's 'strategy' (time_optimal, window, immediate, "
        "shortest_feasible, optimal); empty: time_optimal",
        "strategy",
    ),
    Arg("Window", DOUBLE, False, "'window': the time the stop must take [s]; 0: none", "window"),
)
VALIDATE_IN = (
    Arg("Pose", DOUBLE, True, "[x, y, z] m, [φx, φy, φz] rad; empty: the home pose", "pose"),
    Arg(
        "Margin",
        DOUBLE,
        False,
        "a clearance below this is an interference [m] (0: touching)",
        "margin",
    ),
)
PAYLOAD_IN = (
    Arg("Mass", DOUBLE, False, "payload mass [kg] (added to the nominal platform)", "mass"),
    Arg(
        "Com",
        DOUBLE,
        True,
        "payload centre of mass in the platform frame [m]; empty: the origin",
        "com",
    ),
    Arg("Reason", STRING, False, "why (kept in the payload history)", "reason"),
)


def distribute_out(types: Types) -> tuple[Arg, ...]:
    return (
        Arg("Tensions", DOUBLE, True, "cable tensions to apply [N]; empty unless Action is none"),
        Arg(
            "DiagnosticTensions",
            DOUBLE,
            True,
            "the candidate of a stop answer (infeasible, "
            "out_of_bounds, unstable) [N], never to be applied; else empty",
        ),
        Arg("Status", types.status_type, False, "TensionStatus: " + ", ".join(STATUSES)),
        Arg("Action", types.action_type, False, "SafetyAction: " + ", ".join(ACTIONS)),
        Arg("Message", STRING, False, "why, when not feasible"),
        Arg("Model", STRING, False, "the active model that computed the answer"),
    )


def stop_out(types: Types) -> tuple[Arg, ...]:
    return (
        Arg("Distance", DOUBLE, False, "stop distance [m]"),
        Arg("Time", DOUBLE, False, "stop time [s]"),
        Arg("Status", types.stop_type, False, "StopStatus: " + ", ".join(STOP_STATUSES)),
        Arg("Message", STRING, False, "why, when not feasible"),
    )


def validate_out(types: Types) -> tuple[Arg, ...]:
    return (
        Arg("Feasible", BOOLEAN, False, "the barycenter tensions hold the platform (action none)"),
        Arg("Status", types.status_type, False, "TensionStatus: " + ", ".join(STATUSES)),
        Arg("Clear", BOOLEAN, False, "no cable, the platform or an obstacle within Margin"),
        Arg("Clearance", DOUBLE, False, "the smallest clearance [m] (+inf: nothing to check)"),
        Arg("Message", STRING, False, "why, when not feasible or not clear"),
        Arg("Model", STRING, False, "the active model that computed the answer"),
    )


PAYLOAD_OUT = (
    Arg("PayloadVersion", INT64, False, "the new payload version"),
    Arg("Model", STRING, False, "the new active model's tag"),
)


class BadCall(Exception):
    """A call answered with a Bad status: which input argument (index, or -1 for the call)."""

    def __init__(self, code: int, message: str, argument: int = -1) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.argument = argument


def _diagnostic(text: str) -> ua.DiagnosticInfo:
    return ua.DiagnosticInfo(AdditionalInfo=text[:500])


def bad_result(exc: BadCall, n_inputs: int) -> ua.CallMethodResult:
    """The CallMethodResult of a refused call: the status, and per input argument its status
    and a diagnostic (the message on the argument at fault, or on every one when the call as a
    whole is refused)."""
    res = ua.CallMethodResult()
    res.StatusCode = ua.StatusCode(exc.code)
    for i in range(n_inputs):
        at_fault = exc.argument in (i, -1)
        res.InputArgumentResults.append(ua.StatusCode(exc.code if at_fault else 0))
        res.InputArgumentDiagnosticInfos.append(
            _diagnostic(exc.message) if at_fault else ua.DiagnosticInfo()
        )
    return res


def _numbers(v: ua.Variant, i: int, arg: Arg) -> list[float] | None:
    """An array argument as floats (None when empty: not given)."""
    value = v.Value
    if value is None or (isinstance(value, list) and not value):
        return None
    if v.VariantType not in _NUMERIC or not isinstance(value, list):
        raise BadCall(
            ua.StatusCodes.BadTypeMismatch,
            f"{arg.name}: expected an array of Double, got {v.VariantType.name}"
            f"{' array' if isinstance(value, list) else ''}",
            i,
        )
    return [float(x) for x in value]


def _number(v: ua.Variant, i: int, arg: Arg) -> float:
    if v.VariantType not in _NUMERIC or isinstance(v.Value, list) or v.Value is None:
        raise BadCall(
            ua.StatusCodes.BadTypeMismatch,
            f"{arg.name}: expected a Double, got {v.VariantType.name}",
            i,
        )
    return float(v.Value)


def _text(v: ua.Variant, i: int, arg: Arg) -> str | None:
    if v.Value is None or v.Value == "":
        return None
    if v.VariantType is not ua.VariantType.String or isinstance(v.Value, list):
        raise BadCall(
            ua.StatusCodes.BadTypeMismatch,
            f"{arg.name}: expected a String, got {v.VariantType.name}",
            i,
        )
    return str(v.Value)


def _arity(args: Sequence[ua.Variant], inputs: tuple[Arg, ...]) -> None:
    if len(args) != len(inputs):
        raise BadCall(
            ua.StatusCodes.BadArgumentsMissing
            if len(args) < len(inputs)
            else ua.StatusCodes.BadTooManyArguments,
            f"expected {len(inputs)} input arguments "
            f"({', '.join(a.name for a in inputs)}), got {len(args)}",
        )


def _validated(model: type[Any], values: dict[str, Any], inputs: tuple[Arg, ...]) -> Any:
    """``model(**values)`` or the BadCall naming the input argument behind the first error
    (the REST 422's field, spelt as the argument)."""
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = loc_to_field(err.get("loc", ()))
        top = where.split("[")[0].split(".")[0]
        index = next((i for i, a in enumerate(inputs) if a.field == top), -1)
        name = inputs[index].name + where[len(top) :] if index >= 0 else where
        raise BadCall(
            ua.StatusCodes.BadInvalidArgument, f"{name}: {err.get('msg', 'invalid')}", index
        ) from None


def _domain_error(exc: Exception, inputs: tuple[Arg, ...]) -> BadCall:
    """A domain exception (a REST 4xx) as a BadCall, the field named as its argument."""
    status, _, message, fld = map_exception(exc)
    index = next((i for i, a in enumerate(inputs) if fld and a.field == fld.split("[")[0]), -1)
    name = inputs[index].name if index >= 0 else fld
    return BadCall(
        STATUS_CODES.get(status, ua.StatusCodes.BadInternalError),
        f"{name}: {message}" if name else message,
        index,
    )


def distribution_outputs(answer: DistributionResponse, tag: str) -> list[ua.Variant]:
    """The output arguments of Distribute from the REST answer (already under the reply rule:
    ``tensions`` is None unless ``action`` is ``none``)."""

    def arr(values: list[float] | None) -> ua.Variant:
        return ua.Variant(list(values or []), ua.VariantType.Double, is_array=True)

    return [
        arr(answer.tensions),
        arr(answer.diagnostic_tensions),
        ua.Variant(STATUSES.index(answer.status), ua.VariantType.Int32),
        ua.Variant(ACTIONS.index(answer.action), ua.VariantType.Int32),
        ua.Variant(answer.message or "", ua.VariantType.String),
        ua.Variant(tag, ua.VariantType.String),
    ]


@dataclass
class Counters:
    """What the Service object shows: calls answered, failed (Bad) and refused (scope)."""

    calls: int = 0
    failures: int = 0
    refused: int = 0


Handler = Callable[..., Awaitable[list[ua.Variant] | ua.CallMethodResult]]


class RobotMethods:
    """The method callbacks of the robots (asyncua calls them on the OPC UA event loop)."""

    def __init__(self, state: AppState, sec: Security, counters: Counters) -> None:
        self.state = state
        self.sec = sec
        self.counters = counters

    def _record_sync(self, robot_id: str) -> tuple[RobotRecord, str]:
        """:meth:`_record` for a worker thread."""
        active = self.state.models.active(robot_id)
        rec = (
            active.record if active.payload is None else replace(active.record, robot=active.robot)
        )
        return rec, active.tag

    async def _record(self, robot_id: str) -> tuple[RobotRecord, str]:
        """The robot's active model (what REST's ``active_record`` hands a route) and tag."""
        models = self.state.models
        active = models.cached(robot_id)
        if active is None:
            active = await asyncio.to_thread(models.active, robot_id)
        rec = (
            active.record if active.payload is None else replace(active.record, robot=active.robot)
        )
        return rec, active.tag

    def handler(
        self,
        robot_id: str,
        name: str,
        inputs: tuple[Arg, ...],
        run: Callable[
            [Identity, Sequence[ua.Variant]], Awaitable[tuple[list[ua.Variant], dict[str, Any]]]
        ],
        method: str,
        path: str,
    ) -> Handler:
        """The asyncua callback of one method: authorise by the REST rule of ``method path``,
        run, audit; every failure is a Bad status (never an exception out of the callback)."""
        rule = route_rule(method, path.format(robot_id=robot_id))

        async def call(
            parent: ua.NodeId, *args: ua.Variant
        ) -> list[ua.Variant] | ua.CallMethodResult:
            identity = current_caller()
            t0 = time.perf_counter()
            try:
                authorize_call(identity, rule, self.sec.anonymous)
                _arity(args, inputs)
                outputs, detail = await run(identity, args)
            except CallRefused as exc:
                self.counters.refused += 1
                audit_call(self.sec, identity, name, robot_id, exc.code, reason=exc.message)
                return bad_result(BadCall(exc.code, exc.message), len(args))
            except BadCall as exc:
                self.counters.failures += 1
                audit_call(self.sec, identity, name, robot_id, exc.code, reason=exc.message)
                return bad_result(exc, len(args))
            except Exception as exc:  # a bug: logged once, answered, the server goes on
                self.counters.failures += 1
                log.exception("OPC UA method failed", extra={"method": name, "robot": robot_id})
                audit_call(self.sec, identity, name, robot_id, ua.StatusCodes.BadInternalError)
                return bad_result(
                    BadCall(
                        ua.StatusCodes.BadInternalError, f"internal error ({type(exc).__name__})"
                    ),
                    len(args),
                )
            self.counters.calls += 1
            if not rule.audited:  # a change was committed by run() itself
                audit_call(
                    self.sec,
                    identity,
                    name,
                    robot_id,
                    ua.StatusCodes.Good,
                    compute_us=round((time.perf_counter() - t0) * 1e6),
                    **detail,
                )
            return outputs

        return call

    # -- Distribute ---------------------------------------------------------------------------
    async def solve(
        self, robot_id: str, args: Sequence[ua.Variant]
    ) -> tuple[list[ua.Variant], dict[str, Any]]:
        """Distribute's outputs for its four input arguments, and the audit detail (also the
        cyclic exchange's: service/opcua/cycle.py).

        Raises:
            BadCall: bad input, or the robot is gone.
        """

        pose = _numbers(args[0], 0, DISTRIBUTE_IN[0])
        wrench = _numbers(args[1], 1, DISTRIBUTE_IN[1])
        method = _text(args[2], 2, DISTRIBUTE_IN[2])
        nu = _number(args[3], 3, DISTRIBUTE_IN[3])
        values: dict[str, Any] = {"nu": nu}
        for key, value in (("pose", pose), ("external_wrench", wrench), ("method", method)):
            if value is not None:
                values[key] = value
        body: DistributionRequest = _validated(DistributionRequest, values, DISTRIBUTE_IN)
        try:
            rec, tag = await self._record(robot_id)
            if body.method in STREAM_METHODS:  # bounded cost: inline, as REST does
                answer = _distribute(body, rec, self.state)
            else:
                answer = await asyncio.to_thread(_distribute, body, rec, self.state)
        except Exception as exc:
            if map_exception(exc)[0] >= 500:
                raise
            raise _domain_error(exc, DISTRIBUTE_IN) from None
        return distribution_outputs(answer, tag), {
            "solver": answer.method,
            "result": answer.status,
            "stop": answer.action,
            "model": tag,
        }

    def distribute(self, robot_id: str) -> Handler:
        async def run(
            identity: Identity, args: Sequence[ua.Variant]
        ) -> tuple[list[ua.Variant], dict[str, Any]]:
            return await self.solve(robot_id, args)

        return self.handler(
            robot_id, "Distribute", DISTRIBUTE_IN, run, "POST", "/robots/{robot_id}/distribute"
        )

    # -- PlanStop -----------------------------------------------------------------------------
    def plan_stop(self, robot_id: str) -> Handler:
        async def run(
            identity: Identity, args: Sequence[ua.Variant]
        ) -> tuple[list[ua.Variant], dict[str, Any]]:

            pose = _numbers(args[0], 0, STOP_IN[0])
            twist = _numbers(args[1], 1, STOP_IN[1])
            strategy = _text(args[2], 2, STOP_IN[2])
            window = _number(args[3], 3, STOP_IN[3])
            state: dict[str, Any] = {"pose": pose if pose is not None else []}
            if twist is not None:
                state["twist"] = twist
            values: dict[str, Any] = {"state": state}
            if strategy is not None:
                values["strategy"] = strategy
            if window:
                values["window"] = window
            body: EstopRequest = _validated(EstopRequest, values, STOP_IN)

            def plan() -> tuple[Any, str]:
                rec, tag = self._record_sync(robot_id)
                plan = emergency_stop(body, rec)
                commit_call(
                    self.sec,
                    identity,
                    "PlanStop",
                    robot_id,
                    ua.StatusCodes.Good,
                    strategy=plan.strategy,
                    result=plan.status,
                    model=tag,
                )
                return plan, tag

            try:
                answer, _ = await asyncio.to_thread(plan)
            except Exception as exc:
                if map_exception(exc)[0] >= 500:
                    raise
                raise _domain_error(exc, STOP_IN) from None
            return [
                ua.Variant(answer.stop_distance, ua.VariantType.Double),
                ua.Variant(answer.stop_time, ua.VariantType.Double),
                ua.Variant(STOP_STATUSES.index(answer.status), ua.VariantType.Int32),
                ua.Variant(answer.message or "", ua.VariantType.String),
            ], {}

        return self.handler(
            robot_id, "PlanStop", STOP_IN, run, "POST", "/robots/{robot_id}/emergency-stop"
        )

    # -- ValidatePose -------------------------------------------------------------------------
    def validate_pose(self, robot_id: str) -> Handler:
        """Whether a pose may be commanded: the tensions of REST's ``/distribute`` (barycenter,
        gravity only) and the clearances of ``/clearance`` at that pose, with the same rules."""

        async def run(
            identity: Identity, args: Sequence[ua.Variant]
        ) -> tuple[list[ua.Variant], dict[str, Any]]:
            pose = _numbers(args[0], 0, VALIDATE_IN[0])
            margin = _number(args[1], 1, VALIDATE_IN[1])
            tension: DistributionRequest = _validated(
                DistributionRequest,
                {"method": "barycenter", **({"pose": pose} if pose else {})},
                VALIDATE_IN,
            )
            wanted = {"margin": margin, "detail": "worst", **({"poses": [pose]} if pose else {})}
            gap: ClearanceRequest = _validated(ClearanceRequest, wanted, VALIDATE_IN)

            def check() -> tuple[DistributionResponse, Any, str]:
                rec, tag = self._record_sync(robot_id)
                return _distribute(tension, rec, self.state), clearance(gap, rec, self.state), tag

            try:
                answer, clear, tag = await asyncio.to_thread(check)
            except Exception as exc:
                if map_exception(exc)[0] >= 500:
                    raise
                raise _domain_error(exc, VALIDATE_IN) from None
            feasible = answer.feasible and answer.action == "none"
            worst = float("inf") if clear.worst is None else float(clear.worst)
            why = [answer.message] if not feasible and answer.message else []
            if clear.interference:
                pair = clear.pairs[clear.worst_pair] if clear.worst_pair is not None else None
                why.append(f"interference: {worst:.4g} m" + (f" ({pair.label})" if pair else ""))
            return [
                ua.Variant(feasible, ua.VariantType.Boolean),
                ua.Variant(STATUSES.index(answer.status), ua.VariantType.Int32),
                ua.Variant(not clear.interference, ua.VariantType.Boolean),
                ua.Variant(worst, ua.VariantType.Double),
                ua.Variant("; ".join(why), ua.VariantType.String),
                ua.Variant(tag, ua.VariantType.String),
            ], {"result": answer.status, "clear": not clear.interference, "model": tag}

        return self.handler(
            robot_id, "ValidatePose", VALIDATE_IN, run, "POST", "/robots/{robot_id}/clearance"
        )

    # -- SetPayload ---------------------------------------------------------------------------
    def set_payload(self, robot_id: str) -> Handler:
        async def run(
            identity: Identity, args: Sequence[ua.Variant]
        ) -> tuple[list[ua.Variant], dict[str, Any]]:

            mass = _number(args[0], 0, PAYLOAD_IN[0])
            com = _numbers(args[1], 1, PAYLOAD_IN[1])
            reason = _text(args[2], 2, PAYLOAD_IN[2]) or ""
            values: dict[str, Any] = {"mass": mass, "reason": reason}
            if com is not None:
                values["com"] = com
            body: PayloadSetRequest = _validated(PayloadSetRequest, values, PAYLOAD_IN)

            def change() -> tuple[int, str]:
                out = set_payload(robot_id, body, self.state, identity)
                tag = self.state.models.active(robot_id).tag
                commit_call(
                    self.sec,
                    identity,
                    "SetPayload",
                    robot_id,
                    ua.StatusCodes.Good,
                    payload_version=out.version,
                    model=tag,
                )
                return out.version, tag

            try:
                version, tag = await asyncio.to_thread(change)
            except Exception as exc:
                if map_exception(exc)[0] >= 500:
                    raise
                raise _domain_error(exc, PAYLOAD_IN) from None
            return [
                ua.Variant(version, ua.VariantType.Int64),
                ua.Variant(tag, ua.VariantType.String),
            ], {}

        return self.handler(
            robot_id, "SetPayload", PAYLOAD_IN, run, "PUT", "/robots/{robot_id}/payload"
        )


__all__ = [
    "DISTRIBUTE_IN",
    "VALIDATE_IN",
    "PAYLOAD_IN",
    "PAYLOAD_OUT",
    "STOP_IN",
    "Arg",
    "BadCall",
    "Counters",
    "RobotMethods",
    "bad_result",
    "distribute_out",
    "distribution_outputs",
    "stop_out",
]
