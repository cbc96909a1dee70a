"""Fairness between clients: does one client's flood slow another's stream or REST calls?

    .venv/bin/python bench/bench_fairness.py               # 8 s per phase, ~1.5 minutes
    .venv/bin/python bench/bench_fairness.py --seconds 5

A real uvicorn on 127.0.0.1 (started here, with the stream plane ``CDPR_STREAM_PORT=0``), and
for each stream endpoint — the main process (HTTP port) and the stream plane — three phases of
``--seconds`` each, in the same run:

* **quiet**: a controller stream at 500 Hz (JSON, one frame per cycle, reads each reply) and a
  REST client (``POST /distribute`` at 50 Hz, on the HTTP port);
* **flood elsewhere**: the same two clients while the flood (below) runs against a second
  server on the same host: what the flood's CPU costs the host alone (the reference that
  separates the server's isolation from the host's contention on a small or shared machine);
* **flood here**: the same two clients while, on the same endpoint, one client pipelines 10,000
  frames at a time as fast as it can (and reads the replies), over and over, and another sends
  frames and never reads a reply (the slow reader, closed by the server with 4408; the
  server's slow-reader timeout is set to half a phase here).

Every client runs in its own process (no shared GIL with the measurement). Printed: the
controller's round-trip p50 / p99 and the REST latency p50 / p99 of each phase, and the ratios
of "flood here" to "quiet" and to "flood elsewhere" (target: p99 ≤ 1.5 ×), with the flood's
frames answered per second, and the slow reader's fate from the server's audit trail.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cdpr_devtools import LiveServer  # noqa: E402

POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
ROBOT = "rowc"
PIPELINE = 10_000


def _frame(seq: int) -> str:
    return json.dumps({"seq": seq, "pose": POSE})


def controller(ws_url: str, seconds: float, out: Any, rate_hz: float = 500.0) -> None:
    """One frame per cycle, read its reply: round trips [s] (and order checked)."""
    from websockets.sync.client import connect

    rtts: list[float] = []
    with connect(ws_url, max_size=None, compression=None) as ws:
        period = 1.0 / rate_hz
        t_next = time.perf_counter()
        end = t_next + seconds
        seq = 0
        while time.perf_counter() < end:
            t0 = time.perf_counter()
            ws.send(_frame(seq))
            reply = json.loads(ws.recv(timeout=30))
            rtts.append(time.perf_counter() - t0)
            if reply["seq"] != seq:
                raise RuntimeError(f"reply {reply['seq']} for frame {seq}")
            seq += 1
            t_next += period
            delay = t_next - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            else:
                t_next = time.perf_counter()
    out.put(("controller", rtts))


def rest(http_url: str, seconds: float, out: Any, rate_hz: float = 50.0) -> None:
    """``POST /distribute`` at ``rate_hz``: latencies [s]."""
    import httpx

    lat: list[float] = []
    with httpx.Client(base_url=http_url, timeout=30) as c:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            t0 = time.perf_counter()
            r = c.post(f"/api/v1/robots/{ROBOT}/distribute", json={"pose": POSE})
            lat.append(time.perf_counter() - t0)
            r.raise_for_status()
            time.sleep(max(0.0, 1.0 / rate_hz - (time.perf_counter() - t0)))
    out.put(("rest", lat))


def _endpoint(ws_url: str) -> tuple[str, int, str]:
    hostport, path = ws_url.removeprefix("ws://").split("/", 1)
    host, port = hostport.rsplit(":", 1)
    return host, int(port), "/" + path


def flooder(ws_url: str, stop: Any, out: Any) -> None:
    """Pipeline 10,000 frames at a time from one thread while another reads the replies (a
    plain socket: the two directions share no lock), over and over."""
    from cdpr_devtools import RawStream

    frames = [_frame(i).encode() for i in range(PIPELINE)]
    answered = 0
    t0 = time.perf_counter()
    while not stop.is_set():
        raw = RawStream(*_endpoint(ws_url), timeout=120)

        def send_all(s: RawStream = raw) -> None:
            for k in range(0, PIPELINE, 100):
                s.send(frames[k : k + 100])

        sender = threading.Thread(target=send_all)
        sender.start()
        for _ in range(PIPELINE):
            raw.recv()
            answered += 1
        sender.join()
        raw.close()
    out.put(("flood", answered / (time.perf_counter() - t0)))


def silent(ws_url: str, stop: Any, out: Any) -> None:
    """Send frames and never read a reply; the frames sent before the server dropped the
    connection (None: still open at the end). It cannot see the close code (that frame waits
    behind the unread replies): the server's audit trail has it."""
    from cdpr_devtools import RawStream

    raw = RawStream(*_endpoint(ws_url), receive_buffer=4096)
    raw.sock.settimeout(None)  # sends block once the server stops reading (whole frames only)
    batch = [_frame(k).encode() for k in range(50)]
    sent = [0]
    dropped: list[int] = []

    def blast() -> None:
        while True:
            try:
                raw.send(batch)
            except OSError:  # reset: the server closed and aborted the connection
                dropped.append(sent[0])
                return
            sent[0] += len(batch)

    threading.Thread(target=blast, daemon=True).start()
    while not stop.is_set() and not dropped:
        time.sleep(0.05)
    raw.sock.close()
    out.put(("silent", dropped[0] if dropped else None))


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def phase(http_url: str, ws_url: str, seconds: float, flood_url: str | None) -> dict[str, Any]:
    """Controller on ``ws_url`` and REST on ``http_url`` for ``seconds``; with ``flood_url``,
    the flooding and the silent client run against that endpoint meanwhile."""
    ctx = mp.get_context("spawn")
    out: Any = ctx.Queue()
    stop = ctx.Event()
    procs = [
        ctx.Process(target=controller, args=(ws_url, seconds, out)),
        ctx.Process(target=rest, args=(http_url, seconds, out)),
    ]
    noise = (
        [
            ctx.Process(target=flooder, args=(flood_url, stop, out)),
            ctx.Process(target=silent, args=(flood_url, stop, out)),
        ]
        if flood_url
        else []
    )
    for p in noise:
        p.start()
    if flood_url:
        time.sleep(1.0)  # the flood is running before the measurement starts
    for p in procs:
        p.start()
    got: dict[str, Any] = {}
    for _ in procs:
        name, value = out.get(timeout=seconds + 120)
        got[name] = value
    stop.set()
    for _ in noise:
        name, value = out.get(timeout=120)
        got[name] = value
    for p in procs + noise:
        p.join(timeout=60)
    return got


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="per phase [s]")
    args = ap.parse_args()
    env = {
        "CDPR_STREAM_PORT": "0",
        "CDPR_LOG_LEVEL": "error",
        # the silent client is closed within a phase
        "CDPR_STREAM_SLOW_READER_TIMEOUT_S": str(max(1.0, args.seconds / 2)),
    }
    with (
        tempfile.TemporaryDirectory() as tmp,
        LiveServer(Path(tmp) / "bench.sqlite3", env=env) as srv,
        LiveServer(Path(tmp) / "elsewhere.sqlite3", env={"CDPR_LOG_LEVEL": "error"}) as other,
    ):
        import httpx

        elsewhere = f"ws://127.0.0.1:{other.port}/api/v1/robots/{ROBOT}/stream"

        ready = httpx.get(srv.url + "/api/v1/ready", timeout=30).json()
        plane = int(ready["detail"]["stream_port"])
        host = srv.url.split("//", 1)[1].rsplit(":", 1)[0]
        targets = {
            "main process": f"ws://{host}:{srv.port}/api/v1/robots/{ROBOT}/stream",
            "stream plane": f"ws://{host}:{plane}/api/v1/robots/{ROBOT}/stream",
        }
        print(
            f"fairness: {args.seconds:g} s per phase; controller 500 Hz JSON, REST 50 Hz; "
            f"flood = {PIPELINE} pipelined frames, repeated, + one client that never reads"
        )
        for name, ws_url in targets.items():
            quiet = phase(srv.url, ws_url, args.seconds, None)
            host = phase(srv.url, ws_url, args.seconds, elsewhere)
            loud = phase(srv.url, ws_url, args.seconds, ws_url)
            for who in ("controller", "rest"):
                q, h, f = quiet[who], host[who], loud[who]
                q50, q99, h50, h99, f50, f99 = (
                    pct(x, k) * 1e6 for x in (q, h, f) for k in (50, 99)
                )
                print(
                    f"{name:13s} {who:10s} quiet p50 {q50:7.0f} p99 {q99:7.0f} | flood "
                    f"elsewhere p50 {h50:7.0f} p99 {h99:7.0f} | flood here p50 {f50:7.0f} "
                    f"p99 {f99:7.0f} max {max(f) * 1e6:7.0f} µs | ratio to quiet p50 "
                    f"{f50 / q50:4.2f}× p99 {f99 / q99:4.2f}×, to elsewhere p50 "
                    f"{f50 / h50:4.2f}× p99 {f99 / h99:4.2f}× (n={len(f)})"
                )
            closes = httpx.get(
                srv.url + "/api/v1/audit",
                timeout=30,
                params={"action": "stream.close", "limit": 1000},
            ).json()["entries"]
            slow = [e for e in closes if e["status"] == 4408]
            held = max((e["detail"]["held_peak"] for e in slow), default=0)
            print(
                f"{name:13s} flood answered {loud['flood']:8.0f} frames/s; the silent client "
                f"was dropped after {loud['silent']} frames; closes with 4408 so far: "
                f"{len(slow)} (held at most {held} unread replies)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
