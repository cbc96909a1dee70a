"""Service in the loop over a real socket: uvicorn on 127.0.0.1 (free port) in a subprocess."""

from __future__ import annotations

import numpy as np
import pytest

from simulation.scenarios import rowc_jet, stream_source
from simulation.sources import TensionQuery

TOKEN = "sim-loop-token"


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    from cdpr_devtools import LiveServer

    with LiveServer(tmp_path_factory.mktemp("simlive") / "db.sqlite3", token=TOKEN) as srv:
        yield srv


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_loop_runs_every_cycle_against_a_real_server(live):
    """ROWC TC2-PD (barycenter) paced at 2 ms for 10 s with the tensions from the service over
    a websocket (msgpack): every cycle runs, every cycle gets its own reply from the server and
    every distribution is feasible. Deadline misses are printed, never asserted: timing on a
    shared machine is noise, and the zero-miss target is measured by bench/bench_simulation.py."""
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
    # the controller asked the server in (nearly) every cycle: a round trip is recorded for
    # every request, answered or late (a late one holds the last tensions), so this count
    # does not depend on the machine's speed
    assert len(rtt) >= 0.99 * len(rec.times)
    assert np.isfinite(rtt).all()
    assert (rtt > 0).all()
    ct = rec.compute_time[rec.compute_time > 0]
    assert len(ct) > 0  # answered replies carry the server's compute time
    print(
        f"cycles {len(rec.times)}, missed {rec.missed_deadlines}, overruns {rec.overruns}, "
        f"round trip median {np.median(rtt) * 1e3:.3f} ms p99 "
        f"{np.percentile(rtt, 99) * 1e3:.3f} ms, server compute median "
        f"{np.median(ct) * 1e3:.3f} ms"
    )
