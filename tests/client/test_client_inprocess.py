"""cdpr_client against the real app in-process (sync: app transport; async: ASGITransport)."""

from __future__ import annotations

import asyncio
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

import cdpr_client
from api_schemas.robots import RobotDetail
from api_schemas.tension import DistributionResponse
from cdpr_client import (
    ApiError,
    AsyncClient,
    Client,
    InProcessTransport,
    JobFailed,
    RequestInvalid,
    StreamReplyError,
)
from service.app import create_app
from service.settings import Settings

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


def test_public_surface() -> None:
    assert "Client" in cdpr_client.__all__
    assert "AsyncClient" in cdpr_client.__all__
    assert (Path(cdpr_client.__file__).parent / "py.typed").exists()


def test_clearance(client: Client) -> None:
    """ROWC at home: its lower crossing pairs touch (the worst clearance −d); tilted 0.05 rad
    about z every pair is clear."""
    c = client.clearance("rowc")
    assert c.interference
    assert c.worst == pytest.approx(-2 * np.sqrt(8.1e-7 / np.pi), abs=1e-12)
    assert c.pairs[c.worst_pair or 0].crossing
    tilted = client.clearance("rowc", [[1.5, 0.35, 0.59, 0, 0, 0.05]], margin=0.0)
    assert not tilted.interference
    assert tilted.poses[0].status == "clear"
    stop = client.emergency_stop(
        "romp", pose=[0, -0.12, 1.5175, 0, 0, 0], twist=[0.5, 0, 0, 0, 0, 0], interference=True
    )
    assert stop.clearance is not None
    assert stop.clearance.status == "clear"


def test_registry_roundtrip(client: Client) -> None:
    ids = [r.id for r in client.list_robots().robots]
    assert ids[:2] == ["romp", "rowc"]
    rowc = client.get_robot("rowc")
    assert isinstance(rowc, RobotDetail)
    assert rowc.cables == 8
    d = dict(rowc.definition, name="client-bot")
    created = client.create_robot(d)
    assert created.version == 1
    updated = client.update_robot("client-bot", d, expected_version=1)
    assert updated.version == 2
    with pytest.raises(ApiError) as exc:
        client.update_robot("client-bot", d, expected_version=1)
    assert exc.value.status == 409
    assert exc.value.field == "expected_version"
    assert [v.version for v in client.robot_versions("client-bot").versions] == [1, 2]
    with pytest.raises(ApiError) as exc:
        client.delete_robot("romp")
    assert exc.value.status == 403
    assert client.delete_robot("client-bot", expected_version=2).deleted
    with pytest.raises(ApiError) as exc:
        client.get_robot("client-bot")
    assert exc.value.status == 404


def test_compute_endpoints(client: Client) -> None:
    g = client.geometry("rowc", POSE)
    assert len(g.lengths) == 8
    W = np.array(client.wrench_matrix("rowc", POSE).matrix)
    assert W.shape == (6, 8)
    L = client.cable_lengths("rowc", [POSE, POSE]).lengths
    assert np.allclose(L[0], g.lengths)
    d = client.distribute(
        "rowc", pose=POSE, method="intermediate", nu=0.5, external_wrench=[0, 30, 0, 0, 0, 0]
    )
    assert d.status == "feasible"
    assert np.abs(W @ np.array(d.tensions) + np.array(d.wrench)).max() < 1e-6
    p = client.polygon("rowc", pose=POSE)
    assert p.kind == "polygon"
    assert p.so is not None
    s = client.stiffness("rowc", pose=POSE, wrench_increment=[0, 1, 0, 0, 0, 0])
    assert s.displacement is not None
    with pytest.raises(RequestInvalid):  # validated client-side with the wire model
        client.distribute("rowc", pose=[1, 2, 3])
    with pytest.raises(ApiError) as exc:  # and server-side
        client.request("POST", "/robots/rowc/distribute", DistributionResponse, {"pose": [1, 2, 3]})
    assert exc.value.status == 422
    assert exc.value.field == "pose"


def test_jobs_with_progress(client: Client) -> None:
    ws = client.workspace("rowc", region={"kind": "slice", "shape": [10, 10]})
    assert ws.n_points == 100
    assert (
        client.workspace_plot("rowc", region={"kind": "slice", "shape": [8, 8]})[:4] == b"\x89PNG"
    )
    small = client.submit_workspace(
        "rowc", region={"kind": "grid", "shape": [6, 6, 6]}, plot=True, include_points=False
    )
    client.wait_job(small.id, poll=0.05, timeout=60)
    assert client.job_plot(small.id)[:4] == b"\x89PNG"
    job = client.submit_workspace(
        "rowc", region={"kind": "grid", "shape": [25, 25, 25]}, include_points=False
    )
    seen: list[float] = []
    result = client.wait_job(job.id, lambda info: seen.append(info.progress), poll=0.05, timeout=60)
    assert result.result["n_points"] == 25**3
    assert seen
    assert seen[-1] == 1.0
    big = client.submit_workspace(
        "rowc", region={"kind": "grid", "shape": [90, 90, 90]}, include_points=False
    )
    client.cancel_job(big.id)
    with pytest.raises(JobFailed) as exc:
        client.wait_job(big.id, poll=0.05, timeout=60)
    assert exc.value.state == "cancelled"


