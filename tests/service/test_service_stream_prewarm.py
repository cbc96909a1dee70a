"""The stream's pre-warming and the stream loop's selector (service/stream/endpoint.py
rehearsals, service/stream/flow.py Cadence, service/realtime.py StreamSelector): behaviour only,
no timing asserts. A rehearsal never changes a reply or the session's state; the selector
answers ready sockets, with and without a spin, and runs asyncio timers; the plane answers the
same with both options on."""

from __future__ import annotations

import asyncio
import selectors
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgpack
import pytest
from fastapi.testclient import TestClient
from pydantic import ValidationError

from service.realtime import StreamSelector, stream_loop_factory
from service.settings import Settings, SettingsInvalid, load_settings
from service.stream.endpoint import StreamSession
from service.stream.flow import Cadence, WarmMarks
from tests.service.conftest import make_settings

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
WE = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
epoll_only = pytest.mark.skipif(not hasattr(selectors, "EpollSelector"), reason="epoll (Linux)")


def _strip(reply: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in reply.items() if k != "compute_us"}


def _frames() -> list[bytes]:
    """Plain messages along a line, one far outside the workspace (infeasible), a malformed
    one, one that takes the full path (a direction) and plain ones again."""
    msgs: list[Any] = [
        {"seq": i + 1, "pose": [1.5 + 1e-3 * i, *POSE[1:]], "external_wrench": WE} for i in range(6)
    ]
    msgs.append({"seq": 7, "pose": [9.0, 0.35, 0.59, 0, 0, 0], "external_wrench": WE})
    msgs.append({"seq": 8, "pose": POSE[:5]})
    msgs.append({"seq": 9, "pose": POSE, "direction": [0, 1, 0, 0, 0, 0]})
    msgs += [
        {"seq": 10 + i, "pose": [1.52 - 1e-3 * i, *POSE[1:]], "external_wrench": WE}
        for i in range(4)
    ]
    return [msgpack.packb(m) for m in msgs]


def test_a_rehearsal_changes_no_reply_and_no_state(client: TestClient) -> None:
    state = client.app.state.cdpr  # type: ignore[attr-defined]
    plain = StreamSession(state, "rowc", "msgpack", "intermediate", 0.5, None)
    warmed = StreamSession(state, "rowc", "msgpack", "intermediate", 0.5, None)
    assert not warmed.rehearse()  # nothing to rehearse before the first message
    done = []
    for frame in _frames():
        want = msgpack.unpackb(plain.handle(frame))
        got = msgpack.unpackb(warmed.handle(frame))
        assert _strip(got) == _strip(want), (got, want)
        previous = warmed.context.previous
        done.append(warmed.rehearse())
        done.append(warmed.rehearse())
        assert warmed.context.previous is previous
    assert warmed.messages == plain.messages == len(_frames())
    assert warmed.rehearsals == sum(done) > 0
    # lean messages are rehearsed; the malformed one and the full-path one are not
    assert done[2 * 7 : 2 * 9] == [False] * 4
    assert done[0]
    assert done[-1]


def test_cadence_learns_the_period_and_when_to_rehearse() -> None:
    c = Cadence(lead_s=3e-4)
    assert c.rehearsal_at(0.0) is None
    for k in range(50):
        c.arrived(k * 2e-3)
    assert c.period == pytest.approx(2e-3)
    last = 49 * 2e-3
    assert c.rehearsal_at(last + 1e-4) == pytest.approx(last + 2e-3 - 3e-4)
    assert c.rehearsal_at(last + 1.9e-3) is None  # that moment has passed
    c.arrived(last + 1.0)  # an idle stream: no period, no rehearsal
    assert c.period is None
    assert c.rehearsal_at(last + 1.0) is None
    assert Cadence(lead_s=5e-3).rehearsal_at(0.0) is None


def test_warm_marks_skip_a_rehearsal_after_a_recent_solve_of_the_same_key() -> None:
    m = WarmMarks()
    key, other = ("rowc", "intermediate"), ("romp", "intermediate")
    assert m.due(key, 10.0, 3e-4)  # nothing ran yet
    m.ran(key, 10.0)
    assert not m.due(key, 10.0 + 1e-4, 3e-4)  # another stream solved it 100 µs ago
    assert m.due(other, 10.0 + 1e-4, 3e-4)  # another robot: its own data, rehearsed
    assert m.due(key, 10.0 + 4e-4, 3e-4)  # the window has passed
    assert not m.due(key, 10.0 + 2e-4, 0.5)
    assert m.skipped == 2
    assert m.due(key, 10.0 + 1e-4, 0.0)  # a zero window never skips


