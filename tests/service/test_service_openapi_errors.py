"""The OpenAPI tells the truth about errors: every documented 4xx/5xx body is ErrorResponse, and
real error answers (a table of requests that fail on purpose) have a status the operation
documents and a body of that shape. The stream's AsyncAPI is served and built from the models."""

from __future__ import annotations

import copy
import re
from typing import Any

import pytest
from fastapi.testclient import TestClient

from api_schemas.common import ErrorResponse
from api_schemas.stream import CLOSE_POLICY, CLOSE_UNKNOWN_ROBOT, StreamReply

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
ERROR_REF = "#/components/schemas/ErrorResponse"


@pytest.fixture(scope="module")
def schema(client: TestClient) -> dict[str, Any]:
    r = client.get("/openapi.json")
    assert r.status_code == 200
    return r.json()  # type: ignore[no-any-return]


def _operation(schema: dict[str, Any], method: str, url: str) -> dict[str, Any]:
    """The operation whose path template matches ``url``."""
    for template, item in schema["paths"].items():
        pattern = "^" + re.sub(r"\{[^}]+\}", "[^/]+", template) + "$"
        if re.match(pattern, url) and method in item:
            return item[method]  # type: ignore[no-any-return]
    raise AssertionError(f"{method.upper()} {url} is not in the OpenAPI")


def test_every_documented_error_is_an_error_response(schema: dict[str, Any]) -> None:
    """Every 4xx/5xx body is an ErrorResponse (but /ready's 503: its Health body)."""
    assert "ErrorResponse" in schema["components"]["schemas"]
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    checked = 0
    for path, item in schema["paths"].items():
        for method, op in item.items():
            for status, resp in op.get("responses", {}).items():
                if status[0] in "45" and (path, status) != ("/api/v1/ready", "503"):
                    ref = resp["content"]["application/json"]["schema"]["$ref"]
                    assert ref == ERROR_REF, (method, path, status)
                    checked += 1
            assert "500" in op["responses"], (method, path)
    assert checked > 50


def _robot(client: TestClient, rowc_definition: dict[str, Any], name: str) -> str:
    d = copy.deepcopy(rowc_definition)
    d["name"] = name
    r = client.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def test_real_error_answers_match_the_schema(
    client: TestClient, schema: dict[str, Any], rowc_definition: dict[str, Any]
) -> None:
    rid = _robot(client, rowc_definition, "OpenAPI-Errors")
    d = copy.deepcopy(rowc_definition)
    d["name"] = "OpenAPI-Errors"
    cases: list[tuple[str, str, dict[str, Any], int]] = [
        ("get", "/api/v1/robots/no-such-robot", {}, 404),
        ("get", "/api/v1/jobs/no-such-job", {}, 404),
        ("post", "/api/v1/robots/rowc/distribute", {"json": {"pose": [1, 2]}}, 422),
        (
            "post",
            "/api/v1/robots/rowc/distribute",
            {"content": b"{not json", "headers": {"Content-Type": "application/json"}},
            422,
        ),
        (
            "post",
            "/api/v1/robots/rowc/distribute",
            {"json": {"pose": ROWC_POSE, "method": "no_such_method"}},
            422,
        ),
        ("post", "/api/v1/robots/no-such-robot/distribute", {"json": {"pose": ROWC_POSE}}, 404),
        ("delete", "/api/v1/robots/romp", {}, 401),
        ("delete", "/api/v1/robots/romp", {"headers": AUTH}, 403),
        ("post", "/api/v1/robots", {"json": {"definition": d}, "headers": AUTH}, 409),
        (
            "put",
            f"/api/v1/robots/{rid}",
            {"json": {"definition": d}, "headers": {**AUTH, "If-Match": '"999"'}},
            409,
        ),
        (
            "post",
            "/api/v1/robots/rowc/distribute",
            {
                "content": b"[" + b"0," * 1_100_000 + b"0]",
                "headers": {"Content-Type": "application/json"},
            },
            413,
        ),
    ]
    for method, url, kw, expected in cases:
        r = client.request(method.upper(), url, **kw)
        assert r.status_code == expected, (method, url, r.status_code, r.text[:300])
        op = _operation(schema, method, url)
        assert str(r.status_code) in op["responses"], (method, url, r.status_code)
        body = ErrorResponse.model_validate(r.json())
        assert body.error.code
        assert body.error.message
        assert body.errors, "errors lists at least the first error"
    assert client.delete(f"/api/v1/robots/{rid}", headers=AUTH).status_code == 200


def test_asyncapi_document_of_the_stream(client: TestClient) -> None:
    r = client.get("/api/v1/asyncapi.json")
    assert r.status_code == 200
    doc = r.json()
    assert doc["asyncapi"].startswith("3.")
    channel = doc["channels"]["controlStream"]
    assert channel["address"] == "/api/v1/robots/{robot_id}/stream"
    schemas = doc["components"]["schemas"]
    assert {"StreamMessage", "StreamReply", "StreamErrorReply"} <= set(schemas)
    assert set(schemas["StreamMessage"]["required"]) >= {"seq", "pose"}
    close = doc["components"]["schemas"]["CloseCode"]
    assert {CLOSE_POLICY, CLOSE_UNKNOWN_ROBOT} <= set(close["enum"])
    assert f"{CLOSE_POLICY}:" in close["description"]
    # a real reply has exactly the documented fields
    with client.websocket_connect("/api/v1/robots/rowc/stream", headers=AUTH) as ws:
        ws.send_json({"seq": 1, "pose": ROWC_POSE})
        reply = ws.receive_json()
    StreamReply.model_validate(reply)
    assert set(reply) <= set(schemas["StreamReply"]["properties"])
    assert set(schemas["StreamReply"]["required"]) <= set(reply)
