"""Property test of the control stream's contract, in-process.

Property: for any frame a controller may send (valid, out of range, degenerate poses, every
method, wrong types, garbage), the stream answers exactly one reply carrying the message's
``seq`` (when it had a valid one) and a ``status``; a reply whose ``action`` is not
``emergency_stop`` is feasible with finite tensions within the robot's bounds; the stream stays
open throughout. Bounded (``CDPR_FUZZ_EXAMPLES`` frames per robot, default 150)."""

from __future__ import annotations

import json
import math
import os
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.service.conftest import ROWC_POSE

EXAMPLES = int(os.environ.get("CDPR_FUZZ_EXAMPLES", "150"))
METHODS = [
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_grid",
    "sotda_corners",
    "intermediate",
    "nope",
]
BOUNDS = {"rowc": (10.0, 150.0)}  # else: the definition's tension_limits

_num = st.one_of(
    st.floats(-2.0, 3.0),
    st.floats(allow_nan=False, allow_infinity=False),
    st.integers(-(10**20), 10**20),
    st.sampled_from([0.0, 1e-12, -1e-9, 1e4, 1e7]),
)
_vec6 = st.lists(_num, min_size=5, max_size=7)
_near = st.lists(st.floats(-1e-6, 1e-6), min_size=6, max_size=6)


def _message(exit_pose: list[float]) -> st.SearchStrategy[dict[str, Any]]:
    pose = st.one_of(
        _vec6,
        _near.map(lambda d: [p + x for p, x in zip(exit_pose, d, strict=True)]),
        _near.map(lambda d: [p + x for p, x in zip(ROWC_POSE, d, strict=True)]),
    )
    return st.fixed_dictionaries(
        {
            "seq": st.one_of(st.integers(0, 2**63 - 1), st.integers(-5, -1), st.text(max_size=3)),
            "pose": pose,
        },
        optional={
            "method": st.sampled_from(METHODS),
            "nu": st.floats(-0.5, 1.5),
            "external_wrench": _vec6,
            "controller_force": _vec6,
            "twist": _vec6,
            "direction": _vec6,
            "model": st.sampled_from(["I", "II", "X"]),
            "extra": st.just(1),
        },
    )


@pytest.mark.parametrize("robot_id", ["rowc", "romp"])
def test_every_frame_gets_one_reply_that_keeps_the_contract(
    client: TestClient, auth: dict[str, str], robot_id: str
) -> None:
    definition = client.get(f"/api/v1/robots/{robot_id}").json()["definition"]
    limits = definition.get("tension_limits") or {}
    t_min, t_max = BOUNDS.get(robot_id) or (limits.get("min", 0.0), limits.get("max", 1e9))
    a, b = definition["cables"][0]["exit_point"], definition["cables"][0]["anchor_point"]
    exit_pose = [a[0] - b[0], a[1] - b[1], a[2] - b[2], 0.0, 0.0, 0.0]
    with client.websocket_connect(f"/api/v1/robots/{robot_id}/stream", headers=auth) as ws:

        @given(msg=_message(exit_pose))
        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def run(msg: dict[str, Any]) -> None:
            ws.send_text(json.dumps(msg))
            reply = json.loads(ws.receive_text())
            seq = msg["seq"]
            if isinstance(seq, int) and seq >= 0 and "error" not in reply:
                assert reply["seq"] == seq
            assert isinstance(reply["status"], str)
            if reply["action"] != "emergency_stop":
                assert "error" not in reply
                assert reply["feasible"] is True, reply
                t = reply["tensions"]
                assert all(math.isfinite(x) for x in t)
                tol = 1e-6 * max(1.0, t_max)
                assert min(t) >= t_min - tol, reply
                assert max(t) <= t_max + tol, reply

        run()
        ws.send_text(
            json.dumps(
                {"seq": 1, "pose": definition.get("reference_poses", {}).get("home", ROWC_POSE)}
            )
        )
        assert json.loads(ws.receive_text())["seq"] == 1  # still open
