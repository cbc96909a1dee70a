"""Stream hot path (lean kernel path) == the validated distribute path, same replies."""

from __future__ import annotations

import msgpack
from fastapi.testclient import TestClient

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
URL = "/api/v1/robots/rowc/stream?method=intermediate&nu=0.5"
WE = [0, 30, 0, 0, 0, 0]


def _strip(r: dict) -> dict:
    return {k: v for k, v in r.items() if k != "compute_us"}


def test_lean_and_full_paths_give_the_same_reply(client: TestClient, auth: dict) -> None:
    with client.websocket_connect(URL, subprotocols=["cdpr.v1.msgpack"], headers=auth) as ws:
        replies = []
        for extra in ({}, {"twist": None, "model": None},  # lean path (nulls = absent)
                      {"direction": [0, 1, 0, 0, 0, 0]}, {"model": "I"}):  # full path
            ws.send_bytes(msgpack.packb({"seq": 1, "pose": POSE, "external_wrench": WE,
                                         "controller_force": [1, 0, 0, 0, 0.5, 0], **extra}))
            replies.append(_strip(msgpack.unpackb(ws.receive_bytes())))
        assert all(r == replies[0] for r in replies), replies
        assert replies[0]["status"] == "feasible"
        for frame, field in (({"seq": 2, "pose": POSE, "bogus": None}, "bogus"),
                             ({"seq": 3, "pose": POSE[:3] + [0, 0, 7.0]}, "pose"),
                             ({"seq": -1, "pose": POSE}, "seq"),
                             ({"seq": 4, "pose": POSE, "external_wrench": [0] * 5},
                              "external_wrench")):
            ws.send_bytes(msgpack.packb(frame))
            err = msgpack.unpackb(ws.receive_bytes())
            assert "error" in err, (frame, err)
            assert err["error"]["code"] == "invalid_input", err
            assert (err["error"]["field"] or "").startswith(field), err
