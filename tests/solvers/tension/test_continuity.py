"""Continuity along a path: rate-limited selection bounds the jumps and stays feasible."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from solvers.tension import DistributionContext, distribute

WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]


def _run(robot, poses, probes, ctx, method="sotda_corners"):
    T, dev = [], []
    for X, pr in zip(poses, probes):
        d = distribute(
            robot, X, external_wrench=WATER, method=method, direction=pr, nu=0.9, context=ctx
        )
        assert d.feasible
        assert d.scaled_residual <= 1e-9
        assert d.margin >= -1e-9
        T.append(d.tensions)
        dev.append(d.details.get("continuity", {}).get("deviation", 0.0))
    jumps = np.linalg.norm(np.diff(np.array(T), axis=0), axis=1)
    return jumps, np.array(dev)


def test_rowc_line_is_continuous_without_limit(rowc):
    """Along the ROWC line (1 mm steps) the SO corner does not switch: jumps stay small."""
    poses = [[x, 0.35, 0.59, 0, 0, 0] for x in np.linspace(0.5, 2.5, 400)]
    jumps, _ = _run(rowc, poses, [WATER] * 400, DistributionContext(rowc))
    assert jumps.max() < 2.0


def test_corner_switch_is_rate_limited(rowc):
    """A rotating probe direction makes the best corner switch (jump ≈ 78 N, ∞-norm); with
    max_step = 1 N the steps are ≤ 1 N; with max_deviation = 20 N the lag stays ≤ 20 N."""
    n = 300
    poses = [[1.5, 0.35, 0.59, 0, 0, 0]] * n
    probes = [[np.cos(a), np.sin(a), 0, 0, 0, 0] for a in np.linspace(0, np.pi, n)]
    free, _ = _run(rowc, poses, probes, DistributionContext(rowc))
    assert free.max() > 50.0
    lim, dev = _run(rowc, poses, probes, DistributionContext(rowc, max_step=1.0))
    assert lim.max() <= 1.0 + 1e-9
    both, dev2 = _run(
        rowc, poses, probes, DistributionContext(rowc, max_step=1.0, max_deviation=20.0)
    )
    assert dev2.max() <= 20.0 + 1e-9
    assert dev.max() > 20.0


def test_reset_and_validation(rowc):
    ctx = DistributionContext(rowc, max_step=0.5)
    distribute(rowc, rowc.home_pose, external_wrench=WATER, method="barycenter", context=ctx)
    assert ctx.previous is not None
    ctx.reset()
    assert ctx.previous is None
    with pytest.raises(InvalidInputError):
        DistributionContext(rowc, max_step=0.0)
    with pytest.raises(InvalidInputError):
        DistributionContext(rowc, so_form="nope")


def test_qp_reference_follows_previous(romp):
    """qp_reference with no explicit reference tracks the previous tensions (continuity)."""
    ctx = DistributionContext(romp)
    T = []
    for y in np.linspace(-1.0, 1.0, 50):
        d = distribute(romp, [0, y, 1.2, 0, 0, 0], method="qp_reference", context=ctx)
        assert d.feasible
        T.append(d.tensions)
    assert d.details["reference"] == "previous"
    assert np.linalg.norm(np.diff(np.array(T), axis=0), axis=1).max() < 60.0
