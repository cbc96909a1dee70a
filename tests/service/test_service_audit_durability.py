"""The audit trail of acknowledged changes survives SIGKILL, and never stores a secret.

Every audited change is committed to ``audit_log`` before its answer leaves the server
(service/security/audit.py ``commit``): a real uvicorn killed with SIGKILL while several clients
make
audited changes has an entry for every change any client saw acknowledged. Secrets are masked
in every stored field, the path of the action included."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from cdpr_devtools import LiveServer
from tests.service.conftest import TOKEN

H = {"Authorization": f"Bearer {TOKEN}"}
WRITERS = 4


def test_sigkill_during_concurrent_changes_loses_no_acknowledged_audit_entry(
    tmp_path: Path,
) -> None:
    db_path = tmp_path / "cdpr.sqlite3"
    acked = [0] * WRITERS
    created: list[list[str]] = [[] for _ in range(WRITERS)]
    stop = threading.Event()
    with LiveServer(db_path, token=TOKEN) as srv:
        base = httpx.get(srv.url + "/api/v1/robots/rowc").json()["definition"]
        setup = httpx.Client(base_url=srv.url + "/api/v1", headers=H, timeout=30)
        for k in range(WRITERS):
            r = setup.post("/robots", json={"definition": dict(base, name=f"audit-{k}")})
            assert r.status_code == 201, r.text
        setup.close()
        assert srv.proc is not None
        pid = srv.proc.pid

        def writer(k: int) -> None:
            c = httpx.Client(base_url=srv.url + "/api/v1", headers=H, timeout=30)
            i = 0
            while not stop.is_set():
                i += 1
                try:
                    if i % 3:
                        r = c.put(
                            f"/robots/audit-{k}/payload",
                            json={"mass": 0.1 * (i % 50), "reason": f"w{k}-{i}"},
                        )
                        if r.status_code == 200:
                            acked[k] += 1
                            if sum(acked) >= 40 and not stop.is_set():
                                # at once, the moment a change is acknowledged: the widest
                                # window for an entry written after the answer to be lost
                                os.kill(pid, signal.SIGKILL)
                                stop.set()
                    else:
                        r = c.post("/robots", json={"definition": dict(base, name=f"n{k}x{i}")})
                        if r.status_code == 201:
                            created[k].append(r.json()["id"])
                except httpx.HTTPError:
                    break
            c.close()

        threads = [threading.Thread(target=writer, args=(k,)) for k in range(WRITERS)]
        for t in threads:
            t.start()
        deadline = time.monotonic() + 120.0  # a hang detector, not a duration
        while not stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.05)
        stop.set()
        srv.kill(signal.SIGKILL)  # (already dead unless the hang detector fired)
        for t in threads:
            t.join(timeout=60)
    assert sum(acked) >= 40, "the writers did not get going"

    con = sqlite3.connect(db_path)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    for k in range(WRITERS):
        audited = con.execute(
            "SELECT COUNT(*) FROM audit_log WHERE action = ? AND status = 200 AND actor = ?",
            (f"PUT /robots/audit-{k}/payload", "cdpr-token"),
        ).fetchone()[0]
        assert audited >= acked[k], f"writer {k}: {acked[k]} acknowledged, {audited} audited"
    robots_created = con.execute(
        "SELECT COUNT(*) FROM audit_log WHERE action = 'POST /robots' AND status = 201"
    ).fetchone()[0]
    assert robots_created >= WRITERS + sum(len(c) for c in created)
    con.close()


def test_secrets_are_masked_in_every_audited_field(
    client: TestClient, auth: dict[str, str]
) -> None:
    """A named token's secret in the path (``DELETE /tokens/<the token>``), the configured
    token in the path, and a presented credential of any shape never reach ``audit_log``."""
    made = client.post(
        "/api/v1/tokens", json={"name": "masked-one", "scopes": ["operate"]}, headers=auth
    ).json()
    secret = made["token"].split(".", 1)[1]
    assert client.delete(f"/api/v1/tokens/{made['token']}", headers=auth).status_code == 404
    client.delete(f"/api/v1/tokens/x{TOKEN}y", headers=auth)
    odd = "not-a-token-shape-but-secret-8472"
    r = client.delete(f"/api/v1/tokens/{odd}", headers={"Authorization": f"Bearer {odd}"})
    assert r.status_code == 401
    entries = client.get("/api/v1/audit", params={"limit": 20}, headers=auth).json()["entries"]
    text = json.dumps(entries)
    assert "DELETE /tokens/***" in text  # the entries are there, masked
    for leaked in (secret, TOKEN, odd):
        assert leaked not in text


def test_a_change_whose_audit_entry_cannot_be_written_is_not_acknowledged(
    client: TestClient, auth: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from service.security.auth import security_of

    audit = security_of(client.app.state.cdpr).audit  # type: ignore[attr-defined]

    def broken(*args: object, **kwargs: object) -> None:
        raise sqlite3.OperationalError("disk I/O error")

    monkeypatch.setattr(audit, "commit", broken)
    r = client.post(
        "/api/v1/tokens", json={"name": "never-acked", "scopes": ["read"]}, headers=auth
    )
    assert r.status_code == 500
    assert r.json()["error"]["code"] == "internal_error"
    assert "token" not in r.json()  # the secret of the unacknowledged change is not shown
