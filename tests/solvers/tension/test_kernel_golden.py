"""The kernel methods' results agree with the recorded ones (kernel_golden.py: distribute with
every input form, distribute_batch, StreamSolver), details included.

By default floats agree to ``kernel_golden.RTOL`` of their case's largest magnitude and
everything else exactly (``kernel_golden.compare`` says why): the recording's last bits depend
on the CPU and the BLAS build it was made on. ``CDPR_GOLDEN_EXACT=1`` compares every float bit
for bit instead — for checking a change of the hot path on the platform the file records
(``platform``); on another platform that mode skips, saying which facts differ.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from solvers.tension import warmup
from tests.solvers.tension.kernel_golden import (
    batch_cases,
    compare,
    distribute_cases,
    exact,
    platform_facts,
    snapshot,
    stream_cases,
)

# rerun under a generic compile target by the test command (scripts/test.sh)
pytestmark = pytest.mark.portable

GOLDEN = json.loads((Path(__file__).parent / "data" / "kernel_golden.json").read_text())
EXACT = os.environ.get("CDPR_GOLDEN_EXACT", "") not in ("", "0")


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()
    if EXACT:
        recorded = GOLDEN.get("platform")
        if not recorded:
            pytest.skip("exact mode needs the recording's platform; the file names none")
        here = platform_facts()
        other = {k: (here.get(k), v) for k, v in recorded.items() if here.get(k) != v}
        if other:
            pytest.skip(f"exact mode needs the recording's platform; differs in {other}")


def _check(label: str, got: Any, want: Any) -> None:
    got = json.loads(json.dumps(got))  # through JSON like the recording
    if EXACT:
        assert exact(got) == exact(want), label
    else:
        diffs = compare(got, want)
        assert not diffs, f"{label}: " + "; ".join(diffs[:5])


def test_distribute_agrees_with_the_recorded_results() -> None:
    seen = 0
    for label, d in distribute_cases():
        _check(label, snapshot(d), GOLDEN["distribute"][label])
        seen += 1
    assert seen == len(GOLDEN["distribute"])


def test_batch_and_stream_agree_with_the_recorded_results() -> None:
    for group, cases in (("batch", batch_cases()), ("stream", stream_cases())):
        n = 0
        for label, value in cases:
            _check(label, value, GOLDEN[group][label])
            n += 1
        assert n == len(GOLDEN[group])


def test_the_comparison_tells_noise_from_a_change() -> None:
    """The tolerance admits a few ulps of the case's scale and nothing structural."""
    want = {"t": [100.0, 10.0], "r": 2e-14, "s": "feasible", "n": [1.0, float("nan")]}
    assert (
        compare(
            {"t": [100.0 + 1e-11, 10.0], "r": 5e-14, "s": "feasible", "n": [1.0, float("nan")]},
            want,
        )
        == []
    )
    assert compare(
        {"t": [100.0 + 1e-9, 10.0], "r": 2e-14, "s": "feasible", "n": [1.0, float("nan")]}, want
    )  # beyond 1e-12 of the scale 100
    assert compare(
        {"t": [100.0, 10.0], "r": 2e-14, "s": "infeasible", "n": [1.0, float("nan")]}, want
    )
    assert compare({"t": [100.0], "r": 2e-14, "s": "feasible", "n": [1.0, float("nan")]}, want)
    assert compare({"t": [100.0, 10.0], "r": 2e-14, "s": "feasible", "n": [1.0, 0.0]}, want)
