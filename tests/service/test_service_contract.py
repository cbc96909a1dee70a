"""The service's side of the safety contract: one exception mapping, no 500
for physics, no NaN sent as null, bounded inputs, robust estimation sessions, stream error
replies with an action, the CLI's one-line errors and the websocket refusals.

Every test checks function (status codes, bodies, what a client sees), never a duration."""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import uvicorn
from fastapi import FastAPI
from fastapi.testclient import TestClient

from cdpr_devtools import free_port
from service.app import create_app
from tests.service.conftest import ROWC_POSE, TOKEN, make_settings

API = "/api/v1"


class _Records(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


class ThreadServer:
    """The app under a real uvicorn on 127.0.0.1, in a thread of this process (so a test can
    monkeypatch the domain it serves)."""

    def __init__(self, app: FastAPI) -> None:
        self.port = free_port()
        self.server = uvicorn.Server(
            uvicorn.Config(
                app,
                host="127.0.0.1",
                port=self.port,
                log_config=None,
                log_level="warning",
                access_log=False,
                ws="websockets-sansio",
                lifespan="on",
            )
        )
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> ThreadServer:
        self.thread.start()
        deadline = time.monotonic() + 180
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.05)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ThreadServer]:
    app = create_app(make_settings(tmp_path_factory.mktemp("live")))
    with ThreadServer(app) as srv:
        yield srv


def _client_port(response: httpx.Response) -> int:
    """The local port of the TCP connection that carried ``response``."""
    stream = response.extensions["network_stream"]
    return int(stream.get_extra_info("client_addr")[1])


