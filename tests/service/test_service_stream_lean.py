"""Stream hot path (lean kernel path) == the validated distribute path, same replies."""

from __future__ import annotations

import msgpack
from fastapi.testclient import TestClient

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
URL = "/api/v1/robots/rowc/stream?method=intermediate&nu=0.5"
WE = [0, 30, 0, 0, 0, 0]


def _strip(r: dict) -> dict:
    """A reply without its timing and the once-per-stream ``geometric_model`` announcement."""
    return {k: v for k, v in r.items() if k not in ("compute_us", "geometric_model")}


def test_lean_and_full_paths_give_the_same_reply(client: TestClient, auth: dict) -> None:
    with client.websocket_connect(URL, subprotocols=["cdpr.v1.msgpack"], headers=auth) as ws:
        replies = []
        for extra in (
            {},
            {"twist": None, "model": None},  # lean path (nulls = absent)
            {"direction": [0, 1, 0, 0, 0, 0]},
            {"model": "I"},
        ):  # full path
            ws.send_bytes(
                msgpack.packb(
                    {
                        "seq": 1,
                        "pose": POSE,
                        "external_wrench": WE,
                        "controller_force": [1, 0, 0, 0, 0.5, 0],
                        **extra,
                    }
                )
            )
            replies.append(_strip(msgpack.unpackb(ws.receive_bytes())))
        assert all(r == replies[0] for r in replies), replies
        assert replies[0]["status"] == "feasible"
        for frame, field in (
            ({"seq": 2, "pose": POSE, "bogus": None}, "bogus"),
            ({"seq": 3, "pose": POSE[:3] + [0, 0, 7.0]}, "pose"),
            ({"seq": -1, "pose": POSE}, "seq"),
            ({"seq": 4, "pose": POSE, "external_wrench": [0] * 5}, "external_wrench"),
        ):
            ws.send_bytes(msgpack.packb(frame))
            err = msgpack.unpackb(ws.receive_bytes())
            assert "error" in err, (frame, err)
            assert err["error"]["code"] == "invalid_input", err
            assert (err["error"]["field"] or "").startswith(field), err


def test_json_frames_decode_as_the_standard_library_does() -> None:
    """orjson on the hot path, json.loads where their semantics differ (big ints, NaN)."""
    import json

    from hypothesis import given
    from hypothesis import strategies as st

    from service.stream.endpoint import _json_loads

    for text in (
        '{"seq": 99999999999999999999, "pose": [0,0,0,0,0,0]}',
        '{"seq": 1, "pose": [NaN, 0, 0, 0, 0, 0]}',
        '{"seq": 1e3}',
        "[1, 2]",
    ):
        got, want = _json_loads(text), json.loads(text)
        assert repr(got) == repr(want), text  # same types (int vs float), NaN where json has it

    values = st.recursive(
        st.none()
        | st.booleans()
        | st.integers(-(2**63), 2**63 - 1)
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(),
        lambda kids: st.lists(kids) | st.dictionaries(st.text(), kids),
        max_leaves=20,
    )

    @given(values)
    def same(v: object) -> None:
        text = json.dumps(v)
        assert _json_loads(text) == json.loads(text)
        assert _json_loads(text.encode()) == json.loads(text)

    same()


def test_json_stream_errors_name_the_field_for_big_seq_and_nan(
    client: TestClient, auth: dict
) -> None:
    with client.websocket_connect(URL, headers=auth) as ws:
        ws.send_text('{"seq": 99999999999999999999, "pose": [1.5, 0.35, 0.59, 0, 0, 0]}')
        err = ws.receive_json()
        assert err["error"]["field"] == "seq", err
        ws.send_text('{"seq": 5, "pose": [NaN, 0.35, 0.59, 0, 0, 0]}')
        err = ws.receive_json()
        assert err["seq"] == 5, err
        assert err["error"]["field"].startswith("pose"), err
        ws.send_text('{"seq": 6, "pose": [1.5, 0.35, 0.59, 0, 0, 0]}')
        assert ws.receive_json()["seq"] == 6  # the stream goes on


def test_the_first_reply_names_the_robots_own_geometric_model(
    client: TestClient, auth: dict
) -> None:
    """Opened without ?model=, a stream computes with the robot's own model (ROMP: II, its
    definition has swivel pulleys; ROWC: I) and says so once, on its first reply; the tensions
    are those of a REST call that names that model."""
    import numpy as np

    for robot, own in (("romp", "II"), ("rowc", "I")):
        url = f"/api/v1/robots/{robot}/stream"
        pose = client.get(f"/api/v1/robots/{robot}").json()["home_pose"]
        with client.websocket_connect(url, subprotocols=["cdpr.v1.msgpack"], headers=auth) as ws:
            replies = []
            for seq in (1, 2):
                ws.send_bytes(msgpack.packb({"seq": seq, "pose": pose}))
                replies.append(msgpack.unpackb(ws.receive_bytes()))
        assert replies[0]["geometric_model"] == own
        assert "geometric_model" not in replies[1]
        rest = client.post(
            f"/api/v1/robots/{robot}/distribute", json={"pose": pose, "model": own}
        ).json()
        other = client.post(f"/api/v1/robots/{robot}/distribute", json={"pose": pose}).json()
        assert other["geometric_model"] == own
        assert np.allclose(replies[1]["tensions"], rest["tensions"], atol=1e-6)
        assert np.allclose(other["tensions"], rest["tensions"], atol=1e-9)
