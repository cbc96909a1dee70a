"""Persistence: a real uvicorn subprocess killed with SIGKILL in the middle of writes, restarted
on the same SQLite file: nothing acknowledged is lost, nothing is corrupted; migrations apply in
order; finished job results survive, interrupted jobs are marked failed."""

from __future__ import annotations

import json
import signal
import sqlite3
import threading
import time
from pathlib import Path

import httpx
import pytest

from cdpr_devtools import LiveServer
from service.db import MIGRATIONS, Database
from tests.testlib import wait_until

TOKEN = "persist-token"
H = {"Authorization": f"Bearer {TOKEN}"}


def test_migrations_are_ordered_and_idempotent(tmp_path: Path) -> None:
    db = Database(tmp_path / "m.sqlite3")
    assert db.schema_version == len(MIGRATIONS)
    db.close()
    db = Database(tmp_path / "m.sqlite3")  # re-open: nothing re-applied
    rows = db.query("SELECT version FROM schema_version ORDER BY version")
    assert [r["version"] for r in rows] == list(range(1, len(MIGRATIONS) + 1))
    assert db.query("PRAGMA journal_mode")[0][0] == "wal"
    db.close()


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_sigkill_mid_write_loses_nothing(tmp_path: Path) -> None:
    db_path = tmp_path / "cdpr.sqlite3"
    acked: list[str] = []
    updates_acked = 0
    stop = threading.Event()
    with LiveServer(db_path, token=TOKEN) as srv:
        base = httpx.get(srv.url + "/api/v1/robots/rowc").json()["definition"]
        c = httpx.Client(base_url=srv.url + "/api/v1", headers=H, timeout=10)
        first = dict(base, name="series")
        assert c.post("/robots", json={"definition": first}).status_code == 201
        job = c.post(
            "/robots/rowc/workspace/jobs",
            json={"region": {"kind": "grid", "shape": [12, 12, 12]}, "include_points": False},
        ).json()
        wait_until(
            lambda: c.get(f"/jobs/{job['id']}").json()["state"] == "succeeded",
            "the job succeeded",
            poll=0.1,
        )

        def writer() -> None:
            nonlocal updates_acked
            i = 0
            version = 1
            while not stop.is_set():
                i += 1
                try:
                    r = c.post("/robots", json={"definition": dict(base, name=f"bot-{i}")})
                    if r.status_code == 201:
                        acked.append(r.json()["id"])
                    r = c.put(
                        "/robots/series", json={"definition": first, "expected_version": version}
                    )
                    if r.status_code == 200:
                        version = r.json()["version"]
                        updates_acked = version
                except httpx.HTTPError:
                    return

        t = threading.Thread(target=writer)
        t.start()
        time.sleep(2.0)
        # a running job at the moment of the kill
        running = c.post(
            "/robots/rowc/workspace/jobs",
            json={"region": {"kind": "grid", "shape": [90, 90, 90]}, "include_points": False},
        ).json()
        time.sleep(0.3)
        srv.kill(signal.SIGKILL)
        stop.set()
        t.join(timeout=20)
        c.close()
    assert len(acked) > 5, "the writer did not get going"

    con = sqlite3.connect(db_path)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()

    with LiveServer(db_path, token=TOKEN) as srv:
        c = httpx.Client(base_url=srv.url + "/api/v1", headers=H, timeout=10)
        ids = {r["id"] for r in c.get("/robots").json()["robots"]}
        missing = [a for a in acked if a not in ids]
        assert not missing, f"acknowledged robots lost: {missing}"
        for rid in acked[-3:]:
            d = c.get(f"/robots/{rid}").json()
            assert d["cables"] == 8
            assert d["definition"]["name"] == rid
        series = c.get("/robots/series").json()
        assert series["version"] >= max(updates_acked, 1)
        versions = [v["version"] for v in c.get("/robots/series/versions").json()["versions"]]
        assert versions == list(range(1, len(versions) + 1))
        res = c.get(f"/jobs/{job['id']}/result")
        assert res.status_code == 200
        assert res.json()["result"]["n_points"] == 1728
        interrupted = c.get(f"/jobs/{running['id']}").json()
        assert interrupted["state"] == "failed"
        assert "interrupted" in interrupted["error"]
        # the restarted server keeps working
        r = c.post(
            "/robots",
            json={"definition": dict(json.loads(json.dumps(first)), name="after-restart")},
        )
        assert r.status_code == 201
        c.close()
