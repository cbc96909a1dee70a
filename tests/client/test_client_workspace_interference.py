"""The client's workspace methods with the clear layer (sync and async, in-process): the sync
map, the orientation map, the job and a bad margin (RequestInvalid before sending)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import httpx
import pytest
from pydantic import SecretStr

from cdpr_client import AsyncClient, Client, RequestInvalid
from service.app import create_app
from service.settings import Settings

REGION = {"kind": "slice", "axis": "z", "value": 0.45, "shape": [6, 5], "inset": 0.1}
YAW = [0.0, 0.0, 0.05]


def test_sync_client(client: Client) -> None:
    ws = client.workspace("rowc", region=REGION, orientations=[YAW], interference=True)
    assert ws.clear is not None
    assert ws.worst_clearance is not None
    assert ws.clear_fraction == pytest.approx(sum(ws.clear) / len(ws.clear))
    plain = client.workspace("rowc", region=REGION, orientations=[YAW])
    assert plain.clear is None
    assert plain.feasible == ws.feasible
    om = client.orientation_workspace(
        "rowc",
        region=REGION,
        kind="max_tilt",
        half_angle=0.1,
        rings=1,
        azimuths=4,
        yaws=[0.05],
        interference=True,
    )
    assert om.max_clear_tilt is not None
    assert len(om.max_clear_tilt) == 30
    job = client.submit_workspace(
        "rowc", region=REGION, orientations=[YAW], interference=True, interference_margin=0.0
    )
    res = client.wait_job(job.id, poll=0.05, timeout=120)
    assert res.result["clear"] == ws.clear
    with pytest.raises(RequestInvalid):
        client.workspace("rowc", region=REGION, interference=True, interference_margin=20.0)


def test_async_client(tmp_path: Path) -> None:
    app = create_app(
        Settings(
            db_path=tmp_path / "a.sqlite3",
            token=SecretStr("t"),
            log_json=False,
            log_level="warning",
        )
    )

    async def run() -> None:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with AsyncClient("http://testserver", token="t", transport=transport) as c:
                ws = await c.workspace("rowc", region=REGION, orientations=[YAW], interference=True)
                assert ws.clear is not None
                om = await c.orientation_workspace(
                    "rowc", region=REGION, kind="constant", orientation=YAW, interference=True
                )
                assert om.clear == ws.clear
                job = await c.submit_workspace(
                    "rowc", region=REGION, orientations=[YAW], interference=True
                )
                res = await c.wait_job(job.id, poll=0.05, timeout=120)
                assert res.result["feasible_and_clear"] == ws.feasible_and_clear

    asyncio.run(run())