@epoll_only
@pytest.mark.parametrize("spin_s", [0.0, 2e-3])
def test_the_selector_answers_a_ready_socket_and_times_out(spin_s: float) -> None:
    a, b = socket.socketpair()
    sel = StreamSelector(spin_s)
    try:
        sel.register(a, selectors.EVENT_READ, "a")
        assert sel.select(0) == []
        assert sel.select(1e-4) == []  # a sub-millisecond wait that ends with nothing ready
        b.send(b"x")
        ready = sel.select(1.0)
        assert [key.data for key, _ in ready] == ["a"]
        assert sel.spins == (1 if spin_s else 0)  # found while spinning
        a.recv(1)
        assert sel.select(2e-4) == []
    finally:
        sel.close()
        a.close()
        b.close()


@epoll_only
def test_the_selector_stops_spinning_once_the_window_budget_is_spent() -> None:
    """With nothing ready, each wait spins its allowance until the window's budget (share ×
    window) is used; the next waits block at once (counted), and a new window restores it."""
    a, b = socket.socketpair()
    window = 3600.0  # one window for the whole test: no rollover unless forced
    sel = StreamSelector(spin_s=2e-3, spin_share=5e-3 / window, window_s=window)
    try:
        sel.register(a, selectors.EVENT_READ, "a")
        for _ in range(10):  # each wait spins ≥ 1 ms of the 5 ms budget: spent within 6
            assert sel.select(1e-3) == []
            if sel.spin_skips:
                break
        assert sel.spin_skips == 1
        spent = sel.spun_s
        assert spent >= sel.spin_budget_s
        for _ in range(3):  # the budget is spent: these block at once, spinning nothing
            assert sel.select(1e-3) == []
        assert (sel.spin_skips, sel.spun_s) == (4, spent)
        skips = sel.spin_skips
        sel._window_end = 0.0  # the window ends: the budget is back
        b.send(b"x")
        assert [key.data for key, _ in sel.select(1.0)] == ["a"]
        assert (sel.spins, sel.spin_skips) == (1, skips)  # found while spinning again
    finally:
        sel.close()
        a.close()
        b.close()


@epoll_only
def test_a_selector_without_spin_never_counts_a_skip() -> None:
    sel = StreamSelector(0.0, spin_share=0.0)
    try:
        assert sel.select(1e-4) == []
        assert (sel.spins, sel.spin_skips, sel.spun_s) == (0, 0, 0.0)
    finally:
        sel.close()


@epoll_only
@pytest.mark.parametrize("spin_us", [None, 200.0])
def test_a_loop_on_the_selector_runs_timers_and_readers(spin_us: float | None) -> None:
    async def main() -> list[str]:
        loop = asyncio.get_running_loop()
        got: list[str] = []
        done = loop.create_future()
        loop.call_later(3e-4, got.append, "timer")
        a, b = socket.socketpair()
        a.setblocking(False)
        loop.add_reader(a, lambda: (got.append(a.recv(5).decode()), done.set_result(None)))
        loop.call_later(1e-3, b.send, b"frame")
        await asyncio.wait_for(done, 10)
        loop.remove_reader(a)
        a.close()
        b.close()
        return got

    with asyncio.Runner(loop_factory=stream_loop_factory(spin_us)) as runner:
        assert runner.run(main()) == ["timer", "frame"]


