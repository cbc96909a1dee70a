"""Workspace maps (sync and as jobs): progress, ETA, cancel, persisted results, limits."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from tests.testlib import wait_until


def _wait(client: TestClient, job_id: str, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        info = client.get(f"/api/v1/jobs/{job_id}").json()
        seen.append(info)
        if info["state"] in ("succeeded", "failed", "cancelled"):
            info["_seen"] = seen
            return info
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish: {seen[-1]}")


def test_sync_workspace_slice(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/romp/workspace",
        json={"region": {"kind": "slice", "axis": "z", "value": 1.5175, "shape": [12, 12]}},
    )
    assert r.status_code == 200, r.text
    j = r.json()
    assert j["kind"] == "slice"
    assert j["n_points"] == 144
    assert len(j["feasible"]) == 144
    assert 0 < j["feasible_fraction"] < 1
    assert j["feasible_area"] > 0
    assert all((m is None) or ((m >= -1e-6) == f) for m, f in zip(j["margin"], j["feasible"]))


def test_sync_workspace_limits_and_points(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/rowc/workspace", json={"region": {"kind": "grid", "shape": [100, 100, 100]}}
    )
    assert r.status_code == 413
    assert r.json()["error"]["field"] == "region"
    r = client.post(
        "/api/v1/robots/rowc/workspace",
        json={"region": {"kind": "points", "points": [[1.5, 0.35, 0.59]]}, "remove_cable": 0},
    )
    assert r.status_code == 200
    assert r.json()["n_points"] == 1
    r = client.post(
        "/api/v1/robots/rowc/workspace",
        json={"region": {"kind": "points", "points": [[1.5, 0.35, 0.59, 0.0]]}},
    )
    assert r.status_code == 422


def test_workspace_job_progress_result_and_cancel(client: TestClient, auth: dict) -> None:
    body = {"region": {"kind": "grid", "shape": [30, 30, 30]}, "include_points": False}
    assert client.post("/api/v1/robots/rowc/workspace/jobs", json=body).status_code == 401
    r = client.post("/api/v1/robots/rowc/workspace/jobs", json=body, headers=auth)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["state"] in ("queued", "running")
    assert job["kind"] == "workspace"
    r = client.get(f"/api/v1/jobs/{job['id']}/result")
    assert r.status_code in (409, 200)
    info = _wait(client, job["id"])
    assert info["state"] == "succeeded", info
    assert info["progress"] == 1.0
    assert info["result_url"]
    res = client.get(f"/api/v1/jobs/{job['id']}/result").json()
    assert res["result"]["n_points"] == 27000
    assert 0 < res["result"]["feasible_fraction"] < 1
    ids = [j["id"] for j in client.get("/api/v1/jobs", params={"robot_id": "rowc"}).json()["jobs"]]
    assert job["id"] in ids
    # a big job, cancelled while it runs
    big = {"region": {"kind": "grid", "shape": [80, 80, 80]}, "include_points": False}
    job2 = client.post("/api/v1/robots/rowc/workspace/jobs", json=big, headers=auth).json()
    wait_until(
        lambda: client.get(f"/api/v1/jobs/{job2['id']}").json()["progress"] > 0.0,
        "the big job made progress",
    )
    running = client.get(f"/api/v1/jobs/{job2['id']}").json()
    assert running["state"] == "running"
    assert running["eta_s"] is not None
    assert client.delete(f"/api/v1/jobs/{job2['id']}", headers=auth).status_code == 200
    info2 = _wait(client, job2["id"])
    assert info2["state"] == "cancelled"
    assert info2["progress"] < 1.0
    assert client.get(f"/api/v1/jobs/{job2['id']}/result").status_code == 409
    assert client.get("/api/v1/jobs/nope").status_code == 404
    # health stays responsive while a job runs
    job3 = client.post("/api/v1/robots/rowc/workspace/jobs", json=big, headers=auth).json()
    for _ in range(20):  # function, not timing: health answers while the job runs
        assert client.get("/api/v1/health").status_code == 200
    client.delete(f"/api/v1/jobs/{job3['id']}", headers=auth)
    _wait(client, job3["id"])


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_png_plots(client: TestClient, auth: dict) -> None:
    r = client.post(
        "/api/v1/robots/romp/workspace/plot",
        json={"region": {"kind": "slice", "value": 1.5175, "shape": [10, 10]}},
    )
    assert r.status_code == 200
    assert r.headers["content-type"] == "image/png"
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n"
    job = client.post(
        "/api/v1/robots/rowc/workspace/jobs",
        headers=auth,
        json={
            "region": {"kind": "grid", "shape": [8, 8, 8]},
            "plot": True,
            "include_points": False,
        },
    ).json()
    assert _wait(client, job["id"])["state"] == "succeeded"
    r = client.get(f"/api/v1/jobs/{job['id']}/plot.png")
    assert r.status_code == 200
    assert r.content[:4] == b"\x89PNG"
