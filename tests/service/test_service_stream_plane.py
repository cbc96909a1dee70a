"""Dedicated stream plane (service/stream/plane.py) against a real uvicorn on 127.0.0.1: the
child process serves the stream on its own port with the same replies as the HTTP port, the
client finds it through /ready, auth holds there, it sees robots created after it started, it
has its own /metrics, and a killed plane is reported and restarted on the same port."""

from __future__ import annotations

import os
import signal
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from cdpr_client import Client, StreamClosed
from cdpr_devtools import LiveServer

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
WE = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def plane_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    db: Path = tmp_path_factory.mktemp("plane") / "plane.sqlite3"
    with LiveServer(db, token="plane-token", env={"CDPR_STREAM_PORT": "0"}) as srv:
        yield srv


def _ready(srv: LiveServer) -> dict[str, str]:
    with Client(srv.url, token=srv.token) as c:
        return dict(c.ready().detail)


def _steps(c: Client, n: int, **kw: object) -> list[list[float]]:
    with c.stream(
        "rowc", encoding="msgpack", method="intermediate", nu=0.5, deadline=5.0, **kw
    ) as s:  # type: ignore[arg-type]
        out = []
        for i in range(n):
            pose = [POSE[0] + 1e-4 * i, *POSE[1:]]
            reply = s.step({"seq": i + 1, "pose": pose, "external_wrench": WE})
            assert reply.seq == i + 1
            assert reply.feasible
            out.append(list(reply.tensions))
        return out


def test_ready_advertises_the_plane_and_the_client_uses_it(plane_server: LiveServer) -> None:
    detail = _ready(plane_server)
    port = int(detail["stream_port"])
    assert port != plane_server.port
    assert detail["stream_plane"] == "up"
    with Client(plane_server.url, token=plane_server.token) as c:
        assert c.stream_port() == port
        on_plane = _steps(c, 300)
        on_http = _steps(c, 300, discover=False)  # the endpoint stays on the HTTP port
    assert on_plane == on_http  # same solver, same continuity: identical replies


def test_plane_requires_the_token_and_answers_bad_frames(plane_server: LiveServer) -> None:
    with (
        Client(plane_server.url) as anonymous,
        pytest.raises(StreamClosed),
        anonymous.stream("rowc", deadline=5.0) as s,
    ):
        s.step({"pose": POSE})
    with (
        Client(plane_server.url, token=plane_server.token) as c,
        c.stream("rowc", encoding="json", deadline=5.0) as s,
    ):
        s.send_raw("{oops")
        assert s.recv_raw(5.0)["error"]["code"] == "malformed"
        assert s.step({"seq": 7, "pose": POSE}).seq == 7


def test_plane_sees_robots_created_after_it_started(plane_server: LiveServer) -> None:
    with Client(plane_server.url, token=plane_server.token) as c:
        d = dict(c.get_robot("rowc").definition, name="plane-bot")
        c.create_robot(d)
        with c.stream("plane-bot", encoding="msgpack", method="barycenter", deadline=5.0) as s:
            assert s.step({"pose": POSE}).feasible


def test_plane_has_its_own_metrics(plane_server: LiveServer) -> None:
    port = int(_ready(plane_server)["stream_port"])
    with Client(plane_server.url, token=plane_server.token) as c:
        _steps(c, 50)
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5) as r:
        text = r.read().decode()
    counts = [
        float(line.split()[-1])
        for line in text.splitlines()
        if line.startswith('cdpr_stream_messages_total{encoding="msgpack",robot="rowc"}')
    ]
    assert counts
    assert counts[0] >= 50


def _ready_status(srv: LiveServer) -> tuple[int, dict[str, str]]:
    import json
    import urllib.error

    try:
        with urllib.request.urlopen(srv.url + "/api/v1/ready", timeout=5) as r:
            return r.status, json.loads(r.read())["detail"]
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())["detail"]


def test_a_killed_plane_is_reported_and_restarted(plane_server: LiveServer) -> None:
    status, detail = _ready_status(plane_server)
    assert status == 200
    pid, port = int(detail["stream_plane_pid"]), int(detail["stream_port"])
    os.kill(pid, signal.SIGKILL)
    # the kernel may take a moment to tear the child down; a restart takes seconds (imports,
    # warm-up), so the down state is observable well before the plane is back
    deadline = time.monotonic() + 10
    status, detail = _ready_status(plane_server)
    while status == 200 and detail["stream_plane_pid"] == str(pid) and time.monotonic() < deadline:
        time.sleep(0.02)
        status, detail = _ready_status(plane_server)
    assert status == 503, detail
    assert detail["stream_plane"] == "down", detail
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        status, detail = _ready_status(plane_server)
        if status == 200:
            break
        time.sleep(0.1)
    assert status == 200
    assert detail["stream_plane"] == "up"
    assert int(detail["stream_plane_pid"]) != pid
    assert int(detail["stream_port"]) == port
    assert int(detail["stream_plane_restarts"]) == 1
    with Client(plane_server.url, token=plane_server.token) as c:
        assert len(_steps(c, 20)) == 20  # streams work again, on the same port
