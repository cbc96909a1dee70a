"""Jobs on a Dask cluster when CDPR_DASK_SCHEDULER is set (a local in-process cluster here)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr
from testlib import wait_until

from service.app import create_app
from service.settings import Settings

distributed = pytest.importorskip("distributed")


def test_workspace_job_on_dask(tmp_path: Path) -> None:
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        app = create_app(Settings(db_path=tmp_path / "d.sqlite3", token=SecretStr("t"),
                                  dask_scheduler=cluster.scheduler_address, log_json=False,
                                  log_level="warning"))
        auth = {"Authorization": "Bearer t"}
        with TestClient(app) as c:
            assert c.get("/api/v1/ready").json()["detail"]["jobs"] == "dask"
            job = c.post("/api/v1/robots/rowc/workspace/jobs", headers=auth,
                         json={"region": {"kind": "grid", "shape": [10, 10, 10]},
                               "include_points": False}).json()
            info = wait_until(lambda: (i := c.get(f"/api/v1/jobs/{job['id']}").json())["state"]
                              in ("succeeded", "failed", "cancelled") and i, "the job finished")
            assert info["state"] == "succeeded", info["error"]
            result = c.get(f"/api/v1/jobs/{job['id']}/result").json()["result"]
            assert result["n_points"] == 1000
