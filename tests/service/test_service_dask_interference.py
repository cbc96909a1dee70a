"""Workspace and orientation jobs with the clear layer on a Dask cluster: the clear layer is
computed in the same Dask tasks as the feasibility (one task per block, as without it), equals
the serial and the process-pool maps bit for bit, and a cancel drops its pending blocks."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from api_schemas.workspace import OrientationWorkspaceRequest, WorkspaceRequest
from models.presets import preset
from service.app import create_app
from service.jobs.functions import (
    compute_orientation_workspace,
    compute_workspace,
    orientation_result,
    workspace_result,
)
from service.jobs.store import ENCODING, decode_result, encode_result
from solvers.workspace import ProcessExecutor
from tests.testlib import wait_until

from .test_service_dask import TASK_POSES, BlockCounter, _settings

distributed = pytest.importorskip("distributed")
AUTH = {"Authorization": "Bearer t"}
TERMINAL = ("succeeded", "failed", "cancelled")
LAYERS = ("feasible", "margin", "clear", "feasible_and_clear", "worst_clearance", "max_clear_tilt")


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    os.environ.setdefault("PYTHONPATH", str(Path(__file__).resolve().parents[2]))
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as c:
        yield c


@pytest.fixture
def client(tmp_path: Path, cluster: Any) -> Iterator[TestClient]:
    with TestClient(create_app(_settings(tmp_path, cluster.scheduler_address))) as c:
        yield c


def _finished(c: TestClient, job_id: str) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        info: dict[str, Any] = c.get(f"/api/v1/jobs/{job_id}").json()
        return info if info["state"] in TERMINAL else None

    got = wait_until(done, "the job finished")
    assert got is not None
    return got


def _local(kind: str, body: dict[str, Any], executor: Any) -> dict[str, Any]:
    """The job's result computed in-process on ``executor`` with the cluster's task size."""
    robot = preset("rowc")
    if kind == "workspace":
        req = WorkspaceRequest.model_validate(body)
        wmap = compute_workspace(robot, req, executor=executor, chunk_size=TASK_POSES)
        result = workspace_result(wmap, req)
    else:
        oreq = OrientationWorkspaceRequest.model_validate(body)
        omap = compute_orientation_workspace(robot, oreq, executor=executor, chunk_size=TASK_POSES)
        result = orientation_result(omap, oreq)
    return decode_result(ENCODING, encode_result(result))


def _same(got: dict[str, Any], ref: dict[str, Any]) -> None:
    for key in LAYERS:
        assert got.get(key) == ref.get(key), key  # bit-identical (exact JSON repr)


def test_layers_fan_out_like_the_map(client: TestClient, cluster: Any) -> None:
    body = {
        "region": {"kind": "grid", "shape": [8, 6, 4]},
        "orientations": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]],
        "orientation_mode": "any",
        "interference": True,
        "interference_margin": 0.0005,
    }
    counter = BlockCounter()
    cluster.scheduler.add_plugin(counter, name="block-counter")
    try:
        job = client.post("/api/v1/robots/rowc/workspace/jobs", headers=AUTH, json=body).json()
        info = _finished(client, job["id"])
    finally:
        cluster.scheduler.remove_plugin(name="block-counter")
    assert info["state"] == "succeeded", info["error"]
    # 192 positions × 2 orientations, TASK_POSES // 2 = 128 positions a task: 2 Dask tasks,
    # the same as the map without the clear layer
    assert counter.done == 2
    got = client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
    assert 0 < got["clear_fraction"] < 1
    _same(got, _local("workspace", body, "serial"))
    _same(got, _local("workspace", body, ProcessExecutor(max_workers=2)))

    obody = {
        "region": {"kind": "slice", "axis": "z", "value": 0.45, "shape": [8, 6]},
        "kind": "max_tilt",
        "half_angle": 0.1,
        "rings": 2,
        "azimuths": 4,
        "yaws": [0.05],
        "interference": True,
    }
    job = client.post(
        "/api/v1/robots/rowc/workspace/orientation/jobs", headers=AUTH, json=obody
    ).json()
    info = _finished(client, job["id"])
    assert info["state"] == "succeeded", info["error"]
    got = client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
    assert any(t is not None for t in got["max_clear_tilt"])
    _same(got, _local("orientation", obody, "serial"))


def test_cancel_drops_the_pending_layer_blocks(client: TestClient, cluster: Any) -> None:
    body = {
        "region": {"kind": "grid", "shape": [40, 30, 20]},
        "interference": True,
        "include_points": False,
    }
    job = client.post("/api/v1/robots/rowc/workspace/jobs", headers=AUTH, json=body).json()
    wait_until(
        lambda: client.get(f"/api/v1/jobs/{job['id']}").json()["progress"] > 0.0,
        "the job made progress",
    )
    assert client.delete(f"/api/v1/jobs/{job['id']}", headers=AUTH).status_code == 200
    info = _finished(client, job["id"])
    assert info["state"] == "cancelled"
    assert info["progress"] < 1.0
    wait_until(lambda: not cluster.scheduler.tasks, "the pending blocks left the scheduler")
