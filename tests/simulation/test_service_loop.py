"""Service in the loop over a real socket: uvicorn on 127.0.0.1 (free port) in a subprocess."""

from __future__ import annotations

import numpy as np
import pytest

from simulation.scenarios import rowc_jet, stream_source
from simulation.sources import TensionQuery

TOKEN = "sim-loop-token"


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from service.testing import LiveServer

    with LiveServer(tmp_path_factory.mktemp("simlive") / "db.sqlite3", token=TOKEN) as srv:
        yield srv


def test_loop_keeps_500_hz_against_a_real_server(live):
    """ROWC TC2-PD (barycenter) paced at 2 ms for 10 s with the tensions from the service over
    a websocket (msgpack): every cycle runs, all distributions are feasible, deadline misses
    are counted and printed (the zero-miss target is measured by bench/bench_simulation.py)."""
    src = stream_source(live.url, TOKEN, "rowc")
    try:
        for _ in range(50):  # warm the connection and the server's caches
            src.request(TensionQuery(np.r_[1.5, 0.35, 0.59, 0, 0, 0], method="barycenter"))
        rec = rowc_jet("barycenter", line=True, duration=10.0, source=src, realtime=True)
    finally:
        src.close()
    assert rec.feasible.all()
    assert len(rec.times) == 5001
    rtt = np.array(src.round_trips[50:])
    print(f"cycles {len(rec.times)}, missed {rec.missed_deadlines}, overruns {rec.overruns}, "
          f"command p99 {np.percentile(rec.command_time, 99) * 1e3:.3f} ms, cycle p99 "
          f"{np.percentile(rec.cycle_time, 99) * 1e3:.3f} ms, round trip median "
          f"{np.median(rtt) * 1e3:.3f} ms p99 {np.percentile(rtt, 99) * 1e3:.3f} ms")
    ct = rec.compute_time[rec.compute_time > 0]
    print(f"server compute median {np.median(ct) * 1e3:.3f} ms "
          f"p99 {np.percentile(ct, 99) * 1e3:.3f} max {ct.max() * 1e3:.3f} ms; "
          f"round trip max {rtt.max() * 1e3:.3f} ms")
    # Timing on a shared CI machine is noise: the strict figure (zero misses at 500 Hz) is
    # bench_simulation's. Here only a loop that is broken (a blocking server, lost or reordered
    # replies) must fail: it misses most cycles, far above a quarter.
    assert rec.missed_deadlines <= 0.25 * len(rec.times)
