"""OPC UA (IEC 62541) beside REST and the stream: the same robots, rules, scopes and audit.

A PLC's own OPC UA client browses the robots and their active models (typed variables with
engineering units), calls ``Distribute`` and ``SetPayload`` and subscribes to the variables;
no gateway has to be written. Off by default: ``CDPR_OPCUA_PORT`` or ``cdpr serve --opcua``.

* service/opcua/plane.py — the server's thread and event loop, security policies, certificates,
  the refresh of the address space; started and stopped by the app's lifespan.
* service/opcua/nodes.py — the address space (namespace, robots, units, enumerations).
* service/opcua/methods.py — the methods: REST's request schemas and domain calls, the reply
  rule of service/convert.py, Bad status codes with diagnostics for bad input.
* service/opcua/access.py — sessions authenticated by the service's tokens, the scopes of the
  REST routes each method mirrors, an audit entry per call.

The user's guide is docs/opcua.md.
"""

from service.opcua.plane import OpcUaPlane

__all__ = ["OpcUaPlane"]