# -- 12.10: an unexpected error is a JSON 500 with a request id, logged once, keep-alive kept --
def test_unexpected_error_is_json_500_logged_once_and_keeps_the_connection(
    live: ThreadServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    import service.routes.kinematics as kin

    def boom(*a: Any, **k: Any) -> Any:
        raise KeyError("injected bug")

    records = _Records()
    watched = [logging.getLogger(n) for n in ("cdpr", "uvicorn.error", "uvicorn")]
    for lg in watched:
        lg.addHandler(records)
    monkeypatch.setattr(kin, "cable_geometry", boom)
    try:
        with httpx.Client(base_url=live.url) as c:
            first = c.get(f"{API}/health")
            ports = [_client_port(first)]
            r = c.post(
                f"{API}/robots/rowc/geometry",
                json={"pose": ROWC_POSE},
                headers={"X-Request-ID": "probe-42"},
            )
            after = c.get(f"{API}/robots")
            ports.append(_client_port(after))
    finally:
        for lg in watched:
            lg.removeHandler(records)
    assert r.status_code == 500
    body = r.json()
    assert body["error"]["code"] == "internal_error"
    assert body["errors"][0]["code"] == "internal_error"
    assert body["request_id"] == "probe-42" == r.headers["x-request-id"]
    assert "KeyError" not in r.text  # no stack trace on the wire
    assert after.status_code == 200
    # one connection for all three requests: the server did not close it after the 500
    assert ports[0] == ports[1]
    errors = [x for x in records.records if x.levelno >= logging.ERROR]
    assert len(errors) == 1, [x.getMessage() for x in errors]
    assert getattr(errors[0], "request_id", None) == "probe-42"


def test_a_fresh_request_id_when_the_client_sends_none_or_a_bad_one(
    live: ThreadServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    import service.routes.kinematics as kin

    monkeypatch.setattr(kin, "cable_geometry", lambda *a, **k: {}["x"])
    with httpx.Client(base_url=live.url) as c:
        a = c.post(f"{API}/robots/rowc/geometry", json={})
        b = c.post(
            f"{API}/robots/rowc/geometry", json={}, headers={"X-Request-ID": "a b" + "x" * 80}
        )
    ids = {a.json()["request_id"], b.json()["request_id"]}
    assert len(ids) == 2
    assert all(len(i) == 32 for i in ids)


# -- 12.2 / 12.8: a numerical library failing inside a solver is a status, not a 500 ----------
@pytest.fixture(scope="module")
def tc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    app = create_app(make_settings(tmp_path_factory.mktemp("contract")))
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


def _raise(exc: BaseException) -> Any:
    def f(*a: Any, **k: Any) -> Any:
        raise exc

    return f


@pytest.mark.parametrize(
    "exc",
    [
        np.linalg.LinAlgError("SVD did not converge"),
        FloatingPointError("overflow"),
        ValueError("cvxpy: inf data"),
        RuntimeError("proxsuite: workspace"),
    ],
)
def test_solver_failure_is_solver_error_with_emergency_stop(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch, exc: BaseException
) -> None:
    import service.routes.tension as routes

    monkeypatch.setattr(routes, "distribute", _raise(exc))
    for path in ("distribute", "polygon", "stiffness"):
        r = tc.post(f"{API}/robots/rowc/{path}", json={"pose": ROWC_POSE})
        assert r.status_code == 200, (path, r.text)
        body = r.json()
        assert body["status"] == "solver_error"
        if path != "polygon":
            assert body["action"] == "emergency_stop"
        if path == "distribute":
            assert body["tensions"] is None  # the reply rule: nothing to apply
            assert body["motor_torques"] is None
            assert body["diagnostic_tensions"] is None
            assert body["feasible"] is False
            assert "request id" in body["message"]


def test_a_bug_in_the_tension_route_is_still_a_500(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only numerical-library failures become statuses: a programming error stays visible."""
    import service.routes.tension as routes

    monkeypatch.setattr(routes, "distribute", _raise(KeyError("bug")))
    r = tc.post(f"{API}/robots/rowc/distribute", json={"pose": ROWC_POSE})
    assert r.status_code == 500
    assert r.json()["request_id"]


def test_nan_from_a_solver_is_never_null_on_the_wire(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """NaN from a solver → solver_error + emergency_stop with no tensions at all (never NaN,
    never zeros that look like a command)."""
    import service.routes.tension as routes

    real = routes.distribute

    def nan_tensions(*a: Any, **k: Any) -> Any:
        d = real(*a, **k)
        return dataclasses.replace(d, tensions=np.full_like(d.tensions, np.nan))

    monkeypatch.setattr(routes, "distribute", nan_tensions)
    r = tc.post(f"{API}/robots/rowc/distribute", json={"pose": ROWC_POSE})
    assert r.status_code == 200
    body = r.json()
    assert body["tensions"] is None
    assert body["motor_torques"] is None
    assert body["diagnostic_tensions"] is None
    assert body["status"] == "solver_error"
    assert body["action"] == "emergency_stop"
    r = tc.post(f"{API}/robots/rowc/stiffness", json={"pose": ROWC_POSE})
    assert r.status_code == 200
    assert r.json()["status"] == "solver_error"


# -- 12.8: physical magnitudes are bounded by the schemas (api_schemas/limits.py) -------------
@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("robots/rowc/stiffness", {"tensions": [1e308] * 8}, "tensions[0]"),
        (
            "robots/rowc/stiffness",
            {"tensions": [50.0] * 8, "wrench_increment": [1e300] + [0] * 5},
            "wrench_increment[0]",
        ),
        (
            "robots/rowc/distribute",
            {"reference": [1e308] * 8, "method": "qp_reference"},
            "reference[0]",
        ),
        ("robots/rowc/forward-kinematics", {"lengths": [1e308] * 8}, "lengths[0]"),
        (
            "robots/rowc/estimation/payload",
            {"poses": [ROWC_POSE], "tensions": [[1.7e308] * 8]},
            "tensions[0][0]",
        ),
    ],
)
def test_unphysical_magnitudes_are_422_naming_the_field(
    tc: TestClient, path: str, body: dict[str, Any], field: str
) -> None:
    r = tc.post(f"{API}/{path}", json=body)
    assert r.status_code == 422, r.text
    assert r.json()["error"]["field"] == field


def test_stream_fast_path_uses_the_schema_limits() -> None:
    """service/stream/endpoint.py checks plain messages against the same constants as the
    schemas."""
    import inspect

    import service.stream.endpoint as stream
    from api_schemas import limits

    src = inspect.getsource(stream._fast_fields)
    assert "1e4" not in src
    assert "1e7" not in src
    assert stream._fast_fields({"seq": 1, "pose": [limits.MAX_POSITION, 0, 0, 0, 0, 0]})
    assert (
        stream._fast_fields({"seq": 1, "pose": [limits.MAX_POSITION * 1.01, 0, 0, 0, 0, 0]}) is None
    )


# -- 12.9: one extreme sample cannot poison an estimation session -----------------------------
def _rowc_sample(tc: TestClient) -> dict[str, Any]:
    d = tc.post(f"{API}/robots/rowc/distribute", json={"pose": ROWC_POSE}).json()
    return {"pose": ROWC_POSE, "tensions": d["tensions"]}


def test_estimation_session_refuses_and_survives_extreme_samples(tmp_path: Path) -> None:
    """Input: 1.7e308 tensions are 422 naming the field and never stored. Replay: a stored
    sample that cannot be absorbed (written by an older version) is skipped and reported in
    ``skipped_samples`` after a restart (a new app on the same SQLite file), never fatal."""
    import json
    import sqlite3

    auth = {"Authorization": f"Bearer {TOKEN}"}
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        sid = c.post(f"{API}/robots/rowc/estimation/sessions", json={}, headers=auth).json()["id"]
        good = _rowc_sample(c)
        r = c.post(
            f"{API}/estimation/sessions/{sid}/samples", json={"samples": [good]}, headers=auth
        )
        assert r.status_code == 200, r.text
        bad = {"pose": ROWC_POSE, "tensions": [1.7e308] * 8}
        r = c.post(
            f"{API}/estimation/sessions/{sid}/samples", json={"samples": [good, bad]}, headers=auth
        )
        assert r.status_code == 422
        assert r.json()["error"]["field"] == "samples[1].tensions[0]"
        ok = c.get(f"{API}/estimation/sessions/{sid}", headers=auth).json()
        assert ok["samples"] == 1
        assert ok["skipped_samples"] == []
    # what an older version let in: poisoned rows in the database
    with sqlite3.connect(settings.db_path) as db:
        db.executemany(
            "INSERT INTO estimation_samples (session_id, seq, sample) VALUES (?, ?, ?)",
            [(sid, 1, json.dumps(bad)), (sid, 2, "{not json"), (sid, 3, json.dumps(good))],
        )
        db.execute("UPDATE estimation_sessions SET samples = 4 WHERE id = ?", (sid,))
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:  # a restart
        r = c.get(f"{API}/estimation/sessions/{sid}", headers=auth)
        assert r.status_code == 200, r.text
        assert r.json()["skipped_samples"] == [1, 2]
        assert r.json()["estimate"]["status"] != "no_data"
        r = c.post(
            f"{API}/estimation/sessions/{sid}/samples", json={"samples": [good]}, headers=auth
        )
        assert r.status_code == 200, r.text
        assert r.json()["samples"] == 5
        assert r.json()["skipped_samples"] == [1, 2]
        assert c.delete(f"{API}/estimation/sessions/{sid}", headers=auth).status_code == 200


# -- 13.7: websocket refusals as documented, seen by a real client on a real server -----------
def _close_of(url: str, **kw: Any) -> tuple[int | None, str]:
    """Open a stream with the websockets client; (close code, reason) of the refusal."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    # the handshake succeeds (101, not a bare 403); the close frame says why
    with connect(url, open_timeout=30, **kw) as ws, pytest.raises(ConnectionClosed) as exc:
        ws.recv(timeout=30)
    rcvd = exc.value.rcvd
    return (rcvd.code, rcvd.reason) if rcvd is not None else (None, "")


def test_websocket_refusals_close_with_the_documented_codes(live: ThreadServer) -> None:
    base = f"ws://127.0.0.1:{live.port}{API}/robots"
    auth = {"Authorization": f"Bearer {TOKEN}"}
    code, reason = _close_of(f"{base}/rowc/stream")
    assert code == 1008
    assert reason
    code, _ = _close_of(f"{base}/rowc/stream", additional_headers={"Authorization": "Bearer x"})
    assert code == 1008
    code, reason = _close_of(f"{base}/nope/stream", additional_headers=auth)
    assert code == 4404
    assert "nope" in reason
    code, reason = _close_of(f"{base}/rowc/stream?nu=2", additional_headers=auth)
    assert code == 1008
    assert "nu" in reason
    code, reason = _close_of(f"{base}/rowc/stream?nu=abc", additional_headers=auth)
    assert code == 1008
    assert "nu" in reason
    code, reason = _close_of(f"{base}/rowc/stream?method=nope", additional_headers=auth)
    assert code == 1008
    assert "method" in reason


def test_stream_origin_checked_without_a_token(tmp_path: Path) -> None:
    """Without a token a browser page from another origin cannot open the stream; an allowed
    origin (CDPR_STREAM_ORIGINS) and clients without Origin can."""
    from websockets.sync.client import connect

    app = create_app(make_settings(tmp_path, token=None, stream_origins=["http://hmi.local"]))
    with ThreadServer(app) as srv:
        url = f"ws://127.0.0.1:{srv.port}{API}/robots/rowc/stream"
        code, reason = _close_of(url, origin="http://evil.example")  # type: ignore[arg-type]
        assert code == 1008
        assert "origin" in reason
        for kw in ({}, {"origin": "http://hmi.local"}):
            with connect(url, open_timeout=30, **kw) as ws:  # type: ignore[arg-type]
                ws.send('{"seq": 1, "pose": [1.5, 0.35, 0.59, 0, 0, 0]}')
                assert '"seq":1' in str(ws.recv(timeout=30))


def test_stream_accepts_the_servers_own_loopback_origin(tmp_path: Path) -> None:
    """The console served by this loopback server (Origin http://127.0.0.1:<port> or
    http://localhost:<port>) opens the stream with nothing configured; the same host on
    another port, another scheme, or another name resolving here (DNS rebinding) does not."""
    from websockets.sync.client import connect

    app = create_app(make_settings(tmp_path, token=None))
    with ThreadServer(app) as srv:
        url = f"ws://127.0.0.1:{srv.port}{API}/robots/rowc/stream"
        for origin in (f"http://127.0.0.1:{srv.port}", f"http://localhost:{srv.port}"):
            with connect(url, open_timeout=30, origin=origin) as ws:  # type: ignore[arg-type]
                ws.send('{"seq": 1, "pose": [1.5, 0.35, 0.59, 0, 0, 0]}')
                assert '"seq":1' in str(ws.recv(timeout=30))
        for origin in (
            f"http://127.0.0.1:{srv.port + 1}",
            f"https://127.0.0.1:{srv.port}",
            f"http://rebound.example:{srv.port}",
            "http://127.0.0.1",
            "null",
        ):
            code, reason = _close_of(url, origin=origin)  # type: ignore[arg-type]
            assert code == 1008, origin
            assert "not allowed" in reason


def test_stream_error_replies_carry_an_action(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """12 (stream): every reply that carries no applicable tensions says emergency_stop with
    a status; a solver failure is a solver_error reply without tensions; the stream goes on."""
    import json

    import service.stream.endpoint as stream

    auth = {"Authorization": f"Bearer {TOKEN}"}
    with tc.websocket_connect(f"{API}/robots/rowc/stream", headers=auth) as ws:
        for frame in (
            "{bad json",
            json.dumps({"seq": 2, "pose": [1, 2]}),
            json.dumps({"seq": 3, "pose": [float("nan")] * 6}).replace("NaN", "1e999"),
        ):
            ws.send_text(frame)
            reply = json.loads(ws.receive_text())
            assert reply["action"] == "emergency_stop", reply
            assert reply["status"] == reply["error"]["code"]
        monkeypatch.setattr(stream, "distribute", _raise(np.linalg.LinAlgError("svd")))
        ws.send_text(json.dumps({"seq": 4, "pose": ROWC_POSE, "method": "pseudo_inverse"}))
        reply = json.loads(ws.receive_text())
        assert reply["seq"] == 4
        assert reply["status"] == "solver_error"
        assert reply["action"] == "emergency_stop"
        assert reply["tensions"] is None
        assert reply["motor_torques"] is None
        monkeypatch.setattr(stream, "distribute", _raise(KeyError("bug")))
        ws.send_text(json.dumps({"seq": 5, "pose": ROWC_POSE, "method": "pseudo_inverse"}))
        reply = json.loads(ws.receive_text())
        assert reply["error"]["code"] == "internal_error"
        assert reply["action"] == "emergency_stop"
        monkeypatch.undo()
        ws.send_text(json.dumps({"seq": 6, "pose": ROWC_POSE}))
        assert json.loads(ws.receive_text())["status"] == "feasible"


def test_undefined_geometry_is_422_naming_the_pose(
    tc: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A NaN in a numbers-only geometry answer (a cable of zero length has no direction) is a
    422 ``undefined_result`` naming ``pose``, never null in a number field and never a 500."""

    import service.routes.kinematics as kin

    real = kin.cable_geometry

    def nan_directions(*a: Any, **k: Any) -> Any:
        g = real(*a, **k)
        return dataclasses.replace(g, unit_vectors=np.full_like(g.unit_vectors, np.nan))

    monkeypatch.setattr(kin, "cable_geometry", nan_directions)
    for path in ("geometry", "wrench-matrix"):
        r = tc.post(f"{API}/robots/rowc/{path}", json={"pose": ROWC_POSE})
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] == "undefined_result"
        assert r.json()["error"]["field"] == "pose"


# -- 12.1 / 12.2 (service side): degenerate poses through REST and the stream ----------------
METHODS = [
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_grid",
    "sotda_corners",
    "sotda_exact",
    "intermediate",
    "qp_min_norm",
    "qp_reference",
    "qp_stiffness",
    "lp_feasibility",
]


def _edge_poses(tc: TestClient) -> list[list[float]]:
    """ROWC: platform anchor 1 on exit point 1 (zero length) and 1e-9 m from it; a pose far
    outside the frame."""
    d = tc.get(f"{API}/robots/rowc").json()["definition"]
    a, b = d["cables"][0]["exit_point"], d["cables"][0]["anchor_point"]
    on = [a[i] - b[i] for i in range(3)]
    return [[*on, 0, 0, 0], [on[0] + 1e-9, on[1], on[2], 0, 0, 0], [500.0, 0, 0, 0, 0, 0]]


def _holds_the_contract(reply: dict[str, Any]) -> None:
    if reply["action"] != "emergency_stop":
        assert reply["feasible"] is True, reply
        assert reply["status"] in ("feasible", "degenerate"), reply
        assert None not in reply["tensions"]
    else:
        assert reply["status"] not in ("feasible",), reply
        assert reply["tensions"] is None, reply  # the reply rule
        assert reply["motor_torques"] is None, reply


@pytest.mark.parametrize("method", METHODS)
def test_degenerate_poses_keep_the_contract_on_rest_and_stream(tc: TestClient, method: str) -> None:
    """Every method at a zero-length cable, 1e-9 m from it and far outside the frame: 200 with
    applicable tensions or a status with emergency_stop, on REST and on the stream alike."""
    import json

    poses = _edge_poses(tc)
    auth = {"Authorization": f"Bearer {TOKEN}"}
    for pose in poses:
        r = tc.post(f"{API}/robots/rowc/distribute", json={"pose": pose, "method": method})
        assert r.status_code == 200, r.text
        _holds_the_contract(r.json())
    from starlette.websockets import WebSocketDisconnect

    refused = None
    with tc.websocket_connect(f"{API}/robots/rowc/stream?method={method}", headers=auth) as ws:
        for seq, pose in enumerate(poses):
            if seq == 0:
                try:
                    ws.send_text(json.dumps({"seq": -1, "pose": poses[2]}))
                    ws.receive_text()
                except WebSocketDisconnect as exc:  # a method refused for streams (13.4)
                    refused = exc.code
                    break
            ws.send_text(json.dumps({"seq": seq, "pose": pose}))
            reply = json.loads(ws.receive_text())
            assert reply["seq"] == seq
            if "error" in reply:
                assert reply["action"] == "emergency_stop"
            else:
                _holds_the_contract(reply)
    assert refused in (None, 1008)


def test_the_python_client_sees_the_refusal_at_open(live: ThreadServer) -> None:
    """cdpr_client raises StreamClosed when opening a refused stream, naming code and reason."""
    from cdpr_client import Client
    from cdpr_client._errors import StreamClosed

    with Client(live.url, token="wrong") as c, pytest.raises(StreamClosed) as exc:
        c.stream("rowc")
    assert "1008" in str(exc.value)
    with Client(live.url, token=TOKEN) as c, pytest.raises(StreamClosed) as exc:
        c.stream("nope")
    assert "4404" in str(exc.value)
    with Client(live.url, token=TOKEN) as c, c.stream("rowc", deadline=30.0) as s:
        assert s.step({"pose": ROWC_POSE}).feasible


@pytest.mark.parametrize(
    "method",
    ["sotda_exact", "sotda_grid", "lp_feasibility", "qp_min_norm", "qp_reference", "qp_stiffness"],
)
def test_stream_refuses_methods_without_a_bounded_cost(tc: TestClient, method: str) -> None:
    """A method whose per-message cost has no bound is refused at stream open
    (1008 with the reason) and, asked for in a message, answered with an error reply that
    says emergency_stop; the stream goes on."""
    from starlette.websockets import WebSocketDisconnect

    auth = {"Authorization": f"Bearer {TOKEN}"}
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        tc.websocket_connect(f"{API}/robots/rowc/stream?method={method}", headers=auth) as ws,
    ):
        ws.receive_json()
    assert refused.value.code == 1008
    assert "bounded" in (refused.value.reason or "")
    with tc.websocket_connect(f"{API}/robots/rowc/stream", headers=auth) as ws:
        ws.send_json({"seq": 1, "pose": ROWC_POSE, "method": method})
        bad = ws.receive_json()
        ws.send_json({"seq": 2, "pose": ROWC_POSE})
        good = ws.receive_json()
    assert bad["seq"] == 1
    assert bad["action"] == "emergency_stop"
    assert bad["error"]["field"] == "method"
    assert good["status"] == "feasible"
