"""The optional interference check per cycle: ``check_interference`` / ``interference_margin`` on
POST /robots/{id}/distribute and on the control stream (query parameters at open), through
the real app: the worst clearance and pair in each answer, status ``interference`` with no
applicable tensions below the margin, the stream's refusal at open above the check's budget,
bad values named (422 / 1008)."""

from __future__ import annotations

import copy
import json
from typing import Any

import msgpack
import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from solvers.interference.worst import CHECK_BUDGET_US, CHECK_FIXED_US, CHECK_PER_PAIR_US

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
API = "/api/v1/robots"
#: ROWC at home: its crossing lower cables' centre lines meet, clearance −(d_i + d_j)/2
HOME_CLEARANCE = -2 * np.sqrt(8.1e-7 / np.pi)
#: turned by 0.05 rad about z every pair is clear
TURNED = [*ROWC_POSE[:5], 0.05]
#: the four crossing pairs that meet at home (equal to rounding: any may be the worst)
CROSSING = {"cables[0]–cables[3]", "cables[1]–cables[2]", "cables[4]–cables[7]",
            "cables[5]–cables[6]"}  # fmt: skip


def _distribute(client: TestClient, **body: Any) -> dict[str, Any]:
    r = client.post(f"{API}/rowc/distribute", json=body)
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def test_rest_interfering_pose_stops_with_the_candidate(client: TestClient) -> None:
    plain = _distribute(client, pose=ROWC_POSE)
    assert plain["status"] == "feasible"
    assert plain["clearance"] is None
    assert plain["clearance_pair"] is None
    j = _distribute(client, pose=ROWC_POSE, check_interference=True)
    assert j["status"] == "interference"
    assert j["action"] == "emergency_stop"
    assert j["feasible"] is False
    assert j["tensions"] is None
    assert j["motor_torques"] is None
    np.testing.assert_allclose(j["diagnostic_tensions"], plain["tensions"], rtol=0, atol=1e-9)
    assert j["clearance"] == pytest.approx(HOME_CLEARANCE, abs=1e-12)
    assert j["clearance_pair"] in CROSSING
    assert j["details"]["distribution_status"] == "feasible"
    assert "below the margin" in j["message"]


def test_rest_clear_pose_keeps_its_tensions(client: TestClient) -> None:
    plain = _distribute(client, pose=TURNED)
    j = _distribute(client, pose=TURNED, check_interference=True, interference_margin=0.0005)
    assert j["status"] == "feasible"
    assert j["action"] == "none"
    assert j["tensions"] == plain["tensions"]
    assert j["clearance"] > 0.0005
    assert isinstance(j["clearance_pair"], str)
    # a margin above the worst clearance turns the same pose into an interference
    k = _distribute(client, pose=TURNED, check_interference=True, interference_margin=1.0)
    assert k["status"] == "interference"
    assert k["tensions"] is None
    assert k["clearance"] == pytest.approx(j["clearance"], abs=1e-12)


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"check_interference": "maybe"}, "check_interference"),
        ({"check_interference": True, "interference_margin": 11.0}, "interference_margin"),
        ({"check_interference": True, "interference_margin": "x"}, "interference_margin"),
    ],
)
def test_rest_bad_fields_name_them(client: TestClient, body: dict[str, Any], field: str) -> None:
    r = client.post(f"{API}/rowc/distribute", json={"pose": ROWC_POSE, **body})
    assert r.status_code == 422
    assert field in (r.json()["error"]["field"] or "")


