"""Bounded resources: compact job results, retention and DELETE giving memory and
disk back, the job queue's 429, synchronous size and time budgets, YAML alias bombs, no ETag
reuse after DELETE, a chunked body over the limit, graceful shutdown, resource metrics.

Tests check function, never durations."""

from __future__ import annotations

import copy
import json
import signal
import sqlite3
import time
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import httpx
import pytest
import yaml
from fastapi.testclient import TestClient

from cdpr_devtools import LiveServer
from service.app import create_app
from service.jobs.retention import FinishedJob, RetentionPolicy, expired
from service.jobs.store import decode_result, encode_result, iter_result_json, result_field
from tests.service.conftest import TOKEN, make_settings
from tests.testlib import wait_until

AUTH = {"Authorization": f"Bearer {TOKEN}"}
SMALL = {"region": {"kind": "grid", "shape": [6, 6, 6]}, "include_points": True}
BIG = {"region": {"kind": "grid", "shape": [90, 90, 90]}, "include_points": False}
TERMINAL = ("succeeded", "failed", "cancelled")


def _wait(c: TestClient | httpx.Client, job_id: str, timeout: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = c.get(f"/api/v1/jobs/{job_id}").json()
        if info["state"] in TERMINAL:
            return info
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


def _wait_running(c: TestClient | httpx.Client, job_id: str, timeout: float = 120.0) -> None:
    wait_until(
        lambda: c.get(f"/api/v1/jobs/{job_id}").json()["state"] == "running",
        "the job never started",
        timeout=timeout,
    )


# -- the job store and the retention policy (pure) ----------------------------------------------


def test_result_store_round_trips_exactly_and_compresses() -> None:
    """decode(encode(r)) == r for long float/int/bool/null lists, 2-D lists, nested and short
    values; the blob is smaller than the JSON; one field decodes on its own."""
    n = 5000
    result = {
        "status": "ok",
        "n_points": n,
        "feasible_fraction": 0.25,
        "shape": [10, 10, 50],
        "points": [[0.1 * i, 1.0 / (i + 1), -2.5] for i in range(n)],
        "feasible": [i % 4 == 0 for i in range(n)],
        "margin": [None if i % 7 == 0 else i * 0.001 for i in range(n)],
        "ids": list(range(n)),
        "mixed": [1, 2.5, "x", None] * 10,
        "nested": {"deep": [[1.5, None]] * 20, "empty": []},
        "plot_png_base64": "iVBORw0KGgo=",
    }
    blob = encode_result(result)
    assert decode_result("npz-v1", blob) == result
    text = b"".join(iter_result_json("npz-v1", blob, {"id": "j", "state": "succeeded"}))
    assert json.loads(text) == {"id": "j", "state": "succeeded", "result": result}
    assert len(blob) < len(json.dumps(result)) / 3
    assert result_field("npz-v1", blob, "plot_png_base64") == "iVBORw0KGgo="
    assert result_field("npz-v1", blob, "margin") == result["margin"]
    legacy = json.dumps({"a": 1}).encode()  # a row stored before compression
    assert decode_result("json", legacy) == {"a": 1}


def test_retention_drops_oldest_finished_first() -> None:
    now = datetime(2026, 1, 1, tzinfo=UTC)

    def at(minutes: int) -> str:
        return (now - timedelta(minutes=minutes)).isoformat().replace("+00:00", "Z")

    jobs = [FinishedJob(f"j{k}", at(k), 100) for k in range(10)]  # j0 newest
    assert expired(jobs, RetentionPolicy(3, 1e9, 10**9), now) == [f"j{k}" for k in range(3, 10)]
    assert expired(jobs, RetentionPolicy(100, 1e9, 450), now) == [f"j{k}" for k in range(4, 10)]
    assert expired(jobs, RetentionPolicy(100, 5 * 60 - 1, 10**9), now) == [
        f"j{k}" for k in range(5, 10)
    ]
    assert expired(jobs, RetentionPolicy(100, 1e9, 10**9), now) == []


def test_deleted_results_give_the_disk_back(tmp_path: Path) -> None:
    import os

    from service.db import Database
    from service.jobs.repository import JobRepository

    db = Database(tmp_path / "d.sqlite3")
    records = JobRepository(db)
    records.insert("j1", "workspace", None, {})
    records.finish("j1", "npz-v1", os.urandom(3_000_000), state="succeeded", result_bytes=3_000_000)
    db.reclaim()
    assert db.size_bytes() > 3_000_000
    assert records.delete(["j1"]) == 1
    assert db.query("PRAGMA freelist_count")[0][0] == 0
    assert db.size_bytes() < 500_000
    db.close()


def test_a_start_report_handled_while_the_job_ends_keeps_the_terminal_state(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker's start report and its job's end are handled by two server threads; the end
    coming while the start is being stored leaves the terminal state stored (a job must never
    read "running" forever), and a start stored after the end changes nothing."""
    import threading

    from service.db import Database
    from service.jobs.repository import JobRepository
    from service.jobs.scheduler import JobRunner, _Job
    from service.metrics import Metrics

    db = Database(tmp_path / "d.sqlite3")
    records = JobRepository(db)
    records.insert("late", "workspace", None, {})
    records.finish("late", None, None, state="cancelled", finished_at="2026-01-01T00:00:00Z")
    assert records.mark_running("late", "2026-01-01T00:00:00Z") is False
    assert records.info("late").state == "cancelled"

    storing = threading.Event()
    store_running = JobRepository.mark_running

    def slow_store(self: JobRepository, job_id: str, started_at: str) -> bool:
        storing.set()
        time.sleep(0.05)  # the end is handled meanwhile
        return store_running(self, job_id, started_at)

    monkeypatch.setattr(JobRepository, "mark_running", slow_store)
    runner = JobRunner(db, Metrics.create())
    job = _Job(id="j", kind="workspace", robot_id=None, submitted_at="2026-01-01T00:00:00Z")
    records.insert(job.id, job.kind, None, {})
    runner._jobs[job.id] = job
    reporter = threading.Thread(target=runner._mark_running, args=(job,))
    reporter.start()
    assert storing.wait(10.0)
    runner._set_terminal(job, "cancelled", None, None)
    reporter.join()
    assert runner.info(job.id).state == "cancelled"
    assert records.info(job.id).state == "cancelled"
    db.close()


# -- jobs: memory and disk given back, back-pressure --------------------------------------------


@pytest.fixture
def limited(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(
        make_settings(
            tmp_path,
            job_retention_max_count=3,
            max_sync_path_segments=5,
            max_active_jobs=3,
            max_active_jobs_per_caller=1,
        )
    )
    with TestClient(app) as c:
        yield c


def _rows(c: TestClient, sql: str) -> int:
    return int(c.app.state.cdpr.db.query(sql)[0][0])  # type: ignore[attr-defined]


def test_jobs_are_freed_by_retention_and_delete(limited: TestClient) -> None:
    """Finished jobs leave the runner's memory; past max_count the oldest rows and result blobs
    are deleted; DELETE of a finished job deletes it and its result; free pages are returned."""
    runner = limited.app.state.cdpr.jobs  # type: ignore[attr-defined]
    ids = []
    for _ in range(5):
        job = limited.post("/api/v1/robots/rowc/workspace/jobs", json=SMALL, headers=AUTH)
        assert job.status_code == 202, job.text
        ids.append(job.json()["id"])
        assert _wait(limited, ids[-1])["state"] == "succeeded"
    assert runner._jobs == {}  # nothing finished is held in memory
    assert _rows(limited, "SELECT COUNT(*) FROM jobs") == 3
    assert _rows(limited, "SELECT COUNT(*) FROM job_results") == 3
    assert limited.get(f"/api/v1/jobs/{ids[0]}").status_code == 404  # the oldest went first
    newest = limited.get(f"/api/v1/jobs/{ids[-1]}").json()
    assert newest["result_bytes"] > 0
    res = limited.get(f"/api/v1/jobs/{ids[-1]}/result")
    assert res.status_code == 200
    assert res.json()["result"]["n_points"] == 216
    assert len(res.json()["result"]["feasible"]) == 216
    r = limited.delete(f"/api/v1/jobs/{ids[-1]}", headers=AUTH)
    assert r.status_code == 200
    assert r.json()["deleted"] is True
    assert limited.get(f"/api/v1/jobs/{ids[-1]}").status_code == 404
    assert limited.get(f"/api/v1/jobs/{ids[-1]}/result").status_code == 404
    assert _rows(limited, "SELECT COUNT(*) FROM jobs") == 2
    assert _rows(limited, "SELECT COUNT(*) FROM job_results") == 2
    assert _rows(limited, "PRAGMA freelist_count") == 0  # pages given back to the file
    assert limited.delete(f"/api/v1/jobs/{ids[-1]}", headers=AUTH).status_code == 404


def test_jobs_expire_by_age(tmp_path: Path) -> None:
    app = create_app(make_settings(tmp_path, job_retention_max_age_s=0.0))
    with TestClient(app) as c:
        job = c.post("/api/v1/robots/rowc/workspace/jobs", json=SMALL, headers=AUTH).json()
        wait_until(
            lambda: c.get(f"/api/v1/jobs/{job['id']}").status_code == 404,
            "the finished job expired",
        )
        assert _rows(c, "SELECT COUNT(*) FROM job_results") == 0


def test_queue_full_answers_429_with_retry_after(limited: TestClient) -> None:
    """Per caller (1 active job) and in total (3); every accepted job carries a cost estimate."""
    first = limited.post("/api/v1/robots/rowc/workspace/jobs", json=BIG, headers=AUTH)
    assert first.status_code == 202
    cost = first.json()["cost"]
    assert cost["poses"] == 90**3
    assert cost["estimated_s"] > 0
    r = limited.post("/api/v1/robots/rowc/workspace/jobs", json=BIG, headers=AUTH)
    assert r.status_code == 429, r.text
    assert r.json()["error"]["code"] == "queue_full"
    assert int(r.headers["retry-after"]) >= 1
    # other callers (another token hash, anonymous clients) have their own share of the queue
    runner = limited.app.state.cdpr.jobs  # type: ignore[attr-defined]
    from service.jobs.functions import workspace_job

    for caller in ("anon:a", "anon:b"):
        runner.submit(
            "workspace",
            "rowc",
            workspace_job,
            {
                "robot": limited.app.state.cdpr.registry.get("rowc").robot,  # type: ignore[attr-defined]
                "request": BIG,
            },
            {},
            caller=caller,
            poses=1,
        )
    r = limited.post(
        "/api/v1/robots/rowc/workspace/jobs", json=BIG, headers={"Authorization": "Bearer another"}
    )
    assert r.status_code in (401, 429)  # the total limit (3) is reached either way
    for job in runner.list():
        limited.delete(f"/api/v1/jobs/{job.id}", headers=AUTH)
    for job in runner.list():  # a running job stops at its next block: after its worker's
        # first compile on a cold cache, which on a loaded 2-core host can pass two minutes
        assert _wait(limited, job.id, timeout=600.0)["state"] == "cancelled"
    again = limited.post("/api/v1/robots/rowc/workspace/jobs", json=SMALL, headers=AUTH)
    assert again.status_code == 202
    _wait(limited, again.json()["id"])


# -- synchronous budgets ------------------------------------------------------------------------

P2P = {
    "current": {"pose": [1.5, 0.35, 0.59, 0, 0, 0]},
    "target": [1.6, 0.4, 0.6, 0, 0, 0],
    "limits": {"max_velocity": 0.01, "max_acceleration": 0.1, "max_jerk": 1.0},
}
SLOW_P2P = {**P2P, "limits": {"max_velocity": 0.001, "max_acceleration": 0.01, "max_jerk": 0.1}}


def test_sync_size_limits_name_the_limit_and_the_job_route(limited: TestClient) -> None:
    r = limited.post(
        "/api/v1/robots/rowc/workspace", json={"region": {"kind": "grid", "shape": [100, 100, 100]}}
    )
    assert r.status_code == 413
    msg = r.json()["error"]["message"]
    assert "CDPR_MAX_SYNC_GRID_POINTS" in msg
    assert "workspace/jobs" in msg
    r = limited.post(
        "/api/v1/robots/rowc/trajectories/point-to-point",
        json={**SLOW_P2P, "sampling": {"period": 0.0001, "include_samples": False}},
    )
    assert r.status_code == 413, r.text
    msg = r.json()["error"]["message"]
    assert "CDPR_MAX_TRAJECTORY_SAMPLES" in msg
    assert "point-to-point/jobs" in msg
    assert r.json()["error"]["field"] == "sampling.period"
    gcode = "G90\n" + "\n".join(f"G1 X{1.4 + 0.01 * k:.3f} Y0.35 Z0.59 F60" for k in range(10))
    body = {
        "gcode": gcode,
        "start": [1.5, 0.35, 0.59],
        "limits": {"max_velocity": 0.5, "max_acceleration": 2.0, "max_jerk": 20.0},
        "sampling": {"include_samples": False},
    }
    r = limited.post("/api/v1/robots/rowc/trajectories/path", json=body)
    assert r.status_code == 413, r.text
    assert "CDPR_MAX_SYNC_PATH_SEGMENTS" in r.json()["error"]["message"]
    assert "path/jobs" in r.json()["error"]["message"]
    assert r.json()["error"]["field"] == "gcode"
    short = dict(body, gcode="G90\nG1 X1.45 Y0.35 Z0.59 F6000\nG1 X1.5 Y0.4 Z0.6 F6000")
    r = limited.post("/api/v1/robots/rowc/trajectories/path", json=short)
    assert r.status_code == 200, r.text
    assert r.json()["n_samples"] > 0


def test_sync_time_budget_cancels_and_answers_503(tmp_path: Path) -> None:
    app = create_app(make_settings(tmp_path, sync_budget_s=1e-6))
    with TestClient(app) as c:
        r = c.post(
            "/api/v1/robots/rowc/workspace",
            json={"region": {"kind": "grid", "shape": [17, 17, 17]}},
        )
        assert r.status_code == 503, r.text
        assert r.json()["error"]["code"] == "budget_exceeded"
        assert "workspace/jobs" in r.json()["error"]["message"]
        assert "retry-after" in r.headers
        r = c.post(
            "/api/v1/robots/rowc/trajectories/point-to-point",
            json={**P2P, "sampling": {"include_samples": False}},
        )
        assert r.status_code == 503, r.text
        assert "point-to-point/jobs" in r.json()["error"]["message"]
        # the same request as a job
        job = c.post(
            "/api/v1/robots/rowc/trajectories/point-to-point/jobs",
            headers=AUTH,
            json={**P2P, "sampling": {"include_samples": False}},
        )
        assert job.status_code == 202, job.text
        assert _wait(c, job.json()["id"])["state"] == "succeeded"
        out = c.get(f"/api/v1/jobs/{job.json()['id']}/result").json()["result"]
        assert out["n_samples"] > 0
        assert out["status"] == "ok"
        # the server is not blocked: a small synchronous call still answers
        assert c.post("/api/v1/robots/rowc/geometry", json={}).status_code == 200


# -- definitions, registry ----------------------------------------------------------------------

BOMB = "\n".join(
    ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    + [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]" for k in range(1, 8)]
)


def test_yaml_alias_bomb_and_dates(limited: TestClient) -> None:
    r = limited.post("/api/v1/robots", json={"text": BOMB, "format": "yaml"}, headers=AUTH)
    assert r.status_code == 422, r.text
    assert "alias" in r.json()["error"]["message"]
    assert r.json()["error"]["field"] == "text"
    d = limited.get("/api/v1/robots/rowc").json()["definition"]
    d = dict(copy.deepcopy(d), name="dated", commissioned=None)
    text = yaml.safe_dump(d).replace("commissioned: null", "commissioned: 2024-05-01")
    r = limited.post("/api/v1/robots", json={"text": text, "format": "yaml"}, headers=AUTH)
    assert r.status_code == 201, r.text
    assert r.json()["definition"]["commissioned"] == "2024-05-01"
    r = limited.post(
        "/api/v1/robots", json={"text": "!!binary aGVsbG8=", "format": "yaml"}, headers=AUTH
    )
    assert r.status_code == 422


def test_etag_never_repeats_after_delete(limited: TestClient) -> None:
    d = dict(limited.get("/api/v1/robots/rowc").json()["definition"], name="again")
    r = limited.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201
    stale = r.headers["etag"]
    assert limited.delete("/api/v1/robots/again", headers=AUTH).status_code == 200
    r = limited.post("/api/v1/robots", json={"definition": d}, headers=AUTH)
    assert r.status_code == 201
    assert r.headers["etag"] != stale
    r = limited.put(
        "/api/v1/robots/again", json={"definition": d}, headers={**AUTH, "If-Match": stale}
    )
    assert r.status_code == 409
    r = limited.put(
        "/api/v1/robots/again", json={"definition": d, "expected_version": 1}, headers=AUTH
    )
    assert r.status_code == 409
    fresh = limited.get("/api/v1/robots/again").headers["etag"]
    r = limited.put(
        "/api/v1/robots/again", json={"definition": d}, headers={**AUTH, "If-Match": fresh}
    )
    assert r.status_code == 200


def test_metrics_cover_process_jobs_and_database(limited: TestClient) -> None:
    text = limited.get("/api/v1/metrics").text
    for name in (
        "process_resident_memory_bytes",
        "process_open_fds",
        "cdpr_jobs_queued",
        "cdpr_jobs_running",
        "cdpr_db_bytes",
        "cdpr_job_duration_seconds",
        "cdpr_job_result_bytes",
    ):
        assert name in text, name


# -- a real server: chunked body, graceful shutdown ---------------------------------------------


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_chunked_body_over_limit_and_sigterm_marks_running_job(tmp_path: Path) -> None:
    db_path = tmp_path / "live.sqlite3"
    with LiveServer(db_path, token=TOKEN, env={"CDPR_MAX_REQUEST_BYTES": "4096"}) as srv:
        c = httpx.Client(base_url=srv.url, headers=AUTH, timeout=30)

        def chunks() -> Iterator[bytes]:
            yield b'{"definition": {"name": "'
            for _ in range(20):
                yield b"x" * 1000
            yield b'"}}'

        r = c.post("/api/v1/robots", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413, r.text
        assert r.json()["error"]["code"] == "limit_exceeded"
        assert c.get("/api/v1/health").status_code == 200
        job = c.post("/api/v1/robots/rowc/workspace/jobs", json=BIG).json()
        _wait_running(c, job["id"])
        c.close()
        srv.kill(signal.SIGTERM)
    con = sqlite3.connect(db_path)
    state, error = con.execute(
        "SELECT state, error FROM jobs WHERE id = ?", (job["id"],)
    ).fetchone()
    con.close()
    assert state == "cancelled", (state, error)


def test_a_killed_job_worker_fails_its_job_and_the_pool_recovers(tmp_path: Path) -> None:
    import os

    app = create_app(make_settings(tmp_path))
    with TestClient(app) as c:
        runner = c.app.state.cdpr.jobs  # type: ignore[attr-defined]
        job = c.post("/api/v1/robots/rowc/workspace/jobs", json=BIG, headers=AUTH).json()
        _wait_running(c, job["id"])
        for proc in list(runner._pool._processes.values()):
            os.kill(proc.pid, signal.SIGKILL)
        info = _wait(c, job["id"])
        assert info["state"] == "failed"
        assert "worker died" in info["error"]
        again = c.post("/api/v1/robots/rowc/workspace/jobs", json=SMALL, headers=AUTH)
        assert again.status_code == 202, again.text
        assert _wait(c, again.json()["id"])["state"] == "succeeded"


def test_a_version_3_database_migrates_with_its_jobs_and_robots(tmp_path: Path) -> None:
    """Rows written before migration 4 stay readable: a JSON job result, the robot series (its
    last version is recorded, so a re-created robot continues after it)."""
    from service.db import MIGRATIONS, Database
    from service.jobs.scheduler import JobRunner
    from service.metrics import Metrics

    path = tmp_path / "v3.sqlite3"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE schema_version (version INTEGER PRIMARY KEY, applied_at TEXT)")
    for number, script in enumerate(MIGRATIONS[:3], start=1):
        con.executescript(script)
        con.execute("INSERT INTO schema_version VALUES (?, 'then')", (number,))
    con.execute(
        "INSERT INTO jobs (id, kind, state, submitted_at, finished_at, result) VALUES "
        "('old', 'workspace', 'succeeded', '2026-01-01T00:00:00.000Z', "
        "'2026-01-01T00:00:01.000Z', ?)",
        (json.dumps({"n_points": 3}),),
    )
    con.execute("INSERT INTO robots VALUES ('bot', 2, 'bot', '{}', 'x', 'then', '{}')")
    con.commit()
    con.close()
    db = Database(path)
    assert db.schema_version == len(MIGRATIONS)
    assert db.query("SELECT last_version FROM robot_ids WHERE id = 'bot'")[0][0] == 2
    runner = JobRunner(db, Metrics.create())
    info, result = runner.result("old")
    assert result == {"n_points": 3}
    assert info.state == "succeeded"
    db.close()
