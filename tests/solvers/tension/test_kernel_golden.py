"""The kernel methods' results are bit-identical to the recorded ones (kernel_golden.py:
distribute with every input form, distribute_batch, StreamSolver), details included."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from kernel_golden import batch_cases, distribute_cases, exact, snapshot, stream_cases

from solvers.tension import warmup

GOLDEN = json.loads((Path(__file__).parent / "data" / "kernel_golden.json").read_text())


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def test_distribute_is_bit_identical_to_the_recorded_results() -> None:
    seen = 0
    for label, d in distribute_cases():
        # through JSON like the recording (tuples -> lists, int keys -> str)
        got = exact(json.loads(json.dumps(snapshot(d))))
        assert got == exact(GOLDEN["distribute"][label]), label
        seen += 1
    assert seen == len(GOLDEN["distribute"])


def test_batch_and_stream_are_bit_identical_to_the_recorded_results() -> None:
    for group, cases in (("batch", batch_cases()), ("stream", stream_cases())):
        n = 0
        for label, value in cases:
            assert exact(json.loads(json.dumps(value))) == exact(GOLDEN[group][label]), label
            n += 1
        assert n == len(GOLDEN[group])