def test_stream_json_and_msgpack_carry_the_check(client: TestClient) -> None:
    url = f"{API}/rowc/stream?check_interference=true"
    with client.websocket_connect(url, headers=dict(AUTH)) as ws:
        ws.send_text(json.dumps({"seq": 1, "pose": ROWC_POSE}))
        hit = json.loads(ws.receive_text())
        ws.send_text(json.dumps({"seq": 2, "pose": TURNED, "method": "barycenter"}))  # full path
        clear = json.loads(ws.receive_text())
    assert hit["seq"] == 1
    assert hit["status"] == "interference"
    assert hit["action"] == "emergency_stop"
    assert hit["tensions"] is None
    assert hit["motor_torques"] is None
    assert len(hit["diagnostic_tensions"]) == 8
    assert hit["clearance"] == pytest.approx(HOME_CLEARANCE, abs=1e-12)
    assert hit["clearance_pair"] in CROSSING
    assert clear["status"] == "feasible"
    assert clear["action"] == "none"
    assert len(clear["tensions"]) == 8
    assert clear["clearance"] > 0
    with client.websocket_connect(
        url + "&interference_margin=0.5", subprotocols=["cdpr.v1.msgpack"], headers=dict(AUTH)
    ) as ws:
        ws.send_bytes(msgpack.packb({"seq": 3, "pose": TURNED}))
        far = msgpack.unpackb(ws.receive_bytes(), raw=False)
    assert far["status"] == "interference"  # the same clear pose, a 0.5 m margin
    assert far["tensions"] is None
    assert far["clearance"] == pytest.approx(clear["clearance"], abs=1e-12)
    # without the check: no clearance fields' values
    with client.websocket_connect(f"{API}/rowc/stream", headers=dict(AUTH)) as ws:
        ws.send_text(json.dumps({"seq": 4, "pose": ROWC_POSE}))
        plain = json.loads(ws.receive_text())
    assert plain["status"] == "feasible"
    assert plain.get("clearance") is None


def _refusal(client: TestClient, url: str) -> WebSocketDisconnect:
    with (
        client.websocket_connect(url, headers=dict(AUTH)) as ws,
        pytest.raises(WebSocketDisconnect) as exc,
    ):
        ws.receive_text()
    return exc.value


def test_stream_refuses_the_check_above_its_budget(
    client: TestClient, rowc_definition: dict[str, Any]
) -> None:
    """A cell of many small spheres: the check's cost model is above the per-message budget,
    so the stream refuses it at open (1008, the reason) and opens without it."""
    n = 250
    pairs = 28 + 8 + 9 * n
    assert CHECK_FIXED_US + CHECK_PER_PAIR_US * pairs > CHECK_BUDGET_US
    d = copy.deepcopy(rowc_definition)
    d["name"] = "rowc-crowded"
    d["obstacles"] = [
        {"name": f"s{k}", "shape": "sphere", "centre": [0.1 * (k % 25), 3.0, 0.1 * (k // 25)],
         "radius": 0.01}
        for k in range(n)
    ]  # fmt: skip
    assert client.post(API, json={"definition": d}, headers=dict(AUTH)).status_code == 201
    got = _refusal(client, f"{API}/rowc-crowded/stream?check_interference=true")
    assert got.code == 1008
    assert got.reason.startswith("invalid check_interference:")
    assert f"{pairs} pairs" in got.reason
    assert "budget" in got.reason
    with client.websocket_connect(f"{API}/rowc-crowded/stream", headers=dict(AUTH)) as ws:
        ws.send_text(json.dumps({"seq": 1, "pose": ROWC_POSE}))
        assert json.loads(ws.receive_text())["seq"] == 1
    # REST has no per-cycle budget: the same check is answered
    r = client.post(
        f"{API}/rowc-crowded/distribute", json={"pose": TURNED, "check_interference": True}
    )
    assert r.status_code == 200
    assert r.json()["clearance"] is not None


@pytest.mark.parametrize(
    ("query", "name"),
    [
        ("check_interference=maybe", "check_interference"),
        ("check_interference=true&interference_margin=abc", "interference_margin"),
        ("check_interference=true&interference_margin=20", "interference_margin"),
    ],
)
def test_stream_bad_parameters_are_refused_naming_them(
    client: TestClient, query: str, name: str
) -> None:
    got = _refusal(client, f"{API}/rowc/stream?{query}")
    assert got.code == 1008
    assert got.reason.startswith(f"invalid {name}")
