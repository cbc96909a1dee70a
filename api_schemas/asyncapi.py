"""The control stream's protocol as an AsyncAPI 3.0 document, built from the wire models.

Served next to the OpenAPI (``GET /api/v1/asyncapi.json``); generated from
:mod:`api_schemas.stream` (messages, close codes, subprotocols), so it cannot drift from what
the server and the client speak.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from api_schemas.paths import API_PREFIX, API_VERSION
from api_schemas.stream import (
    CLOSE_INTERNAL_ERROR,
    CLOSE_POLICY,
    CLOSE_SLOW_READER,
    CLOSE_UNKNOWN_ROBOT,
    SUBPROTOCOL_JSON,
    SUBPROTOCOL_MSGPACK,
    StreamErrorReply,
    StreamMessage,
    StreamReply,
)

REF = "#/components/schemas/{model}"
CHANNEL = "controlStream"
#: query parameters of the websocket URL: name -> (JSON schema, description)
QUERY: dict[str, tuple[dict[str, Any], str]] = {
    "encoding": ({"type": "string", "enum": ["json", "msgpack"], "default": "json"},
                 "frame encoding when no subprotocol is negotiated"),
    "method": ({"type": "string", "default": "barycenter"},
               "the session's distribution method (a message may override it)"),
    "nu": ({"type": "number", "minimum": 0, "exclusiveMaximum": 1},
           "the session's ν for the intermediate method"),
    "model": ({"type": "string", "enum": ["I", "II"]}, "geometric model"),
    "ticket": ({"type": "string"},
               "single-use stream ticket from POST /api/v1/stream-tickets (browsers)"),
    "token": ({"type": "string"},
              "fallback for clients that cannot send the Authorization header (redacted in "
              "logs; prefer the header or a ticket)"),
}
CLOSE_CODES = {
    CLOSE_POLICY: "refused: bad or missing token, cross-origin page, invalid session parameter",
    CLOSE_UNKNOWN_ROBOT: "refused: no robot with that id",
    CLOSE_INTERNAL_ERROR: "the server failed while opening the stream (logged)",
}
#: close codes of a running stream
RUNNING_CLOSE_CODES = {
    4401: "the token was revoked or rotated",
    CLOSE_SLOW_READER: "slow reader: the client left the in-flight limit of replies "
                       "(CDPR_STREAM_MAX_IN_FLIGHT, 64) unread for CDPR_STREAM_SLOW_READER_"
                       "TIMEOUT_S (10 s)",
}


def _schemas(*models: type[BaseModel]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for model in models:
        schema = model.model_json_schema(ref_template=REF)
        out.update(schema.pop("$defs", {}))
        out[model.__name__] = schema
    return out


def stream_asyncapi(version: str = "0") -> dict[str, Any]:
    """AsyncAPI 3.0 document of ``{API_PREFIX}/robots/{robot_id}/stream``; ``version`` is the
    service's version."""
    address = f"{API_PREFIX}/robots/{{robot_id}}/stream"
    query = {"type": "object", "properties": {
        name: {**schema, "description": text} for name, (schema, text) in QUERY.items()}}
    close = "; ".join(f"{code}: {text}" for code, text in CLOSE_CODES.items())
    running = "; ".join(f"{code}: {text}" for code, text in RUNNING_CLOSE_CODES.items())
    return {
        "asyncapi": "3.0.0",
        "info": {
            "title": "CDPR service control stream",
            "version": version,
            "description": (
                "One message per control cycle, one reply per message with the same `seq`, in "
                "order. A reply without applicable tensions says `action: \"emergency_stop\"` "
                "with a `status` (error replies: the error code; solver failures and singular "
                "or infeasible physics: the solver's status); a bad message never ends the "
                f"stream. Refusals accept the websocket, then close it with a code: {close}. "
                "Each connection may leave at most the in-flight limit of replies unread; then "
                "the server stops reading it until the client reads (back-pressure to that "
                f"client only). A running stream is closed with: {running}. "
                f"Subprotocols: `{SUBPROTOCOL_JSON}` (JSON text frames), `{SUBPROTOCOL_MSGPACK}` "
                "(msgpack binary frames, same field names). Authentication: the "
                "`Authorization: Bearer` header, a `?ticket=`, or `?token=` as a fallback."),
        },
        "servers": {"service": {"host": "127.0.0.1:8000", "protocol": "ws",
                                "description": "the HTTP port, or the stream plane's port "
                                               "advertised by /api/v1/ready (detail.stream_port)"}},
        "channels": {CHANNEL: {
            "address": address,
            "parameters": {"robot_id": {"description": "robot id (GET /api/v1/robots)"}},
            "messages": {
                "state": {"$ref": "#/components/messages/state"},
                "reply": {"$ref": "#/components/messages/reply"},
                "errorReply": {"$ref": "#/components/messages/errorReply"},
            },
            "bindings": {"ws": {"method": "GET", "query": query, "bindingVersion": "0.1.0"}},
        }},
        "operations": {
            "sendState": {"action": "send", "channel": {"$ref": f"#/channels/{CHANNEL}"},
                          "summary": "the controller's state for one cycle",
                          "messages": [{"$ref": f"#/channels/{CHANNEL}/messages/state"}]},
            "receiveReply": {"action": "receive", "channel": {"$ref": f"#/channels/{CHANNEL}"},
                             "summary": "the tensions for that cycle, or an error reply",
                             "messages": [
                                 {"$ref": f"#/channels/{CHANNEL}/messages/reply"},
                                 {"$ref": f"#/channels/{CHANNEL}/messages/errorReply"}]},
        },
        "components": {
            "messages": {
                "state": {"name": "StreamMessage", "payload": {"$ref": REF.format(
                    model="StreamMessage")}, "contentType": "application/json"},
                "reply": {"name": "StreamReply", "payload": {"$ref": REF.format(
                    model="StreamReply")}, "contentType": "application/json"},
                "errorReply": {"name": "StreamErrorReply", "payload": {"$ref": REF.format(
                    model="StreamErrorReply")}, "contentType": "application/json"},
            },
            "schemas": _schemas(StreamMessage, StreamReply, StreamErrorReply),
        },
        "x-api-version": API_VERSION,
    }


__all__ = ["CLOSE_CODES", "QUERY", "RUNNING_CLOSE_CODES", "stream_asyncapi"]
