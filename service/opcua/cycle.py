"""The cyclic exchange of a gateway: input variables the PLC writes every cycle, output variables
the server updates and publishes to the PLC's subscription.

Per robot (node ids ``Robots/<id>/Cycle/...``)::

    Cycle/Input/   Pose (Double[6]), ExternalWrench (Double[6]), Method (String), Nu (Double),
                   Seq (UInt64)                          writable (the operate scope)
    Cycle/Output/  Tensions, DiagnosticTensions (Double[m], N), Status (TensionStatus),
                   Action (SafetyAction), Message, Model (String), Seq (UInt64)

A cycle is one Write request that sets the inputs that changed *and* ``Input/Seq`` (last, or
alone to repeat the previous state): writing ``Seq`` runs ``Distribute`` on the inputs (the same
solve, validation and reply rule: service/opcua/methods.py) and writes the outputs, ``Output/Seq``
last, before the Write is answered. So a PLC either reads the outputs after its write returns,
or subscribes to them (``Output/Seq`` tells which cycle a notification belongs to).

Bad input: the write of ``Seq`` gets the Bad status (``BadInvalidArgument`` …) and the outputs
say so without numbers to apply: ``Tensions`` empty, ``Action`` emergency_stop, ``Message`` the
reason, ``Seq`` the cycle's. Cycle writes are not audited one by one (a 500 Hz loop would flood
the trail): the session is, when it is refused, like the stream's messages.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from asyncua import Node, ua

from service.opcua.access import CallRefused, SessionUser, authorize_call
from service.opcua.methods import BadCall, Counters, RobotMethods
from service.opcua.nodes import ACTIONS, Types, add_value, nid
from service.security.auth import Security
from service.security.scopes import route_rule
from service.security.tokens import ANONYMOUS

log = logging.getLogger("cdpr.opcua")

#: input name -> (initial value, variant type); the order of Distribute's arguments
INPUTS: dict[str, tuple[Any, ua.VariantType]] = {
    "Pose": ([], ua.VariantType.Double),
    "ExternalWrench": ([], ua.VariantType.Double),
    "Method": ("barycenter", ua.VariantType.String),
    "Nu": (0.0, ua.VariantType.Double),
    "Seq": (0, ua.VariantType.UInt64),
}


@dataclass
class CycleNodes:
    robot_id: str
    inputs: dict[str, Node] = field(default_factory=dict)
    outputs: dict[str, Node] = field(default_factory=dict)


class CycleExchange:
    """The cycle variables of every robot and the write listener that runs a cycle."""

    def __init__(
        self, methods: RobotMethods, types: Types, sec: Security, counters: Counters
    ) -> None:
        self.methods = methods
        self.types = types
        self.sec = sec
        self.counters = counters
        self._by_seq: dict[ua.NodeId, CycleNodes] = {}

    async def add(self, obj: Node, robot_id: str) -> CycleNodes:
        ns, base = self.types.ns, f"Robots/{robot_id}/Cycle"
        cycle = await obj.add_object(nid(ns, base), ua.QualifiedName("Cycle", ns))
        nodes = CycleNodes(robot_id)
        inp = await cycle.add_object(nid(ns, f"{base}/Input"), ua.QualifiedName("Input", ns))
        for name, (value, vtype) in INPUTS.items():
            node = await add_value(inp, ns, f"{base}/Input/{name}", name, value, vtype)
            await node.set_writable()
            nodes.inputs[name] = node
        out = await cycle.add_object(nid(ns, f"{base}/Output"), ua.QualifiedName("Output", ns))
        for name, value, vtype, dtype in (
            ("Tensions", [], ua.VariantType.Double, None),
            ("DiagnosticTensions", [], ua.VariantType.Double, None),
            ("Status", 0, ua.VariantType.Int32, self.types.status_type),
            ("Action", 1, ua.VariantType.Int32, self.types.action_type),
            ("Message", "no cycle yet", ua.VariantType.String, None),
            ("Model", "", ua.VariantType.String, None),
            ("Seq", 0, ua.VariantType.UInt64, None),
        ):
            node = await out.add_variable(
                nid(ns, f"{base}/Output/{name}"),
                ua.QualifiedName(name, ns),
                ua.Variant(value, vtype),
                datatype=dtype,
            )
            nodes.outputs[name] = node
        self._by_seq[nodes.inputs["Seq"].nodeid] = nodes
        return nodes

    def forget(self, robot_id: str) -> None:
        for key in [k for k, v in self._by_seq.items() if v.robot_id == robot_id]:
            del self._by_seq[key]

    async def on_write(self, event: Any, dispatcher: Any) -> None:
        """asyncua's PostWrite listener: a good write of an ``Input/Seq`` runs that cycle; a
        cycle that fails turns that write's status Bad."""
        params, results = event.request_params, event.response_params
        for i, wv in enumerate(params.NodesToWrite):
            nodes = self._by_seq.get(wv.NodeId)
            if nodes is None or not results[i].is_good():
                continue
            user = event.user
            identity = user.identity if isinstance(user, SessionUser) else ANONYMOUS
            code = await self._cycle(nodes, identity, wv.Value.Value.Value)
            if code != ua.StatusCodes.Good:
                results[i] = ua.StatusCode(code)

    async def _cycle(self, nodes: CycleNodes, identity: Any, seq: Any) -> int:
        rule = route_rule("POST", f"/robots/{nodes.robot_id}/distribute")
        out = nodes.outputs
        try:
            authorize_call(identity, rule, self.sec.anonymous)
            args = [
                ua.Variant(await nodes.inputs[n].read_value(), INPUTS[n][1])
                for n in ("Pose", "ExternalWrench", "Method", "Nu")
            ]
            outputs, _ = await self.methods.solve(nodes.robot_id, args)
        except (BadCall, CallRefused) as exc:
            self.counters.failures += 1
            if isinstance(exc, CallRefused):
                self.counters.refused += 1
                self.sec.audit.record(
                    identity,
                    "opcua.cycle",
                    robot_id=nodes.robot_id,
                    status=403,
                    refused=exc.message,
                )
            await self._stop(out, exc.message, seq)
            return exc.code
        except Exception as exc:  # a bug: logged, answered as a stop, the server goes on
            log.exception("OPC UA cycle failed", extra={"robot": nodes.robot_id})
            await self._stop(out, f"internal error ({type(exc).__name__})", seq)
            return ua.StatusCodes.BadInternalError
        self.counters.calls += 1
        for name, value in zip(
            ("Tensions", "DiagnosticTensions", "Status", "Action", "Message", "Model"),
            outputs,
            strict=True,
        ):
            await out[name].write_value(value)
        await out["Seq"].write_value(ua.Variant(seq, ua.VariantType.UInt64))
        return ua.StatusCodes.Good

    @staticmethod
    async def _stop(out: dict[str, Node], message: str, seq: Any) -> None:
        """Outputs that give nothing to apply: no tensions, a stop, the reason."""
        empty = ua.Variant([], ua.VariantType.Double, is_array=True)
        await out["Tensions"].write_value(empty)
        await out["DiagnosticTensions"].write_value(empty)
        await out["Action"].write_value(
            ua.Variant(ACTIONS.index("emergency_stop"), ua.VariantType.Int32)
        )
        await out["Message"].write_value(ua.Variant(message, ua.VariantType.String))
        await out["Seq"].write_value(ua.Variant(seq, ua.VariantType.UInt64))


__all__ = ["INPUTS", "CycleExchange", "CycleNodes"]
