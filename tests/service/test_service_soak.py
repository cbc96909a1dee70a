"""A short soak (cdpr_devtools/soak.py, the engine of bench/bench_soak.py) against a real server:
REST
clients with If-Match writes and invalid requests, one stream, jobs with cancels and deletes, a
SIGKILL of the stream plane and of a job worker. Function only: 0 5xx, 0 lost writes, no stale
ETag matching after a DELETE, the jobs keep completing after the worker is killed."""

from __future__ import annotations

from pathlib import Path

import pytest

from cdpr_devtools.soak import run_soak


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_short_soak_has_no_5xx_and_loses_no_write(tmp_path: Path) -> None:
    report = run_soak(25.0, rest_clients=3, streams=1, rate_hz=200.0, workdir=tmp_path)
    text = "\n".join(report.lines())
    assert report.count_5xx == 0, text
    assert not report.writes_lost, text
    assert report.writes_acked > 0, text
    assert report.etag_reuse == 0, text
    assert report.stream_replies > 0, text
    assert sum(report.jobs.values()) > 0, text
    assert any("stream plane pid" in c for c in report.chaos), text
