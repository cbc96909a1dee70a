"""The control stream's protocol as an AsyncAPI 3.0 document, written from the service's side.

Served next to the OpenAPI (``GET /api/v1/asyncapi.json``) and generated from
:mod:`api_schemas.stream` (messages, closed sets, close codes, subprotocols), so it cannot
drift from what the server and the client speak.

The document describes the *service*: it **receives** one state message per control cycle on
the channel and answers each with one reply on the same channel, in order — the operation
``receiveState`` carries that pairing as its ``reply``, and every message names ``seq`` as its
correlation id (``$message.payload#/seq``). Each message exists once per encoding: JSON text
frames (``application/json``, subprotocol ``cdpr.v1.json``) and msgpack binary frames
(``application/msgpack``, ``cdpr.v1.msgpack``), same payload schema. ``status``, ``action`` and
``method`` are enums, and the close codes are the schema ``CloseCode`` (also listed on the
channel as ``x-close-codes``). The server's host and port are variables: the HTTP port, or the
stream plane's port that ``GET /api/v1/ready`` advertises as ``detail.stream_port``.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from api_schemas.paths import API_PREFIX, API_VERSION
from api_schemas.stream import (
    ACTIONS,
    CLOSE_INTERNAL_ERROR,
    CLOSE_NORMAL,
    CLOSE_POLICY,
    CLOSE_REVOKED,
    CLOSE_SLOW_READER,
    CLOSE_UNKNOWN_ROBOT,
    ERROR_STATUSES,
    REPLY_STATUSES,
    STREAM_METHODS,
    SUBPROTOCOL_JSON,
    SUBPROTOCOL_MSGPACK,
    StreamErrorReply,
    StreamMessage,
    StreamReply,
)

REF = "#/components/schemas/{model}"
CHANNEL = "controlStream"
#: content types of the two encodings, by the name the messages carry as a suffix
CONTENT_TYPES = {"Json": "application/json", "Msgpack": "application/msgpack"}
#: query parameters of the websocket URL: name -> (JSON schema, description)
QUERY: dict[str, tuple[dict[str, Any], str]] = {
    "encoding": (
        {"type": "string", "enum": ["json", "msgpack"], "default": "json"},
        "frame encoding when no subprotocol is negotiated",
    ),
    "method": (
        {"type": "string", "enum": list(STREAM_METHODS), "default": "barycenter"},
        "the session's distribution method (a message may override it)",
    ),
    "nu": (
        {"type": "number", "minimum": 0, "exclusiveMaximum": 1},
        "the session's ν for the intermediate method",
    ),
    "model": (
        {"type": "string", "enum": ["I", "II"]},
        "geometric model (default: the robot's own, II with swivel pulleys)",
    ),
    "check_interference": (
        {"type": "string", "enum": ["true", "false"], "default": "false"},
        "check every message's pose for interference (worst clearance and pair in each "
        "reply; status interference below the margin); refused (1008) when the robot's pair "
        "count puts the check above its per-message budget",
    ),
    "interference_margin": (
        {"type": "number", "minimum": -10, "maximum": 10, "default": 0},
        "with check_interference: a pose interferes below this clearance [m]",
    ),
    "robot_version": (
        {"type": "string", "pattern": "^[0-9]{1,9}$"},
        "compute with this robot version for the whole stream (default: follow the active model)",
    ),
    "payload_version": (
        {"type": "string", "pattern": "^[0-9]{1,9}$"},
        "compute with this payload version (0: no payload) for the whole stream",
    ),
    "ticket": (
        {"type": "string"},
        "single-use stream ticket from POST /api/v1/stream-tickets (browsers)",
    ),
    "token": (
        {"type": "string"},
        "fallback for clients that cannot send the Authorization header (redacted in "
        "logs; prefer the header or a ticket)",
    ),
}
#: close code -> when the service closes with it
CLOSE_CODES = {
    CLOSE_NORMAL: "the client closed the stream",
    CLOSE_POLICY: "refused at open: bad or missing token, cross-origin page, invalid session "
    "parameter",
    CLOSE_INTERNAL_ERROR: "the server failed while opening the stream (logged)",
    CLOSE_REVOKED: "the stream's token was revoked or rotated (closed before the next reply)",
    CLOSE_UNKNOWN_ROBOT: "refused at open: no robot with that id (or no such pinned version)",
    CLOSE_SLOW_READER: "slow reader: the client left the in-flight limit of replies "
    "(CDPR_STREAM_MAX_IN_FLIGHT, 64) unread for "
    "CDPR_STREAM_SLOW_READER_TIMEOUT_S (10 s)",
}
#: payload field -> its closed set, per message schema
ENUMS: dict[str, dict[str, tuple[str, ...]]] = {
    "StreamMessage": {"method": STREAM_METHODS},
    "StreamReply": {"status": REPLY_STATUSES, "action": ACTIONS},
    "StreamErrorReply": {"status": ERROR_STATUSES},
    "StreamError": {"code": ERROR_STATUSES},
}
#: message name -> (payload model, title, summary)
MESSAGES: dict[str, tuple[type[BaseModel], str, str]] = {
    "state": (StreamMessage, "Controller state", "the controller's state for one control cycle"),
    "reply": (
        StreamReply,
        "Tension reply",
        "the tensions for that cycle, or a status with action emergency_stop",
    ),
    "errorReply": (
        StreamErrorReply,
        "Error reply",
        "the message could not be answered with tensions (malformed, invalid input, "
        "internal error): action emergency_stop, the stream goes on",
    ),
}


def _enum_schema(schema: dict[str, Any], values: tuple[str, ...]) -> None:
    """Restrict a string property (or a nullable one: ``anyOf`` string / null) to ``values``."""
    for branch in schema.get("anyOf", [schema]):
        if branch.get("type") == "string" or "const" in branch:
            branch.pop("const", None)
            branch["type"] = "string"
            branch["enum"] = list(values)
            return
    raise ValueError(f"not a string property: {schema}")


def _schemas() -> dict[str, Any]:
    """The payload schemas (and their definitions) with the closed sets as enums; reply
    schemas are closed (no property beyond the documented ones)."""
    out: dict[str, Any] = {}
    for model, _, _ in MESSAGES.values():
        schema = model.model_json_schema(ref_template=REF)
        out.update(schema.pop("$defs", {}))
        out[model.__name__] = schema
    for name, fields in ENUMS.items():
        props = out[name]["properties"]
        for field, values in fields.items():
            _enum_schema(props[field], values)
    for name in ("StreamReply", "StreamErrorReply", "StreamError"):
        out[name]["additionalProperties"] = False
    out["CloseCode"] = {
        "type": "integer",
        "enum": list(CLOSE_CODES),
        "description": "; ".join(f"{code}: {text}" for code, text in CLOSE_CODES.items()),
    }
    return out


def _messages() -> dict[str, Any]:
    """One message per name and encoding (``stateJson``, ``stateMsgpack``, …)."""
    out: dict[str, Any] = {}
    for name, (model, title, summary) in MESSAGES.items():
        for suffix, content_type in CONTENT_TYPES.items():
            out[name + suffix] = {
                "name": f"{model.__name__}{suffix}",
                "title": f"{title} ({content_type})",
                "summary": summary,
                "contentType": content_type,
                "correlationId": {"$ref": "#/components/correlationIds/seq"},
                "payload": {"$ref": REF.format(model=model.__name__)},
            }
    return out


def _refs(names: tuple[str, ...]) -> list[dict[str, str]]:
    return [
        {"$ref": f"#/channels/{CHANNEL}/messages/{name}{suffix}"}
        for name in names
        for suffix in CONTENT_TYPES
    ]


def stream_asyncapi(version: str = "0") -> dict[str, Any]:
    """AsyncAPI 3.0 document of ``{API_PREFIX}/robots/{robot_id}/stream`` from the service's
    side (module doc); ``version`` is the service's version."""
    address = f"{API_PREFIX}/robots/{{robot_id}}/stream"
    query = {
        "type": "object",
        "properties": {
            name: {**schema, "description": text} for name, (schema, text) in QUERY.items()
        },
    }
    headers = {
        "type": "object",
        "properties": {
            "Authorization": {
                "type": "string",
                "pattern": "^Bearer .+$",
                "description": "the bearer token (or ?ticket= / ?token=)",
            },
            "Sec-WebSocket-Protocol": {
                "type": "string",
                "enum": [SUBPROTOCOL_JSON, SUBPROTOCOL_MSGPACK],
                "description": "the encoding (else ?encoding=)",
            },
        },
    }
    server_vars = {
        "host": {"default": "127.0.0.1", "description": "the service's host"},
        "port": {
            "default": "8000",
            "description": "the HTTP port, or the stream plane's port "
            "(GET /api/v1/ready: detail.stream_port)",
        },
    }
    messages = _messages()
    return {
        "asyncapi": "3.0.0",
        "info": {
            "title": "CDPR service control stream",
            "version": version,
            "description": (
                "The service receives one state message per control cycle and answers each "
                "with one reply carrying the same `seq`, in order, before it reads the next. "
                'A reply without applicable tensions says `action: "emergency_stop"` with a '
                "`status`: the solver's status for physics (infeasible, singular, …) and "
                "solver failures (`solver_error`), the error code for an error reply; a bad "
                "message never ends the stream. Refusals accept the websocket, then close it "
                "with a code (schema `CloseCode`). Each connection may leave at most the "
                "in-flight limit of replies unread; then the server stops reading it until the "
                "client reads (back-pressure to that client only). Encodings: subprotocol "
                f"`{SUBPROTOCOL_JSON}` (JSON text frames, `application/json`) or "
                f"`{SUBPROTOCOL_MSGPACK}` (msgpack binary frames, `application/msgpack`), "
                "same field names; without a subprotocol, `?encoding=`. Authentication: the "
                "`Authorization: Bearer` header, a `?ticket=`, or `?token=` as a fallback."
            ),
        },
        "defaultContentType": "application/json",
        "servers": {
            "service": {
                "host": "{host}:{port}",
                "protocol": "ws",
                "variables": server_vars,
                "description": "the service, plain websocket",
            },
            "serviceTls": {
                "host": "{host}:{port}",
                "protocol": "wss",
                "variables": server_vars,
                "description": "the service behind a TLS-terminating proxy",
            },
        },
        "channels": {
            CHANNEL: {
                "address": address,
                "title": "Control stream of one robot",
                "servers": [{"$ref": "#/servers/service"}, {"$ref": "#/servers/serviceTls"}],
                "parameters": {"robot_id": {"description": "robot id (GET /api/v1/robots)"}},
                "messages": {name: {"$ref": f"#/components/messages/{name}"} for name in messages},
                "bindings": {
                    "ws": {
                        "method": "GET",
                        "query": query,
                        "headers": headers,
                        "bindingVersion": "0.1.0",
                    }
                },
                "x-close-codes": {str(code): text for code, text in CLOSE_CODES.items()},
            }
        },
        "operations": {
            "receiveState": {
                "action": "receive",
                "channel": {"$ref": f"#/channels/{CHANNEL}"},
                "title": "One control cycle",
                "summary": "receive the controller's state; answer it with one reply (same "
                "seq, same encoding), in order",
                "messages": _refs(("state",)),
                "reply": {
                    "channel": {"$ref": f"#/channels/{CHANNEL}"},
                    "messages": _refs(("reply", "errorReply")),
                },
            },
        },
        "components": {
            "messages": messages,
            "schemas": _schemas(),
            "correlationIds": {
                "seq": {
                    "location": "$message.payload#/seq",
                    "description": "the reply echoes the state message's `seq` (null in an error "
                    "reply to a message without a readable seq)",
                }
            },
        },
        "x-api-version": API_VERSION,
    }


__all__ = ["CLOSE_CODES", "CONTENT_TYPES", "ENUMS", "MESSAGES", "QUERY", "stream_asyncapi"]
