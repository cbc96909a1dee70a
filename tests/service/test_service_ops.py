"""Health, readiness, metrics, auth, limits, CORS, loopback-only default, no stack traces."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from service.app import create_app
from service.db import MIGRATIONS
from service.server import BindRefused, check_bind, serve
from service.settings import Settings


def test_health_ready_metrics(client: TestClient) -> None:
    assert client.get("/api/v1/health").json()["status"] == "ok"
    ready = client.get("/api/v1/ready").json()
    assert ready["status"] == "ok"
    assert ready["detail"]["schema_version"] == str(len(MIGRATIONS))
    client.post("/api/v1/robots/rowc/geometry", json={})
    text = client.get("/api/v1/metrics").text
    assert (
        'cdpr_http_request_duration_seconds_bucket{le="0.0005",method="POST",'
        'route="/api/v1/robots/{robot_id}/geometry",status="200"}' in text
    )
    for name in (
        "cdpr_stream_cycle_seconds",
        "cdpr_stream_deadline_misses",
        "cdpr_jobs",
        "cdpr_streams_open",
    ):
        assert name in text
    assert client.get("/docs").status_code == 200
    spec = client.get("/openapi.json").json()
    assert "/api/v1/robots/{robot_id}/distribute" in spec["paths"]


def test_mutations_need_the_token(client: TestClient, rowc_definition: dict, auth: dict) -> None:
    d = dict(rowc_definition, name="authbot")
    for headers in ({}, {"Authorization": "Bearer nope"}, {"Authorization": "Basic abc"}):
        r = client.post("/api/v1/robots", json={"definition": d}, headers=headers)
        assert r.status_code == 401
        assert r.headers["www-authenticate"] == "Bearer"
    assert client.post("/api/v1/robots", json={"definition": d}, headers=auth).status_code == 201
    assert client.delete("/api/v1/robots/authbot").status_code == 401
    assert client.delete("/api/v1/jobs/whatever").status_code == 401
    # reads and computations are open
    assert client.get("/api/v1/robots/authbot").status_code == 200
    assert client.post("/api/v1/robots/authbot/geometry", json={}).status_code == 200


def test_request_size_limit(tmp_path: Path) -> None:
    app = create_app(
        Settings(
            db_path=tmp_path / "db.sqlite3",
            max_request_bytes=2048,
            log_json=False,
            log_level="warning",
        )
    )
    with TestClient(app) as c:
        r = c.post(
            "/api/v1/robots/rowc/cable-lengths", json={"poses": [[1.5, 0.35, 0.59, 0, 0, 0]] * 200}
        )
        assert r.status_code == 413
        assert r.json()["error"]["code"] == "limit_exceeded"
        # CORS is off by default
        r = c.get("/api/v1/health", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in r.headers


def test_cors_when_configured(tmp_path: Path) -> None:
    app = create_app(
        Settings(
            db_path=tmp_path / "db.sqlite3",
            cors_origins=["https://hmi"],
            log_json=False,
            log_level="warning",
        )
    )
    with TestClient(app) as c:
        r = c.get("/api/v1/health", headers={"Origin": "https://hmi"})
        assert r.headers["access-control-allow-origin"] == "https://hmi"


def test_loopback_only_without_token(tmp_path: Path) -> None:
    check_bind(Settings(host="127.0.0.1"))
    check_bind(Settings(host="::1"))
    check_bind(Settings(host="0.0.0.0", token=SecretStr("x")))  # noqa: S104
    with pytest.raises(BindRefused):
        check_bind(Settings(host="0.0.0.0"))  # noqa: S104
    tf = tmp_path / "token"
    tf.write_text("from-file\n")
    s = Settings(host="10.1.2.3", token_file=tf)
    check_bind(s)
    assert s.resolved_token() == "from-file"
    assert serve(Settings(host="192.168.1.10", db_path=tmp_path / "x.sqlite3")) == 2


def test_public_server_address_without_token_is_refused(tmp_path: Path) -> None:
    """Defence in depth: if an ASGI server binds publicly without a token, mutations are 403."""
    app = create_app(Settings(db_path=tmp_path / "db.sqlite3", log_json=False, log_level="warning"))
    with TestClient(app) as c:
        d = c.get("/api/v1/robots/rowc").json()["definition"]
        d["name"] = "local"
        assert c.post("/api/v1/robots", json={"definition": d}).status_code == 201
    with TestClient(app, base_url="http://10.0.0.7") as c:
        d["name"] = "pub"
        r = c.post("/api/v1/robots", json={"definition": d})
        assert r.status_code == 403
        assert r.json()["error"]["code"] == "forbidden"


def test_no_stack_traces(tmp_path: Path) -> None:
    app = create_app(
        Settings(db_path=tmp_path / "db.sqlite3", log_json=False, log_level="critical")
    )

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("secret internals")

    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/boom")
        assert r.status_code == 500
        assert r.json()["error"] == {
            "code": "internal_error",
            "message": "internal error",
            "field": None,
        }
        assert "secret" not in r.text
        assert "Traceback" not in r.text