def test_the_prewarm_and_busy_poll_settings_parse_and_name_the_field(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    s = Settings(stream_prewarm_us=300, stream_busy_poll_us=150.5, stream_busy_poll_share=0.2)
    assert (s.stream_prewarm_us, s.stream_busy_poll_us) == (300.0, 150.5)
    assert (s.stream_busy_poll_share, Settings().stream_busy_poll_share) == (0.2, 0.5)
    for share in (0, 0.95):  # above 0.9 the spin alone would reach the kernel's RT budget
        with pytest.raises(ValidationError) as info:
            Settings(stream_busy_poll_share=share)
        assert info.value.errors()[0]["loc"] == ("stream_busy_poll_share",)
    assert Settings().stream_prewarm_us is None
    assert Settings().stream_busy_poll_us is None
    for name in ("stream_prewarm_us", "stream_busy_poll_us"):
        with pytest.raises(ValidationError) as info:
            Settings(**{name: 0})
        assert info.value.errors()[0]["loc"] == (name,)
    monkeypatch.setenv("CDPR_STREAM_BUSY_POLL_US", "soon")
    with pytest.raises(SettingsInvalid, match="CDPR_STREAM_BUSY_POLL_US"):
        load_settings()


@pytest.fixture(scope="module")
def prewarm_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    from service.app import create_app

    app = create_app(make_settings(tmp_path_factory.mktemp("prewarm"), stream_prewarm_us=500))
    with TestClient(app) as c:
        yield c


def test_a_paced_stream_with_prewarm_is_rehearsed_and_answers_the_same(
    prewarm_client: TestClient,
    client: TestClient,
    auth: dict[str, str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls: list[bool] = []
    original = StreamSession.rehearse

    def counted(self: StreamSession) -> bool:
        calls.append(original(self))
        return calls[-1]

    monkeypatch.setattr(StreamSession, "rehearse", counted)
    url = "/api/v1/robots/rowc/stream?method=intermediate&nu=0.5"
    replies: dict[str, list[dict[str, Any]]] = {}
    for name, c in (("prewarm", prewarm_client), ("plain", client)):
        with c.websocket_connect(url, subprotocols=["cdpr.v1.msgpack"], headers=auth) as ws:
            out = []
            for frame in _frames() * 3:
                time.sleep(2e-3)  # a paced client: the reader learns the period
                ws.send_bytes(frame)
                out.append(_strip(msgpack.unpackb(ws.receive_bytes())))
            replies[name] = out
    assert replies["prewarm"][1:] == replies["plain"][1:]
    assert any(calls)  # rehearsals ran (on the prewarm app only)


def test_a_stream_skips_its_rehearsal_when_the_loop_is_warm(
    prewarm_client: TestClient, auth: dict[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every answer marks its (robot, method) on the loop's marks; a rehearsal the marks call
    warm does not run, and the replies are those of a plain stream."""
    from service.stream import endpoint

    rehearsed: list[bool] = []
    asked: list[tuple[Any, float]] = []
    original = StreamSession.rehearse

    def counted(self: StreamSession) -> bool:
        rehearsed.append(original(self))
        return rehearsed[-1]

    def never(self: WarmMarks, key: Any, now: float, window: float) -> bool:
        asked.append((key, window))
        self.skipped += 1
        return False

    monkeypatch.setattr(StreamSession, "rehearse", counted)
    monkeypatch.setattr(WarmMarks, "due", never)
    before = dict(endpoint.WARM._at)
    url = "/api/v1/robots/rowc/stream?method=intermediate&nu=0.5"
    with prewarm_client.websocket_connect(
        url, subprotocols=["cdpr.v1.msgpack"], headers=auth
    ) as ws:
        for frame in _frames() * 3:
            time.sleep(2e-3)
            ws.send_bytes(frame)
            assert "seq" in msgpack.unpackb(ws.receive_bytes())
    assert endpoint.WARM._at[("rowc", "intermediate")] != before.get(("rowc", "intermediate"))
    assert rehearsed == []  # every rehearsal found the loop warm
    assert asked  # and the timer asked the marks each time, with the lead as the window
    assert {a for a, _ in asked} == {("rowc", "intermediate")}
    assert [w for _, w in asked] == pytest.approx([5e-4] * len(asked))


@pytest.fixture(scope="module")
def tuned_plane(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    from cdpr_devtools import LiveServer

    db: Path = tmp_path_factory.mktemp("tuned-plane") / "plane.sqlite3"
    env = {
        "CDPR_STREAM_PORT": "0",
        "CDPR_STREAM_PREWARM_US": "400",
        "CDPR_STREAM_BUSY_POLL_US": "300",
    }
    with LiveServer(db, token="plane-token", env=env) as srv:
        yield srv


def test_the_plane_with_busy_poll_and_prewarm_answers_like_rest(tuned_plane: Any) -> None:
    """The plane's loop spins and rehearses; every reply is the REST answer of its message."""
    import numpy as np

    from cdpr_client import Client

    with Client(tuned_plane.url, token=tuned_plane.token) as c:
        assert c.stream_port() is not None
        with c.stream("rowc", encoding="msgpack", method="intermediate", nu=0.5, deadline=5.0) as s:
            for i in range(60):
                time.sleep(2e-3)
                pose = [1.5 + 1e-3 * (i % 20), *POSE[1:]]
                reply = s.step({"seq": i + 1, "pose": pose, "external_wrench": WE})
                assert reply.seq == i + 1
                assert reply.feasible
                if i % 15 == 0:
                    rest = c.distribute(
                        "rowc", pose=pose, method="intermediate", nu=0.5, external_wrench=WE
                    )
                    assert np.allclose(reply.tensions, rest.tensions, rtol=1e-12, atol=1e-9)