def test_stream_in_process(client: Client, test_client: TestClient) -> None:
    with (
        test_client.websocket_connect(
            "/api/v1/robots/rowc/stream?encoding=msgpack&method=sotda_corners",
            headers={"Authorization": f"Bearer {client.token}"},
        ) as session,
        client.stream(
            "rowc", encoding="msgpack", deadline=None, transport=InProcessTransport(session)
        ) as s,
    ):
        for _ in range(20):
            reply = s.step({"pose": POSE})
            assert reply.status == "feasible"
        assert reply.seq == 20
        with pytest.raises(StreamReplyError) as exc:
            s.step({"pose": [1.0, 2.0]})
        assert exc.value.field == "pose"
        assert exc.value.seq == 21
        assert s.step({"pose": POSE}).seq == 22


def test_retries_idempotent_calls_only() -> None:
    calls = {"n": 0}

    def handler(request: httpx.Request) -> httpx.Response:
        calls["n"] += 1
        if calls["n"] < 3:
            return httpx.Response(503, json={"error": {"code": "busy", "message": "x"}})
        return httpx.Response(200, json={"status": "ok", "version": "t", "detail": {}})

    with Client("http://x", transport=httpx.MockTransport(handler), backoff=0.001) as c:
        assert c.health().status == "ok"
        assert calls["n"] == 3
    calls["n"] = 0

    def always_503(request: httpx.Request) -> httpx.Response:
        calls["n"] += 1
        return httpx.Response(503, json={"error": {"code": "busy", "message": "x"}})

    with Client("http://x", transport=httpx.MockTransport(always_503), backoff=0.001) as c:
        with pytest.raises(ApiError):
            c.create_robot({"name": "x"})
        assert calls["n"] == 1  # POST /robots is not retried


def test_async_client_over_asgi_transport(tmp_path: Path) -> None:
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
                assert (await c.health()).status == "ok"
                robots = await c.list_robots()
                assert [r.id for r in robots.robots][:2] == ["romp", "rowc"]
                d = await c.distribute("rowc", pose=POSE, method="barycenter")
                assert d.feasible
                p = await c.polygon("romp")
                assert p.kind == "polygon"
                cl = await c.clearance("rowc", [POSE], detail="worst")
                assert cl.poses[0].status == "interference"
                assert cl.poses[0].clearances is None
                rowc = await c.get_robot("rowc")
                made = await c.create_robot(dict(rowc.definition, name="async-bot"))
                assert made.version == 1
                job = await c.submit_workspace("rowc", region={"kind": "grid", "shape": [8, 8, 8]})
                res = await c.wait_job(job.id, poll=0.05, timeout=60)
                assert res.result["n_points"] == 512
                with pytest.raises(ApiError):
                    await c.get_robot("nope")

    asyncio.run(run())


def test_motion_and_estimation_methods(client: Client) -> None:
    lim = {"max_velocity": 0.1, "max_acceleration": 0.2, "max_jerk": 1.0}
    tr = client.point_to_point(
        "rowc",
        current={"pose": POSE},
        target=[1.6, 0.35, 0.59, 0, 0, 0],
        limits=lim,
        sampling={"model": "I", "decimate": 10},
    )
    assert tr.status == "ok"
    assert tr.samples is not None
    path = client.path_trajectory(
        "rowc", reference="rowc_line", sampling={"model": "I", "include_samples": False}
    )
    assert path.feasibility == "feasible"
    stop = client.emergency_stop(
        "rowc", state={"pose": POSE, "twist": [0.1, 0, 0, 0, 0, 0]}, model="I"
    )
    assert stop.hold is not None
    opt = client.emergency_stop(
        "rowc",
        state={"pose": POSE, "twist": [0.2, 0, 0, 0, 0, 0]},
        model="I",
        strategy="optimal",
        max_jerk=100.0,
        max_acceleration=100.0,
        stop_objective="time",
    )
    assert opt.strategy == "optimal"
    assert opt.status == "feasible"
    assert opt.optimal is not None
    assert opt.optimal.solver_status
    d = client.distribute("rowc", pose=POSE)
    est = client.estimate_payload("rowc", poses=[POSE], tensions=[d.tensions])
    assert abs(est.mass - 14.0) < 1e-6
    session = client.create_session("rowc", forgetting=1.0)
    info = client.add_samples(session.id, [{"pose": POSE, "tensions": d.tensions}] * 2)
    assert info.samples == 2
    assert client.get_session(session.id).estimate is not None
    assert client.delete_session(session.id).deleted
    L = client.geometry("rowc", [1.52, 0.36, 0.6, 0, 0, 0]).lengths
    fk = client.forward_kinematics("rowc", lengths=L, guess=POSE)
    assert fk.status == "converged"
    job = client.submit_calibration("romp", simulate={"data_model": "M1"})
    res = client.wait_job(job.id, poll=0.1, timeout=120)
    assert res.result["status"] in ("converged", "stationary")
    assert client.calibrations("romp").calibrations


def test_catenary_robot_through_the_client(client: Client) -> None:
    """A robot with sagging cables: its summary, /distribute and /cable-lengths say so and
    carry the catenary figures."""
    from models.presets import sagging_definition

    d = sagging_definition("camera4") | {"name": "client-sag"}
    created = client.create_robot(d)
    assert created.cable_model == "catenary"
    answer = client.distribute("client-sag")
    assert answer.cable_model == "catenary"
    assert answer.details["catenary"]["converged"]
    lengths = client.cable_lengths("client-sag", [[0.0, 0.0, 20.0, 0.0, 0.0, 0.0]])
    assert lengths.cable_model == "catenary"
    assert lengths.statuses == ["feasible"]
    assert lengths.unstrained_lengths is not None
    assert client.delete_robot("client-sag", expected_version=1).deleted
