"""Jobs on a Dask cluster when CDPR_DASK_SCHEDULER is set: a workspace job fans out (its chunks
are Dask tasks), gives the serial map bit for bit, reports progress from completed chunks, drops
its pending chunks on cancel, survives a worker SIGKILLed mid-job, and the server refuses workers
of another version (service/jobs/cluster.py)."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from api_schemas.workspace import OrientationWorkspaceRequest, WorkspaceRequest
from models.presets import preset
from service.app import create_app
from service.jobs.functions import orientation_result, workspace_result
from service.settings import Settings
from tests.testlib import wait_until

distributed = pytest.importorskip("distributed")
AUTH = {"Authorization": "Bearer t"}
TERMINAL = ("succeeded", "failed", "cancelled")
TASK_POSES = 256  # small tasks: a small map is many chunks


def _settings(tmp_path: Path, scheduler: str) -> Settings:
    return Settings(
        db_path=tmp_path / "d.sqlite3",
        token=SecretStr("t"),
        dask_scheduler=scheduler,
        dask_task_poses=TASK_POSES,
        log_json=False,
        log_level="warning",
    )


def _finished(c: TestClient, job_id: str) -> dict[str, Any]:
    return wait_until(
        lambda: (i := c.get(f"/api/v1/jobs/{job_id}").json())["state"] in TERMINAL and i,
        "the job finished",
    )


class BlockCounter(distributed.diagnostics.plugin.SchedulerPlugin):  # type: ignore[misc]
    """Counts the map blocks (``_run_block`` tasks) that reached memory on the scheduler."""

    def __init__(self) -> None:
        self.done = 0

    def transition(self, key: Any, start: str, finish: str, *args: Any, **kwargs: Any) -> None:
        if finish == "memory" and str(key).startswith("_run_block"):
            self.done += 1


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    """Two worker processes (nannies restart a killed one), one thread each."""
    os.environ.setdefault("PYTHONPATH", str(Path(__file__).resolve().parents[2]))
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as c:
        yield c


@pytest.fixture
def client(tmp_path: Path, cluster: Any) -> Iterator[TestClient]:
    with TestClient(create_app(_settings(tmp_path, cluster.scheduler_address))) as c:
        yield c


def _serial(kind: str, body: dict[str, Any]) -> dict[str, Any]:
    """The same job's result computed in-process with the serial executor (the reference)."""
    from service.jobs.functions import compute_orientation_workspace, compute_workspace
    from service.jobs.store import ENCODING, decode_result, encode_result

    robot = preset("rowc")
    if kind == "workspace":
        req = WorkspaceRequest.model_validate(body)
        result = workspace_result(compute_workspace(robot, req), req)
    else:
        oreq = OrientationWorkspaceRequest.model_validate(body)
        result = orientation_result(compute_orientation_workspace(robot, oreq), oreq)
    return decode_result(ENCODING, encode_result(result))


def _same_map(got: dict[str, Any], ref: dict[str, Any]) -> None:
    for key in (
        "points",
        "feasible",
        "margin",
        "max_tilt",
        "n_points",
        "feasible_fraction",
        "tilt_reached_fraction",
    ):
        assert got.get(key) == ref.get(key), key  # bit-identical floats (exact JSON repr)


def test_workspace_and_orientation_jobs_fan_out(client: TestClient, cluster: Any) -> None:
    """A job is many Dask tasks (progress climbs in steps) and equals the serial map exactly."""
    ready = client.get("/api/v1/ready").json()
    assert ready["detail"]["jobs"] == "dask"
    assert ready["detail"]["cluster"] == "ok"
    assert ready["detail"]["dask_workers"] == "2"
    body = {
        "region": {"kind": "grid", "shape": [12, 10, 8]},
        "orientations": [[0.0, 0.0, 0.0], [0.1, 0.0, 0.2]],
    }
    counter = BlockCounter()
    cluster.scheduler.add_plugin(counter, name="block-counter")
    try:
        job = client.post("/api/v1/robots/rowc/workspace/jobs", headers=AUTH, json=body).json()
        info = _finished(client, job["id"])
    finally:
        cluster.scheduler.remove_plugin(name="block-counter")
    assert info["state"] == "succeeded", info["error"]
    # 960 positions × 2 orientations, TASK_POSES // 2 = 128 positions a task: 8 Dask tasks
    assert counter.done == 8
    got = client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
    _same_map(got, _serial("workspace", body))
    wait_until(lambda: not cluster.scheduler.tasks, "the chunk futures were released")

    obody = {
        "region": {"kind": "slice", "axis": "z", "shape": [16, 12]},
        "kind": "max_tilt",
        "half_angle": 0.3,
        "rings": 3,
        "azimuths": 6,
        "plot": True,
    }
    job = client.post(
        "/api/v1/robots/rowc/workspace/orientation/jobs", headers=AUTH, json=obody
    ).json()
    assert job["cost"]["poses"] == 16 * 12 * 19
    info = _finished(client, job["id"])
    assert info["state"] == "succeeded", info["error"]
    got = client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
    _same_map(got, _serial("orientation", obody))
    assert got["n_orientations"] == 19
    assert client.get(f"/api/v1/jobs/{job['id']}/plot.png").content[:4] == b"\x89PNG"


