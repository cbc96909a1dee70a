"""The OPC UA address space: one object per robot with its active model, typed and with units.

Layout (namespace :data:`NAMESPACE_URI`; string node ids ``ns=<i>;s=<path>``, stable across
restarts, so a PLC may store them)::

    Objects/CDPR                                   (object)
        Service/   Version, Ready, Robots, MethodCalls, MethodFailures, MethodsRefused
        Robots/                                    (folder)
            <robot id>/                            (object; node id prefix "Robots/<id>")
                ActiveModel/  ModelTag, RobotVersion, PayloadVersion, Mass [kg],
                              TMin [N] (m,), TMax [N] (m,), Cables, Dof, Redundancy,
                              GeometricModel, Motion
                Distribute(...)                    (method, service/opcua/methods.py)
                PlanStop(...), SetPayload(...)     (methods)
                Cycle/                             (service/opcua/cycle.py)
    Types/DataTypes/BaseDataType/Enumeration/TensionStatus, SafetyAction, StopStatus

Quantities with a unit are ``AnalogItemType`` variables whose ``EngineeringUnits`` property is
an ``EUInformation`` of the UNECE code (IEC 62541-8 §5.6.3: ``UnitId`` packs the code's three
ASCII characters, :func:`unit_id`). Statuses and actions are enumeration DataTypes (their
``EnumStrings`` and ``DataTypeDefinition``); the method outputs carry their integer values.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from asyncua import Node, Server, ua
from asyncua.common.instantiate_util import instantiate
from asyncua.common.structures104 import new_enum

from api_schemas.limits import MAX_MASS, MAX_TENSION
from service.model_state import ActiveModel
from solvers.tension.result import Status
from solvers.trajectory.types import StopStatus

NAMESPACE_URI = "urn:cdpr-service:opcua"
UNITS_NAMESPACE = "http://www.opcfoundation.org/UA/units/un/cefact"

#: (UNECE common code, display name, description) of the units the address space uses
NEWTON = ("NEW", "N", "newton")
METRE = ("MTR", "m", "metre")
RADIAN = ("C81", "rad", "radian")
KILOGRAM = ("KGM", "kg", "kilogram")

#: every status a distribution answers, in the order of the TensionStatus enumeration
STATUSES: tuple[str, ...] = tuple(s.value for s in Status)
ACTIONS: tuple[str, ...] = ("none", "emergency_stop")
#: every status a stop plan answers, in the order of the StopStatus enumeration
STOP_STATUSES: tuple[str, ...] = tuple(s.value for s in StopStatus)


def unit_id(code: str) -> int:
    """UnitId of a UNECE common code (IEC 62541-8 §5.6.3): its 2 or 3 ASCII characters, the
    first in the high byte (``"NEW"`` → 0x4E4557)."""
    value = 0
    for ch in code.upper():
        value = (value << 8) | ord(ch)
    return value


def eu_information(unit: tuple[str, str, str]) -> ua.EUInformation:
    code, display, description = unit
    return ua.EUInformation(
        NamespaceUri=UNITS_NAMESPACE,
        UnitId=unit_id(code),
        DisplayName=ua.LocalizedText(display),
        Description=ua.LocalizedText(description),
    )


def nid(ns: int, path: str) -> ua.NodeId:
    return ua.NodeId(path, ns)


@dataclass
class RobotNodes:
    """The nodes of one robot and the model tag they show."""

    robot_id: str
    obj: Node
    tag: str = ""
    values: dict[str, Node] = field(default_factory=dict)


@dataclass
class Types:
    """The namespace index and the enumeration DataTypes."""

    ns: int
    status_type: ua.NodeId
    action_type: ua.NodeId
    stop_type: ua.NodeId


async def add_enum(server: Server, ns: int, name: str, values: tuple[str, ...]) -> ua.NodeId:
    """An enumeration DataType with its DataTypeDefinition and EnumStrings."""
    node = await new_enum(server, ns, name, list(values))
    await node.add_property(
        nid(ns, f"Types/{name}/EnumStrings"),
        ua.QualifiedName("EnumStrings", 0),
        [ua.LocalizedText(v) for v in values],
        ua.VariantType.LocalizedText,
    )
    result: ua.NodeId = node.nodeid
    return result


async def add_types(server: Server) -> Types:
    ns = await server.register_namespace(NAMESPACE_URI)
    return Types(
        ns,
        await add_enum(server, ns, "TensionStatus", STATUSES),
        await add_enum(server, ns, "SafetyAction", ACTIONS),
        await add_enum(server, ns, "StopStatus", STOP_STATUSES),
    )


async def add_value(
    parent: Node, ns: int, path: str, name: str, value: Any, vtype: ua.VariantType
) -> Node:
    node = await parent.add_variable(
        nid(ns, path), ua.QualifiedName(name, ns), ua.Variant(value, vtype)
    )
    return node


async def add_analog(
    server: Server,
    parent: Node,
    ns: int,
    path: str,
    name: str,
    value: Any,
    unit: tuple[str, str, str],
    low: float,
    high: float,
) -> Node:
    """An ``AnalogItemType`` Double (scalar or array) with EURange and EngineeringUnits."""
    nodes = await instantiate(
        parent,
        server.get_node(ua.ObjectIds.AnalogItemType),
        nodeid=nid(ns, path),
        bname=ua.QualifiedName(name, ns),
        dname=ua.LocalizedText(name),
        idx=ns,
        instantiate_optional=False,
    )
    node: Node = nodes[0]
    await node.write_value(ua.Variant(value, ua.VariantType.Double))
    await (await node.get_child("0:EURange")).write_value(ua.Range(Low=low, High=high))
    await node.add_property(
        nid(ns, f"{path}/EngineeringUnits"),
        ua.QualifiedName("EngineeringUnits", 0),
        eu_information(unit),
        ua.VariantType.ExtensionObject,
    )
    return node


def model_values(model: ActiveModel) -> dict[str, tuple[Any, ua.VariantType]]:
    """The ActiveModel variables of a robot: name -> (value, variant type)."""
    robot = model.robot
    return {
        "ModelTag": (model.tag, ua.VariantType.String),
        "RobotVersion": (model.robot_version, ua.VariantType.Int64),
        "PayloadVersion": (model.payload_version, ua.VariantType.Int64),
        "Mass": (float(robot.platform.mass), ua.VariantType.Double),
        "TMin": ([float(v) for v in robot.t_min], ua.VariantType.Double),
        "TMax": ([float(v) for v in robot.t_max], ua.VariantType.Double),
        "Cables": (robot.m, ua.VariantType.UInt32),
        "Dof": (robot.dof, ua.VariantType.UInt32),
        "Redundancy": (robot.redundancy, ua.VariantType.Int32),
        "GeometricModel": (robot.own_model, ua.VariantType.String),
        "Motion": (robot.motion, ua.VariantType.String),
    }


_UNITS = {
    "Mass": (KILOGRAM, 0.0, MAX_MASS),
    "TMin": (NEWTON, 0.0, MAX_TENSION),
    "TMax": (NEWTON, 0.0, MAX_TENSION),
}


async def add_robot(server: Server, folder: Node, ns: int, model: ActiveModel) -> RobotNodes:
    """The object of one robot with its ActiveModel variables (the methods are added by the
    caller)."""
    rid = model.record.id
    base = f"Robots/{rid}"
    obj = await folder.add_object(nid(ns, base), ua.QualifiedName(rid, ns))
    am = await obj.add_object(nid(ns, f"{base}/ActiveModel"), ua.QualifiedName("ActiveModel", ns))
    nodes = RobotNodes(rid, obj, model.tag)
    for name, (value, vtype) in model_values(model).items():
        path = f"{base}/ActiveModel/{name}"
        if name in _UNITS:
            unit, low, high = _UNITS[name]
            nodes.values[name] = await add_analog(
                server, am, ns, path, name, value, unit, low, high
            )
        else:
            nodes.values[name] = await add_value(am, ns, path, name, value, vtype)
    return nodes


async def update_robot(nodes: RobotNodes, model: ActiveModel) -> bool:
    """Write a robot's variables when its active model changed; True when it did. The
    ModelTag is written last: a client that sees the new tag sees the new values."""
    if nodes.tag == model.tag:
        return False
    values = model_values(model)
    for name, (value, vtype) in values.items():
        if name != "ModelTag":
            await nodes.values[name].write_value(ua.Variant(value, vtype))
    await nodes.values["ModelTag"].write_value(ua.Variant(model.tag, ua.VariantType.String))
    nodes.tag = model.tag
    return True


__all__ = [
    "ACTIONS",
    "NAMESPACE_URI",
    "STATUSES",
    "STOP_STATUSES",
    "RobotNodes",
    "Types",
    "add_robot",
    "add_types",
    "eu_information",
    "unit_id",
    "update_robot",
]
