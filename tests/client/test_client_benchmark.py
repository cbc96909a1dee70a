"""cdpr_client.benchmark (``cdpr bench``): client side only, numpy's percentile definition."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdpr_client.benchmark import percentile, summarize

ROOT = Path(__file__).resolve().parents[2]


def test_the_benchmark_imports_nothing_beyond_the_client() -> None:
    """Importing the benchmark loads neither numpy nor any server or solver package (the
    client distribution installs without them)."""
    code = (
        "import json, sys, cdpr_client.benchmark; print(json.dumps(sorted(m for m in "
        "('numpy', 'service', 'solvers', 'models', 'simulation', 'fastapi') "
        "if m in sys.modules)))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT)},
        timeout=120,
        check=True,
    )
    assert json.loads(run.stdout) == []


@pytest.mark.parametrize("n", [1, 2, 7, 1000])
def test_percentiles_equal_numpy_linear_interpolation(n: int) -> None:
    """p50 / p99 of any sample equal numpy.percentile's default (linear) to rounding."""
    values = sorted(np.random.default_rng(n).lognormal(5.0, 1.0, n).tolist())
    for q in (0.0, 50.0, 99.0, 100.0):
        assert percentile(values, q) == pytest.approx(float(np.percentile(values, q)), rel=1e-12)
    st = summarize("s", [v * 1e-6 for v in values], [1.0, 3.0])
    assert st.p99_us == pytest.approx(float(np.percentile(values, 99)), rel=1e-12)
    assert st.mean_us == pytest.approx(float(np.mean(values)), rel=1e-12)
    assert st.max_us == pytest.approx(max(values), rel=1e-12)
    assert st.server_p50_us == 2.0
