"""Named tokens: stored hashed, created / rotated / revoked without a restart (admin route and
CLI), open streams closed on revocation; stream tickets work once and expire; the audit trail
names who acted; per-token limits answer 429 with Retry-After."""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr
from starlette.websockets import WebSocketDisconnect

from service.app import create_app
from service.cli.commands import main as cli_main
from service.security.tokens import TokenStore, hash_secret
from service.settings import Settings
from tests.testlib import stream_refused

ADMIN = "tokens-admin-secret-42"
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
STREAM = "/api/v1/robots/rowc/stream"


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def wait_for(predicate: Callable[[], bool], timeout: float = 15.0) -> bool:
    """Poll ``predicate`` (changes made by another process arrive within a poll period)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return predicate()


def make_app(db: Path, **kw: object) -> TestClient:
    base: dict[str, object] = {
        "db_path": db,
        "token": SecretStr(ADMIN),
        "log_json": False,
        "log_level": "warning",
    }
    base.update(kw)
    return TestClient(create_app(Settings(**base)))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def tc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    with make_app(tmp_path_factory.mktemp("tokens") / "db.sqlite3", stream_ticket_ttl_s=5.0) as c:
        yield c


def create(tc: TestClient, name: str, *scopes: str) -> str:
    r = tc.post(
        "/api/v1/tokens", json={"name": name, "scopes": list(scopes)}, headers=bearer(ADMIN)
    )
    assert r.status_code == 201, r.text
    token: str = r.json()["token"]
    return token


def test_tokens_are_stored_hashed_never_plain(tmp_path: Path) -> None:
    from service.db import Database

    db = Database(tmp_path / "h.sqlite3")
    store = TokenStore(db, None, poll_s=None)
    info, token = store.create("hmi", ["read"])
    assert token.startswith(f"cdprtk_{info.id}.")
    secret = token.split(".", 1)[1]
    db.close()
    conn = sqlite3.connect(tmp_path / "h.sqlite3")
    raw = conn.execute("SELECT salt, hash FROM api_tokens").fetchone()
    dump = "\n".join(conn.iterdump())
    conn.close()
    assert secret not in dump
    assert token not in dump
    for f in tmp_path.glob("h.sqlite3*"):
        assert secret.encode() not in f.read_bytes()
    assert raw[1] == hash_secret(secret, raw[0])  # scrypt(secret, salt)
    assert len(raw[0]) == 16


def test_configured_token_is_admin_and_listing_hides_secrets(tc: TestClient) -> None:
    token = create(tc, "lister", "read")
    listed = tc.get("/api/v1/tokens", headers=bearer(ADMIN)).json()["tokens"]
    assert {"lister"} <= {t["name"] for t in listed}
    assert all("token" not in t for t in listed)
    assert token.split(".", 1)[1] not in str(listed)
    # a read token cannot manage tokens
    r = tc.get("/api/v1/tokens", headers=bearer(token))
    assert r.status_code == 403
    assert r.json()["error"]["code"] == "insufficient_scope"
    # duplicate names conflict; bad names and scopes are 422
    assert (
        tc.post(
            "/api/v1/tokens", json={"name": "lister", "scopes": ["read"]}, headers=bearer(ADMIN)
        ).status_code
        == 409
    )
    assert (
        tc.post(
            "/api/v1/tokens", json={"name": "Bad Name", "scopes": ["read"]}, headers=bearer(ADMIN)
        ).status_code
        == 422
    )
    assert (
        tc.post(
            "/api/v1/tokens", json={"name": "x", "scopes": ["root"]}, headers=bearer(ADMIN)
        ).status_code
        == 422
    )


def test_rotation_and_revocation_without_restart(tc: TestClient) -> None:
    old = create(tc, "rot", "configure")
    d = tc.get("/api/v1/robots/rowc").json()["definition"]
    d["name"] = "rotbot"
    assert tc.post("/api/v1/robots", json={"definition": d}, headers=bearer(old)).status_code == 201
    r = tc.post("/api/v1/tokens/rot/rotate", headers=bearer(ADMIN))
    assert r.status_code == 200
    new = r.json()["token"]
    assert new != old
    assert new.split(".")[0] == old.split(".")[0]
    assert tc.delete("/api/v1/robots/rotbot", headers=bearer(old)).status_code == 401
    assert tc.delete("/api/v1/robots/rotbot", headers=bearer(new)).status_code == 200
    r = tc.delete("/api/v1/tokens/rot", headers=bearer(ADMIN))
    assert r.status_code == 200
    assert r.json()["active"] is False
    r = tc.post("/api/v1/robots", json={"definition": d}, headers=bearer(new))
    assert r.status_code == 401
    assert r.headers["www-authenticate"] == "Bearer"
    assert tc.delete("/api/v1/tokens/nobody", headers=bearer(ADMIN)).status_code == 404


def _closed_code(ws: object) -> int:
    """Send until the server closes the stream; its close code (0: it never closed)."""
    try:
        for seq in range(100, 110):
            ws.send_json({"seq": seq, "pose": POSE})  # type: ignore[attr-defined]
            ws.receive_json()  # type: ignore[attr-defined]
    except WebSocketDisconnect as exc:
        return int(exc.code)
    return 0


def refused(tc: TestClient, url: str, headers: dict[str, str] | None = None) -> bool:
    """True when the server closes the stream instead of answering a message."""
    return stream_refused(tc, url, POSE, headers)


@pytest.mark.parametrize("change", ["revoke", "rotate"])
def test_open_stream_is_closed_when_its_token_is_revoked(tc: TestClient, change: str) -> None:
    token = create(tc, f"streamer-{change}", "operate")
    other = create(tc, f"bystander-{change}", "operate")
    with (
        tc.websocket_connect(STREAM, headers=bearer(token)) as ws,
        tc.websocket_connect(STREAM, headers=bearer(other)) as ws2,
    ):
        ws.send_json({"seq": 1, "pose": POSE})
        assert ws.receive_json()["seq"] == 1
        if change == "revoke":
            assert (
                tc.delete(f"/api/v1/tokens/streamer-{change}", headers=bearer(ADMIN)).status_code
                == 200
            )
        else:
            assert (
                tc.post(
                    f"/api/v1/tokens/streamer-{change}/rotate", headers=bearer(ADMIN)
                ).status_code
                == 200
            )
        assert _closed_code(ws) == 4401
        ws2.send_json({"seq": 2, "pose": POSE})  # another token's stream goes on
        assert ws2.receive_json()["seq"] == 2
    entries = tc.get(
        "/api/v1/audit", params={"actor": f"streamer-{change}"}, headers=bearer(ADMIN)
    ).json()["entries"]
    close = [e for e in entries if e["action"] == "stream.close"]
    assert close
    assert close[0]["status"] == 4401
    assert close[0]["detail"]["reason"] == "token revoked"


def test_cli_changes_reach_the_running_server(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "cli.sqlite3"
    with make_app(db) as c:
        assert cli_main(["--db", str(db), "tokens", "create", "ops", "--scope", "operate"]) == 0
        import json

        token = json.loads(capsys.readouterr().out)["token"]
        assert wait_for(
            lambda: (
                c.post(
                    "/api/v1/stream-tickets", json={"robot_id": "rowc"}, headers=bearer(token)
                ).status_code
                == 201
            )
        )
        with c.websocket_connect(STREAM, headers=bearer(token)) as ws:
            ws.send_json({"seq": 1, "pose": POSE})
            assert ws.receive_json()["seq"] == 1
            assert cli_main(["--db", str(db), "tokens", "revoke", "ops"]) == 0
            assert wait_for(
                lambda: (
                    c.get("/api/v1/robots/rowc/versions", headers=bearer(token)).status_code == 401
                )
            )
            assert _closed_code(ws) == 4401
        assert cli_main(["--db", str(db), "tokens", "list"]) == 0
        assert token.split(".", 1)[1] not in capsys.readouterr().out
        assert cli_main(["--db", str(db), "tokens", "rotate", "ops"]) == 1  # revoked


def test_ticket_works_once_for_one_robot_and_expires(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    token = create(tc, "browser", "operate")

    def ticket(robot: str = "rowc") -> str:
        r = tc.post("/api/v1/stream-tickets", json={"robot_id": robot}, headers=bearer(token))
        assert r.status_code == 201, r.text
        assert r.json()["expires_in_s"] == 5.0
        value: str = r.json()["ticket"]
        return value

    t = ticket()
    with tc.websocket_connect(f"{STREAM}?ticket={t}") as ws:
        ws.send_json({"seq": 7, "pose": POSE})
        assert ws.receive_json()["seq"] == 7
    opened = tc.get(
        "/api/v1/audit", params={"actor": "browser", "action": "stream.open"}, headers=bearer(ADMIN)
    ).json()["entries"]
    assert opened[0]["detail"]["auth"] == "ticket"
    for url in (
        f"{STREAM}?ticket={t}",  # used
        f"/api/v1/robots/romp/stream?ticket={ticket()}",  # for rowc, not romp
        f"{STREAM}?ticket=cdprst_forged",
    ):
        assert refused(tc, url), url
    late = ticket()
    import service.security.tickets

    monkeypatch.setattr(service.security.tickets, "_now", lambda: time.time() + 6.0)  # > TTL
    assert refused(tc, f"{STREAM}?ticket={late}")
    monkeypatch.undo()
    # tickets need the operate scope, and a known robot
    reader = create(tc, "ticket-reader", "read")
    assert (
        tc.post(
            "/api/v1/stream-tickets", json={"robot_id": "rowc"}, headers=bearer(reader)
        ).status_code
        == 403
    )
    assert (
        tc.post(
            "/api/v1/stream-tickets", json={"robot_id": "nope"}, headers=bearer(token)
        ).status_code
        == 404
    )
    refusals = tc.get(
        "/api/v1/audit", params={"action": "stream.refused"}, headers=bearer(ADMIN)
    ).json()["entries"]
    assert len(refusals) >= 4


def test_audit_names_who_acted(tc: TestClient) -> None:
    cfg = create(tc, "engineer", "configure")
    d = tc.get("/api/v1/robots/rowc").json()["definition"]
    d["name"] = "auditbot"
    assert tc.post("/api/v1/robots", json={"definition": d}, headers=bearer(cfg)).status_code == 201
    assert tc.delete("/api/v1/robots/auditbot", headers=bearer(cfg)).status_code == 200
    with tc.websocket_connect(STREAM, headers=bearer(ADMIN)) as ws:
        ws.send_json({"seq": 1, "pose": POSE})
        ws.receive_json()
    mine = tc.get("/api/v1/audit", params={"actor": "engineer"}, headers=bearer(ADMIN)).json()[
        "entries"
    ]
    assert [(e["action"], e["status"], e["robot_id"]) for e in mine] == [
        ("DELETE /robots/auditbot", 200, "auditbot"),
        ("POST /robots", 201, None),
    ]
    streams = tc.get(
        "/api/v1/audit", params={"actor": "cdpr-token", "action": "stream."}, headers=bearer(ADMIN)
    ).json()["entries"]
    assert [e["action"] for e in streams[:2]] == ["stream.close", "stream.open"]
    assert streams[0]["detail"]["messages"] == 1
    assert streams[1]["detail"]["auth"] == "header"
    # stateless computations are not audited; the audit is admin-only
    tc.post("/api/v1/robots/rowc/distribute", json={"pose": POSE}, headers=bearer(cfg))
    assert not [
        e
        for e in tc.get("/api/v1/audit", headers=bearer(ADMIN)).json()["entries"]
        if "distribute" in e["action"]
    ]
    assert tc.get("/api/v1/audit", headers=bearer(cfg)).status_code == 403


def test_per_token_limits_answer_429_with_retry_after(tmp_path: Path) -> None:
    with make_app(tmp_path / "lim.sqlite3", token_burst=2, token_rate_per_s=0.01) as c:
        a = create(c, "alice", "operate")
        b = create(c, "bob", "operate")
        body = {"tolerance": -1.0}  # refused by validation: the limit applies before
        url = "/api/v1/robots/rowc/workspace"
        codes = [c.post(url, json=body, headers=bearer(a)).status_code for _ in range(3)]
        assert codes[:2] != [429, 429]
        assert codes[2] == 429
        r = c.post(url, json=body, headers=bearer(a))
        assert r.status_code == 429
        assert int(r.headers["retry-after"]) >= 1
        assert r.json()["error"]["code"] == "rate_limited"
        assert c.post(url, json=body, headers=bearer(b)).status_code != 429  # per token
        # cheap routes are not limited
        assert all(
            c.post(
                "/api/v1/robots/rowc/distribute", json={"pose": POSE}, headers=bearer(a)
            ).status_code
            == 200
            for _ in range(5)
        )


def test_other_callers_jobs_need_admin(tc: TestClient) -> None:
    alice = create(tc, "job-alice", "operate")
    bob = create(tc, "job-bob", "operate")
    body = {"region": {"kind": "grid", "shape": [4, 4, 4]}, "include_points": False}
    jobs = []
    for _ in range(2):
        r = tc.post("/api/v1/robots/rowc/workspace/jobs", json=body, headers=bearer(alice))
        assert r.status_code == 202, r.text
        jobs.append(r.json()["id"])
    r = tc.delete(f"/api/v1/jobs/{jobs[0]}", headers=bearer(bob))
    assert r.status_code == 403
    assert "admin" in r.json()["error"]["message"]
    assert tc.delete(f"/api/v1/jobs/{jobs[0]}", headers=bearer(alice)).status_code == 200
    assert tc.delete(f"/api/v1/jobs/{jobs[1]}", headers=bearer(ADMIN)).status_code == 200


def test_a_named_token_allows_a_public_bind(tmp_path: Path) -> None:
    from service.db import Database
    from service.server import BindRefused, check_bind

    s = Settings(host="10.1.2.3", db_path=tmp_path / "bind.sqlite3")
    with pytest.raises(BindRefused):
        check_bind(s)
    db = Database(s.db_path)
    store = TokenStore(db, None, poll_s=None)
    store.create("ops", ["admin"])
    check_bind(s)
    store.revoke("ops")
    db.close()
    with pytest.raises(BindRefused):
        check_bind(s)


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_stream_plane_process_honours_tickets_and_revocation(tmp_path: Path) -> None:
    """The plane is another process on the same database: a ticket issued by the HTTP app is
    redeemed there, and a revocation made through the HTTP app closes the plane's stream."""
    import json
    import urllib.request

    from websockets.sync.client import connect

    from cdpr_devtools import LiveServer

    def http(srv: LiveServer, method: str, path: str, token: str, body: object) -> object:
        req = urllib.request.Request(
            srv.url + path,
            method=method,
            data=json.dumps(body).encode() if body else None,
            headers={"Authorization": f"Bearer {token}", "Content-Type": "application/json"},
        )
        with urllib.request.urlopen(req, timeout=30) as r:
            return json.loads(r.read())

    with LiveServer(tmp_path / "plane.sqlite3", token=ADMIN, env={"CDPR_STREAM_PORT": "0"}) as srv:
        with urllib.request.urlopen(srv.url + "/api/v1/ready", timeout=30) as r:
            port = int(json.loads(r.read())["detail"]["stream_port"])
        made: dict = http(
            srv,
            "POST",
            "/api/v1/tokens",
            ADMIN,  # type: ignore[assignment]
            {"name": "plane-op", "scopes": ["operate"]},
        )
        ticket: dict = http(
            srv,
            "POST",
            "/api/v1/stream-tickets",
            made["token"],  # type: ignore[assignment]
            {"robot_id": "rowc"},
        )
        url = f"ws://127.0.0.1:{port}/api/v1/robots/rowc/stream"
        with connect(f"{url}?ticket={ticket['ticket']}", open_timeout=30) as ws:
            ws.send(json.dumps({"seq": 1, "pose": POSE}))
            assert json.loads(ws.recv(timeout=30))["seq"] == 1
        with connect(
            url, additional_headers={"Authorization": f"Bearer {made['token']}"}, open_timeout=30
        ) as ws:
            ws.send(json.dumps({"seq": 1, "pose": POSE}))
            assert json.loads(ws.recv(timeout=30))["seq"] == 1
            http(srv, "DELETE", "/api/v1/tokens/plane-op", ADMIN, None)
            code = None
            for seq in range(2, 2000):  # the plane sees the change within its poll period
                try:
                    ws.send(json.dumps({"seq": seq, "pose": POSE}))
                    ws.recv(timeout=30)
                except Exception:
                    code = ws.close_code
                    break
                time.sleep(0.01)
            assert code == 4401


