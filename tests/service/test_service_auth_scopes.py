"""Every route against every scope, driven by the OpenAPI: the scope a route declares
(``x-scope``) is the scope it enforces — allowed callers get past authorisation, the others get
403 ``insufficient_scope`` (401 without a token) — plus the anonymous policies and the stream."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from service.app import create_app
from service.security.scopes import Scope, grants, route_rule
from service.settings import Settings
from tests.testlib import stream_refused

ADMIN = "scopes-admin-token-77"
OPENAPI = create_app(Settings(db_path=Path("/nonexistent/never-opened.sqlite3"))).openapi()
OPERATIONS = sorted(
    (method.upper(), path)
    for path, item in OPENAPI["paths"].items()
    for method in item
    if method in ("get", "post", "put", "delete", "patch")
)
SCOPES = [s.value for s in Scope]
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]

# pinned: what the issue asks for, independent of the rule table
EXPECTED = {
    ("GET", "/api/v1/robots"): "read",
    ("POST", "/api/v1/robots/{robot_id}/workspace/plot"): "read",
    ("POST", "/api/v1/robots/{robot_id}/distribute"): "operate",
    ("POST", "/api/v1/robots/{robot_id}/polygon"): "operate",
    ("POST", "/api/v1/robots/{robot_id}/emergency-stop"): "operate",
    ("POST", "/api/v1/robots/{robot_id}/trajectories/point-to-point"): "operate",
    ("POST", "/api/v1/stream-tickets"): "operate",
    ("POST", "/api/v1/robots"): "configure",
    ("PUT", "/api/v1/robots/{robot_id}"): "configure",
    ("DELETE", "/api/v1/robots/{robot_id}"): "configure",
    ("POST", "/api/v1/robots/{robot_id}/calibration/jobs"): "configure",
    ("GET", "/api/v1/tokens"): "admin",
    ("POST", "/api/v1/tokens"): "admin",
    ("DELETE", "/api/v1/tokens/{name}"): "admin",
    ("GET", "/api/v1/audit"): "admin",
    ("GET", "/api/v1/health"): None,
    ("GET", "/api/v1/ready"): None,
}


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, dict]]:
    """An app where callers without a token get nothing, and one token per scope."""
    app = create_app(
        Settings(
            db_path=tmp_path_factory.mktemp("scopes") / "db.sqlite3",
            token=SecretStr(ADMIN),
            anonymous="none",
            log_json=False,
            log_level="critical",
        )
    )
    with TestClient(app, raise_server_exceptions=False) as tc:
        tokens = {}
        for scope in SCOPES:
            r = tc.post(
                "/api/v1/tokens",
                json={"name": f"only-{scope}", "scopes": [scope]},
                headers={"Authorization": f"Bearer {ADMIN}"},
            )
            assert r.status_code == 201
            tokens[scope] = r.json()["token"]
        yield tc, tokens


def refused(tc: TestClient, url: str, headers: dict[str, str] | None = None) -> bool:
    """True when the server closes the stream instead of answering a message."""
    return stream_refused(tc, url, POSE, headers)


def _call(tc: TestClient, method: str, path: str, token: str | None) -> tuple[int, str]:
    url = re.sub(r"\{[^}]+\}", "zz-none", path)  # unknown ids: allowed callers get 404/422
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    kw: dict[str, object] = {} if method in ("GET", "DELETE") else {"json": {}}
    r = tc.request(method, url, headers=headers, **kw)  # type: ignore[arg-type]
    try:
        code = str(r.json().get("error", {}).get("code", ""))
    except ValueError:
        code = ""
    return r.status_code, code


def test_every_operation_declares_its_scope() -> None:
    assert OPENAPI["components"]["securitySchemes"]["bearer"] == {
        "type": "http",
        "scheme": "bearer",
        "description": OPENAPI["components"]["securitySchemes"]["bearer"]["description"],
    }
    for method, path in OPERATIONS:
        op = OPENAPI["paths"][path][method.lower()]
        assert "x-scope" in op, (method, path)
        rule = route_rule(method, path.removeprefix("/api/v1"))
        assert op["x-scope"] == (rule.scope.value if rule.scope else None)
        assert (op["security"] == []) == (op["x-scope"] is None)
        if op["x-scope"]:
            assert f"Scope: `{op['x-scope']}`" in op["description"]
    for key, scope in EXPECTED.items():
        assert OPENAPI["paths"][key[1]][key[0].lower()]["x-scope"] == scope, key


@pytest.mark.parametrize(("method", "path"), OPERATIONS)
def test_route_against_every_scope(world: tuple[TestClient, dict], method: str, path: str) -> None:
    tc, tokens = world
    needed = OPENAPI["paths"][path][method.lower()]["x-scope"]
    status, code = _call(tc, method, path, None)
    if needed is None:
        assert status != 401
    else:
        assert (status, code) == (401, "unauthorized"), "anonymous"
    for scope in SCOPES:
        status, code = _call(tc, method, path, tokens[scope])
        if grants(frozenset({Scope(scope)}), Scope(needed) if needed else None):
            assert status != 401, (scope, status, code)
            assert code != "insufficient_scope", (scope, status, code)
        else:
            assert (status, code) == (403, "insufficient_scope"), scope


@pytest.mark.parametrize("scope", SCOPES)
def test_stream_needs_operate(world: tuple[TestClient, dict], scope: str) -> None:
    tc, tokens = world
    url = "/api/v1/robots/rowc/stream"
    headers = {"Authorization": f"Bearer {tokens[scope]}"}
    if scope in ("operate", "admin"):
        with tc.websocket_connect(url, headers=headers or {}) as ws:
            ws.send_json({"seq": 1, "pose": POSE})
            assert ws.receive_json()["seq"] == 1
    else:
        assert refused(tc, url, headers)


def test_default_policy_keeps_reads_and_stateless_computations_open(tmp_path: Path) -> None:
    """CDPR_ANONYMOUS=compute (default): what was open before named tokens stays open."""
    app = create_app(
        Settings(
            db_path=tmp_path / "d.sqlite3",
            token=SecretStr(ADMIN),
            log_json=False,
            log_level="critical",
        )
    )
    with TestClient(app) as tc:
        assert tc.get("/api/v1/robots").status_code == 200
        assert tc.post("/api/v1/robots/rowc/distribute", json={"pose": POSE}).status_code == 200
        assert tc.post("/api/v1/robots/rowc/estimation/sessions", json={}).status_code == 401
        assert tc.get("/api/v1/audit").status_code == 401
        assert tc.post("/api/v1/stream-tickets", json={"robot_id": "rowc"}).status_code == 401
        # a wrong token is an error even where no token is needed
        assert tc.get("/api/v1/robots", headers={"Authorization": "Bearer nope"}).status_code == 401
        assert refused(tc, "/api/v1/robots/rowc/stream")


def test_read_policy_closes_computations(tmp_path: Path) -> None:
    app = create_app(
        Settings(
            db_path=tmp_path / "r.sqlite3",
            token=SecretStr(ADMIN),
            anonymous="read",
            log_json=False,
            log_level="critical",
        )
    )
    with TestClient(app) as tc:
        assert tc.get("/api/v1/robots").status_code == 200
        assert tc.post("/api/v1/robots/rowc/distribute", json={"pose": POSE}).status_code == 401
        assert tc.get("/api/v1/health").status_code == 200


def test_without_any_token_loopback_does_everything(tmp_path: Path) -> None:
    app = create_app(Settings(db_path=tmp_path / "n.sqlite3", log_json=False, log_level="critical"))
    with TestClient(app) as tc:
        assert tc.get("/api/v1/tokens").status_code == 200
        r = tc.post("/api/v1/stream-tickets", json={"robot_id": "rowc"})
        assert r.status_code == 201
        with tc.websocket_connect(f"/api/v1/robots/rowc/stream?ticket={r.json()['ticket']}") as ws:
            ws.send_json({"seq": 3, "pose": POSE})
            assert ws.receive_json()["seq"] == 3
        entries = tc.get("/api/v1/audit").json()["entries"]
        assert {e["actor"] for e in entries} == {"local"}
