"""cdpr_client against a real uvicorn on 127.0.0.1 (subprocess): REST, and the stream over a real
socket: 10,000 cycles in JSON and msgpack with seq matched, an injected malformed message
answered with an error while the stream continues, reconnect."""

from __future__ import annotations

import json
from typing import Literal

import pytest

from cdpr_client import (
    ApiError,
    Client,
    SansIOTransport,
    Stream,
    StreamReplyError,
    StreamTimeout,
    WebsocketsTransport,
)
from cdpr_devtools import LiveServer

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


def test_rest_over_real_socket(live: LiveServer) -> None:
    with Client(live.url, token=live.token) as c:
        assert c.health().status == "ok"
        assert c.ready().status == "ok"
        assert c.get_robot("romp").cables == 8
        d = c.distribute("rowc", pose=POSE, method="sotda_corners")
        assert d.feasible
        with pytest.raises(ApiError) as exc:
            c.get_robot("nope")
        assert exc.value.status == 404
    with Client(live.url) as anonymous, pytest.raises(ApiError) as exc:
        anonymous.create_robot({"name": "x"})
    assert exc.value.status == 401


@pytest.mark.parametrize("encoding", ["json", "msgpack"])
def test_stream_10000_cycles(live: LiveServer, encoding: Literal["json", "msgpack"]) -> None:
    with (
        Client(live.url, token=live.token) as c,
        c.stream("rowc", encoding=encoding, method="intermediate", nu=0.5, deadline=5.0) as s,
    ):
        for i in range(1, 10_001):
            pose = [1.5 + 1e-5 * (i % 100), 0.35, 0.59, 0.0, 0.0, 0.0]
            reply = s.step({"seq": i, "pose": pose, "external_wrench": [0, 30, 0, 0, 0, 0]})
            assert reply.seq == i
            if i == 5000:  # inject a malformed frame: error reply, stream continues
                s.send_raw(b"\xc1\xc1" if encoding == "msgpack" else "{oops")
                err = s.recv_raw(timeout=5.0)
                assert err["error"]["code"] == "malformed"
                with pytest.raises(StreamReplyError) as exc:
                    s.step({"seq": 5000, "pose": [0.0, 0.0]})
                assert exc.value.seq == 5000
                assert exc.value.field == "pose"
        assert reply.feasible
        assert reply.compute_us > 0


def test_stream_reconnect_and_timeout(live: LiveServer) -> None:
    with Client(live.url, token=live.token) as c:
        for _ in range(3):  # reconnect: new connection, fresh context, seq restarts
            with c.stream("rowc", encoding="msgpack", deadline=5.0) as s:
                assert s.step({"pose": POSE}).seq == 1
                assert s.step({"pose": POSE}).seq == 2
        with c.stream("rowc", deadline=1e-7) as s, pytest.raises(StreamTimeout):
            s.step({"pose": POSE})
        with c.stream("rowc", deadline=5.0) as s:
            s.send_raw(json.dumps({"seq": 1, "pose": POSE}))
            assert s.recv_raw(timeout=5.0)["seq"] == 1


def test_stream_rejects_bad_token(live: LiveServer) -> None:
    from websockets.exceptions import InvalidStatus

    with Client(live.url, token="wrong") as c, pytest.raises((InvalidStatus, Exception)):
        c.stream("rowc")


@pytest.mark.parametrize("transport_cls", [SansIOTransport, WebsocketsTransport])
def test_both_socket_transports(live: LiveServer, transport_cls: type) -> None:
    url = live.url.replace("http://", "ws://") + "/api/v1/robots/rowc/stream?method=barycenter"
    with Stream(
        transport_cls(url, encoding="msgpack", token=live.token), encoding="msgpack", deadline=5.0
    ) as s:
        for _ in range(200):
            reply = s.step({"pose": POSE})
        assert reply.seq == 200
        assert reply.feasible