def test_cancel_drops_the_pending_chunks(client: TestClient, cluster: Any) -> None:
    body = {"region": {"kind": "grid", "shape": [60, 60, 40]}, "include_points": False}
    job = client.post("/api/v1/robots/rowc/workspace/jobs", headers=AUTH, json=body).json()
    wait_until(
        lambda: client.get(f"/api/v1/jobs/{job['id']}").json()["progress"] > 0.0,
        "the job made progress",
    )
    assert client.delete(f"/api/v1/jobs/{job['id']}", headers=AUTH).status_code == 200
    info = _finished(client, job["id"])
    assert info["state"] == "cancelled"
    assert info["progress"] < 1.0
    wait_until(lambda: not cluster.scheduler.tasks, "the pending chunks left the scheduler")
    assert client.get(f"/api/v1/jobs/{job['id']}/result").status_code == 409


def test_workers_of_another_version_are_refused(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    import service.jobs.cluster

    monkeypatch.setattr(service.jobs.cluster, "source_fingerprint", lambda: "0123456789abcdef")
    r = client.get("/api/v1/ready")
    assert r.status_code == 503
    assert "refusing the Dask cluster" in r.json()["detail"]["cluster"]
    job = client.post(
        "/api/v1/robots/rowc/workspace/jobs",
        headers=AUTH,
        json={"region": {"kind": "grid", "shape": [4, 4, 4]}},
    ).json()
    info = _finished(client, job["id"])
    assert info["state"] == "failed"
    assert "0123456789abcdef" in info["error"]
    assert "Install the same package" in info["error"]


def test_a_worker_killed_mid_job_does_not_fail_the_job(client: TestClient, cluster: Any) -> None:
    """SIGKILL one of two workers while the job runs: its chunks are rescheduled (the nanny
    restarts it) and the job completes with the serial map."""
    body = {
        "region": {"kind": "grid", "shape": [14, 12, 10]},
        "kind": "total",
        "half_angle": 0.2,
        "rings": 2,
        "azimuths": 6,
        "include_points": True,
    }
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as probe:
        pids = probe.run(os.getpid)
        job = client.post(
            "/api/v1/robots/rowc/workspace/orientation/jobs", headers=AUTH, json=body
        ).json()
        wait_until(
            lambda: client.get(f"/api/v1/jobs/{job['id']}").json()["progress"] > 0.1,
            "the job made progress",
        )
        victim = sorted(pids.values())[0]
        os.kill(victim, signal.SIGKILL)
        info = _finished(client, job["id"])
        assert info["state"] == "succeeded", info["error"]
        wait_until(
            lambda: len(probe.scheduler_info(n_workers=-1)["workers"]) == 2,
            "the nanny restarted the worker",
        )
        assert victim not in probe.run(os.getpid).values()
    got = client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
    _same_map(got, _serial("orientation", body))
    assert np.mean(got["feasible"]) == got["feasible_fraction"]


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_a_lost_scheduler_is_reported_not_waited_for(tmp_path: Path) -> None:
    """The scheduler goes away: /ready answers 503 saying so (bounded, no hang) and a new job
    fails with the same message instead of waiting for ever."""
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    with TestClient(create_app(_settings(tmp_path, cluster.scheduler_address))) as c:
        assert c.get("/api/v1/ready").status_code == 200
        cluster.close()
        r = c.get("/api/v1/ready")
        assert r.status_code == 503
        assert "unreachable" in r.json()["detail"]["cluster"]
        job = c.post(
            "/api/v1/robots/rowc/workspace/jobs",
            headers=AUTH,
            json={"region": {"kind": "grid", "shape": [4, 4, 4]}},
        ).json()
        info = _finished(c, job["id"])
        assert info["state"] == "failed"
        assert "unreachable" in info["error"]
