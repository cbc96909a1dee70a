"""The stream's transport side: the benchmark echo, the active model followed
without a query per message, the lock-free cycle metrics, and the REST answer helpers."""

from __future__ import annotations

from pathlib import Path

import msgpack
import numpy as np
import pytest
from fastapi.testclient import TestClient
from prometheus_client import CollectorRegistry, Histogram, generate_latest
from starlette.websockets import WebSocketDisconnect

from service.app import create_app
from tests.service.conftest import ROWC_POSE, TOKEN, make_settings
from tests.testlib import wait_until

AUTH = {"Authorization": f"Bearer {TOKEN}"}
ECHO = "/api/v1/robots/rowc/stream-echo"


def test_echo_route_exists_only_when_enabled(client: TestClient, tmp_path: Path) -> None:
    """Off by default (the fixture's app): no route, the handshake is refused."""
    with pytest.raises(WebSocketDisconnect), client.websocket_connect(ECHO, headers=AUTH) as ws:
        ws.receive_bytes()
    app = create_app(make_settings(tmp_path, stream_echo=True))
    with TestClient(app) as c:
        # a copy: the test client adds the subprotocol header to the dict it is given
        with c.websocket_connect(ECHO, headers=dict(AUTH), subprotocols=["cdpr.v1.msgpack"]) as ws:
            frame = msgpack.packb({"seq": 1, "pose": ROWC_POSE})
            ws.send_bytes(frame)
            assert ws.receive_bytes() == frame
            ws.send_text('{"seq": 2}')
            assert ws.receive_text() == '{"seq": 2}'
        # the stream's open checks: no token, no echo
        with c.websocket_connect(ECHO) as ws, pytest.raises(WebSocketDisconnect) as refused:
            ws.receive_bytes()
        assert refused.value.code == 1008


def test_stream_follows_a_model_changed_by_another_process(tmp_path: Path) -> None:
    """A payload set through another connection to the database (the HTTP app under the stream
    plane, the CLI) reaches a running stream through the background re-read: a later reply
    says ``model_changed`` once and names the new payload version."""
    from models.payload import payload
    from service.db import Database
    from service.model_state import ModelState
    from service.registry import Registry

    settings = make_settings(tmp_path)
    with (
        TestClient(create_app(settings)) as c,
        c.websocket_connect("/api/v1/robots/rowc/stream", headers=AUTH) as ws,
    ):
        seq = 0

        def step() -> dict:
            nonlocal seq
            seq += 1
            ws.send_json({"seq": seq, "pose": ROWC_POSE})
            reply: dict = ws.receive_json()
            assert reply["seq"] == seq, reply
            return reply

        before = step()
        assert before["model"].endswith("+p0"), before
        other_db = Database(settings.db_path)
        try:
            other = ModelState(other_db, Registry(other_db))
            other.set_payload("rowc", payload(5.0), {"source": "test"})
        finally:
            other_db.close()
        changed = wait_until(
            lambda: (r := step()).get("model_changed") and r, "the stream follows the new payload"
        )
        assert changed["model"].endswith("+p1"), changed
        assert not step().get("model_changed"), "announced once"
        assert c.app.state.cdpr.models.watch.watched == ["rowc"]
    assert not np.allclose(changed["tensions"], before["tensions"])


def test_cycle_series_match_a_prometheus_histogram() -> None:
    """The lock-free series (service/stream/metrics.py) expose the same buckets, count and sum
    as prometheus_client's Histogram fed the same values (bounds are inclusive: ``le``)."""
    from service.metrics import CYCLE_BUCKETS
    from service.stream.metrics import StreamCycleCollector

    values = [1e-5, 2e-5, 2.1e-5, 1e-4, 3e-3, 0.02, 5e-4, 0.0]
    ours = CollectorRegistry()
    collector = StreamCycleCollector(CYCLE_BUCKETS)
    ours.register(collector)
    series = collector.series("rowc", "json", deadline_s=2e-3)
    theirs = CollectorRegistry()
    hist = Histogram(
        "cdpr_stream_cycle_seconds",
        "server compute time per stream message",
        ["robot", "encoding"],
        registry=theirs,
        buckets=CYCLE_BUCKETS,
    )
    for v in values:
        series.record(v)
        hist.labels("rowc", "json").observe(v)

    def samples(reg: CollectorRegistry) -> list[str]:
        return [
            line
            for line in generate_latest(reg).decode().splitlines()
            if line.startswith("cdpr_stream_cycle_seconds_") and "_created" not in line
        ]

    assert samples(ours) == samples(theirs)
    text = generate_latest(ours).decode()
    assert 'cdpr_stream_messages_total{encoding="json",robot="rowc"} 8.0' in text
    assert 'cdpr_stream_deadline_misses_total{robot="rowc"} 2.0' in text  # 3 ms and 20 ms


@pytest.mark.parametrize(
    "arr",
    [
        np.float64(2.5),
        np.array(1.5),
        np.array([0.25, -3.0]),
        np.arange(6.0).reshape(3, 2),
        np.ones((2, 2, 2)),
        np.array([1e308, 1e308]),
        np.array([np.nan, 1.0]),
        np.array([[np.inf, 0.0], [1.0, -np.inf]]),
    ],
)
def test_jsonable_float_arrays(arr: np.ndarray) -> None:
    """Finite arrays become their ``tolist()`` (also when their sum overflows); NaN and
    infinities become None at their place."""
    from service.convert import jsonable

    a = np.asarray(arr, dtype=float)
    want = np.where(np.isfinite(a), a, np.nan).tolist()

    def nulls(x: object) -> object:
        if isinstance(x, list):
            return [nulls(v) for v in x]
        return None if x != x else x  # NaN -> None

    assert jsonable(arr) == nulls(want)


@pytest.mark.parametrize(
    ("tensions", "torques"),
    [
        ([50.0] * 8, [0.4] * 8),
        ([np.nan] + [50.0] * 7, [0.4] * 8),
        ([50.0] * 8, [np.inf] + [0.4] * 7),
        ([np.inf] + [50.0] * 7, [-np.inf] + [0.4] * 7),  # totals that cancel into NaN
        ([1e308] * 8, [1e308] * 8),  # finite, but the total overflows
        ([50.0] * 7, [0.4] * 8),  # a vector of the wrong length
    ],
)
def test_stream_reply_never_carries_non_finite_tensions(
    client: TestClient, tensions: list, torques: list
) -> None:
    """The reply rule (service/convert.py ``safe_tensions``, ``reply_tensions``) behind the
    one-check fast path: a finite vector of length m passes unchanged, any other makes the
    answer ``solver_error`` + ``emergency_stop`` with no tensions at all (null)."""
    from service.stream.endpoint import StreamSession

    session = StreamSession(client.app.state.cdpr, "rowc", "json", "barycenter", 0.0, "I")
    reply = session._reply(1, list(tensions), list(torques), "feasible", True, "none", 0.0)

    def finite(v: list) -> bool:
        return len(v) == 8 and bool(np.isfinite(v).all())

    ok = finite(tensions) and finite(torques)
    assert reply["tensions"] == (tensions if ok else None)
    assert reply["motor_torques"] == (torques if ok else None)
    assert reply["diagnostic_tensions"] is None
    want = ("feasible", True, "none") if ok else ("solver_error", False, "emergency_stop")
    assert (reply["status"], reply["feasible"], reply["action"]) == want