def test_robot_versions_name_who_made_them(tc: TestClient) -> None:
    token = create(tc, "versioner", "configure")
    d = tc.get("/api/v1/robots/rowc").json()["definition"]
    d["name"] = "versionbot"
    r = tc.post("/api/v1/robots", json={"definition": d}, headers=bearer(token))
    assert r.status_code == 201
    assert r.json()["provenance"]["actor"] == "versioner"
    tc.delete("/api/v1/robots/versionbot", headers=bearer(token))


def test_python_client_manages_tokens_and_tickets(tc: TestClient) -> None:
    from cdpr_client import ApiError, Client

    with Client("http://testserver", token=ADMIN, transport=tc._transport) as admin:
        made = admin.create_token("client-made", ["operate"])
        assert made.token.startswith("cdprtk_")
        assert "client-made" in {t.name for t in admin.tokens().tokens}
        with Client("http://testserver", token=made.token, transport=tc._transport) as op:
            ticket = op.stream_ticket("rowc")
            assert ticket.ticket.startswith("cdprst_")
            with pytest.raises(ApiError) as denied:
                op.tokens()
            assert denied.value.status == 403
        rotated = admin.rotate_token("client-made")
        assert rotated.token != made.token
        assert admin.revoke_token("client-made").active is False
        actions = [e.action for e in admin.audit(actor="cdpr-token", limit=5).entries]
        assert actions[0] == "DELETE /tokens/client-made"


def test_guessing_is_throttled_per_address_and_never_locks_the_holder_out(tmp_path: Path) -> None:
    """Wrong secrets for a known public id refuse the guessing address (without hashing), and
    the right secret from another address is accepted throughout, uncached each time."""
    from service.db import Database
    from service.security.tokens import ADDRESS_FAIL_MAX

    db = Database(tmp_path / "g.sqlite3")
    store = TokenStore(db, None, poll_s=None)
    info, token = store.create("target", ["admin"])
    for i in range(ADDRESS_FAIL_MAX):
        assert store.verify(f"cdprtk_{info.id}.wrong-guess-number-{i:04d}", "10.0.0.66") is None
    assert store.throttled("10.0.0.66")  # the next guesses cost no scrypt
    assert not store.throttled("10.0.0.7")
    for _ in range(2):
        store._verified.clear()  # as after a token-table change: the holder hashes again
        assert store.verify(token, "10.0.0.7") is not None
    store._verified.clear()
    assert store.verify(token, "10.0.0.66") is None  # the guessing address is refused
    db.close()
