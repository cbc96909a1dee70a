"""Websocket stream in-process: seq echo, JSON and msgpack, errors per message, auth."""

from __future__ import annotations

import json

import msgpack
import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
URL = "/api/v1/robots/rowc/stream"


def test_json_stream_echoes_seq_and_matches_rest(client: TestClient, auth: dict) -> None:
    rest = client.post(
        "/api/v1/robots/rowc/distribute", json={"pose": POSE, "method": "sotda_corners"}
    ).json()
    with client.websocket_connect(URL + "?method=sotda_corners", headers=auth) as ws:
        for seq in range(50):
            ws.send_text(json.dumps({"seq": seq, "pose": POSE}))
            reply = json.loads(ws.receive_text())
            assert reply["seq"] == seq
        assert np.allclose(reply["tensions"], rest["tensions"], atol=1e-6)
        assert reply["status"] == "feasible"
        assert reply["action"] == "none"
        assert reply["compute_us"] > 0
        assert len(reply["motor_torques"]) == 8


def test_msgpack_subprotocol_and_errors_keep_the_stream(client: TestClient, auth: dict) -> None:
    with client.websocket_connect(URL, subprotocols=["cdpr.v1.msgpack"], headers=auth) as ws:
        assert ws.accepted_subprotocol == "cdpr.v1.msgpack"
        bad = [
            (b"\xc1garbage", None, "malformed"),
            (msgpack.packb({"seq": 2, "pose": [1, 2]}), 2, "invalid_input"),
            (msgpack.packb({"seq": 3, "pose": POSE, "method": "nope"}), 3, "invalid_input"),
            (msgpack.packb({"seq": 4, "pose": POSE, "nu": 1.5}), 4, "invalid_input"),
            (msgpack.packb({"seq": 5, "pose": [1e9, 0, 0, 0, 0, 0]}), 5, "invalid_input"),
            (msgpack.packb([1, 2, 3]), None, "invalid_input"),
        ]
        for frame, seq, code in bad:
            ws.send_bytes(frame)
            reply = msgpack.unpackb(ws.receive_bytes())
            assert reply["seq"] == seq, reply
            assert reply["error"]["code"] == code, reply
            ws.send_bytes(
                msgpack.packb(
                    {
                        "seq": 100,
                        "pose": POSE,
                        "method": "intermediate",
                        "nu": 0.3,
                        "external_wrench": [0, 30, 0, 0, 0, 0],
                    }
                )
            )
            ok = msgpack.unpackb(ws.receive_bytes())
            assert ok["seq"] == 100
            assert ok["feasible"] is True
        # infeasible state: a reply (not an error) asking for an emergency stop
        ws.send_bytes(
            msgpack.packb({"seq": 7, "pose": POSE, "external_wrench": [0, 5000, 0, 0, 0, 0]})
        )
        reply = msgpack.unpackb(ws.receive_bytes())
        assert reply["status"] == "infeasible"
        assert reply["action"] == "emergency_stop"


def test_query_encoding_and_dynamics(client: TestClient, auth: dict) -> None:
    with client.websocket_connect(URL + "?encoding=msgpack", headers=auth) as ws:
        ws.send_bytes(
            msgpack.packb(
                {
                    "seq": 1,
                    "pose": POSE,
                    "twist": [0.1, 0, 0, 0, 0, 0],
                    "acceleration": [0.2, 0, 0, 0, 0, 0],
                    "controller_force": [1, 0, 0, 0, 0, 0],
                }
            )
        )
        reply = msgpack.unpackb(ws.receive_bytes())
        assert reply["seq"] == 1, reply
        assert "tensions" in reply, reply


def _refusal(client: TestClient, url: str, **kw: object) -> WebSocketDisconnect:
    """A refused stream is accepted and closed at once: the close code and reason."""
    with client.websocket_connect(url, **kw) as ws, pytest.raises(WebSocketDisconnect) as exc:
        ws.receive_text()
    return exc.value


def test_stream_auth_and_unknown_robot(client: TestClient, auth: dict) -> None:
    assert _refusal(client, URL).code == 1008
    assert _refusal(client, URL, headers={"Authorization": "Bearer wrong"}).code == 1008
    token = auth["Authorization"].split()[1]
    with client.websocket_connect(URL + f"?token={token}") as ws:
        ws.send_text(json.dumps({"seq": 1, "pose": POSE}))
        assert json.loads(ws.receive_text())["seq"] == 1
    gone = _refusal(client, "/api/v1/robots/nope/stream", headers=auth)
    assert gone.code == 4404
    assert "nope" in gone.reason
    bad_nu = _refusal(client, URL + "?nu=1.5", headers=auth)
    assert bad_nu.code == 1008
    assert "nu" in bad_nu.reason
