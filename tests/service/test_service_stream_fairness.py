"""One client never slows another: the stream's per-connection limits (service/stream/flow.py).

Against a real uvicorn: while one client pipelines 10,000 frames and another sends frames and
never reads a reply, a well-behaved controller gets every reply, in order; the pipelining client
gets all of its replies, in order; the client that never reads is closed with 4408 after holding
exactly the in-flight limit of unread replies (bounded in server memory). Plus the exact
accounting of the replies a transport holds. Tests check function; timeouts are hang detectors.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import connect

from api_schemas.stream import CLOSE_SLOW_READER
from cdpr_devtools import LiveServer, RawStream
from service.stream.flow import Outbox
from tests.service.conftest import ROWC_POSE

N = 16  # the in-flight limit of the server under test
PIPELINE = 10_000


class _Buffer:
    """A transport's write buffer, drained by hand."""

    def __init__(self) -> None:
        self.size = 0

    def get_write_buffer_size(self) -> int:
        return self.size

    def abort(self) -> None:
        self.size = 0


def test_the_outbox_counts_exactly_the_replies_still_buffered() -> None:
    """The write buffer is a FIFO: a reply leaves it only after every older one has."""
    buf = _Buffer()
    box = Outbox(buf)
    before = buf.size
    assert box.wrote(before) == 0  # sent at once: nothing held
    for size in (100, 100, 50):
        before = buf.size
        buf.size += size
        box.wrote(before)
    assert box.held == 3
    buf.size = 160  # 90 bytes left: the first reply partly
    assert box.settle() == 3
    buf.size = 150  # the first reply wholly
    assert box.settle() == 2
    buf.size = 10  # the second, and most of the third
    assert box.settle() == 1
    buf.size = 0
    assert box.settle() == 0
    assert box.peak == 3


def _frame(seq: int) -> str:
    return json.dumps({"seq": seq, "pose": ROWC_POSE})


PATH = "/api/v1/robots/rowc/stream"


def _silent(port: int, stop: threading.Event) -> RawStream:
    """A stream client that sends frames and never reads."""
    raw = RawStream("127.0.0.1", port, PATH, receive_buffer=4096)  # fills fast: never read
    batch = [_frame(k).encode() for k in range(50)]

    def blast() -> None:
        while not stop.is_set():
            try:
                raw.send(batch)
            except OSError:  # the server closed (aborted) the connection
                return

    threading.Thread(target=blast, daemon=True).start()
    return raw


def _audit_close(url: str, code: int) -> dict[str, Any] | None:
    entries = httpx.get(
        url + "/api/v1/audit", params={"action": "stream.close", "limit": 50}, timeout=30
    ).json()["entries"]
    for e in entries:
        if e["status"] == code:
            return dict(e)
    return None


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_a_flood_and_a_silent_client_never_hold_up_a_controller(tmp_path: Path) -> None:
    # the default slow-reader timeout (10 s): a reader starved of CPU for seconds on a loaded
    # host is still a reader
    env = {"CDPR_STREAM_MAX_IN_FLIGHT": str(N)}
    with LiveServer(tmp_path / "cdpr.sqlite3", env=env) as srv:
        ws_url = f"ws://127.0.0.1:{srv.port}/api/v1/robots/rowc/stream"
        stop = threading.Event()
        silent = _silent(srv.port, stop)
        flood_seqs: list[int] = []
        flood_error: list[BaseException] = []

        def flood() -> None:
            """Pipeline 10,000 frames from one thread, read the replies in this one (a plain
            socket: the two directions share no lock)."""
            try:
                raw = RawStream("127.0.0.1", srv.port, PATH, timeout=120)
                frames = [_frame(i).encode() for i in range(PIPELINE)]

                def send_all() -> None:
                    for k in range(0, PIPELINE, 100):
                        raw.send(frames[k : k + 100])

                sender = threading.Thread(target=send_all)
                sender.start()
                for _ in range(PIPELINE):
                    flood_seqs.append(json.loads(raw.recv())["seq"])
                sender.join()
                raw.close()
            except BaseException as exc:  # reported by the main thread
                flood_error.append(exc)

        flooder = threading.Thread(target=flood)
        flooder.start()
        mine: list[int] = []
        with connect(ws_url, compression=None) as ws:
            for seq in range(300):  # one frame per cycle, each reply read
                ws.send(_frame(seq))
                reply = json.loads(ws.recv(timeout=60))
                assert reply["tensions"], reply
                mine.append(reply["seq"])
        flooder.join(timeout=300)
        assert not flooder.is_alive(), "the pipelining client hangs"
        assert not flood_error, (
            flood_error,
            httpx.get(
                srv.url + "/api/v1/audit", params={"action": "stream.close"}, timeout=30
            ).json(),
        )
        assert mine == list(range(300))  # every reply, in order
        assert flood_seqs == list(range(PIPELINE))

        deadline = time.monotonic() + 120.0  # a hang detector, not a duration
        closed = _audit_close(srv.url, CLOSE_SLOW_READER)
        while closed is None and time.monotonic() < deadline:
            time.sleep(0.2)
            closed = _audit_close(srv.url, CLOSE_SLOW_READER)
        stop.set()
        silent.sock.close()
        assert closed is not None, "the client that never reads was not closed"
        assert closed["detail"]["reason"] == "slow reader"
        assert closed["detail"]["held_peak"] == N  # never more unread replies than the limit
        # the controller's and the flood's streams ended normally
        normal = httpx.get(
            srv.url + "/api/v1/audit", timeout=30, params={"action": "stream.close", "limit": 50}
        ).json()["entries"]
        assert sorted(e["detail"]["messages"] for e in normal if e["status"] == 1000) == [
            300,
            PIPELINE,
        ]
