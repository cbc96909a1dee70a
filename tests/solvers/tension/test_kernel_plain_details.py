"""The details a kernel answer reports, read straight from its output record
(solvers/tension/kernel/polygon.py): the compiled stability eigenvalue is numpy's number bit for
bit, and ``plain_details`` carries the same keys, order and numbers as ``details``."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from solvers.tension.kernel import polygon
from solvers.tension.kernel.polygon import KernelDistribution, record_stability
from solvers.tension.result import Polygon
from tests.robots_testlib import kernel_method_sweep


def kernel_answers(n: int = 60) -> Iterator[tuple[str, KernelDistribution]]:
    """Kernel answers of the redundancy-2 presets (models I and II, the three kernel methods,
    random poses and wrenches: feasible, infeasible, out of bounds, unstable)."""
    for name, _robot, i, method, model, d in kernel_method_sweep(7, n, 0.3):
        if type(d) is KernelDistribution:
            yield f"{name}/{model}/{method}/{i}", d


def numpy_stability(out: Any, lay: Any, l1: float, l2: float) -> float:
    """The stability eigenvalue as numpy computes it (the reference path's formula)."""
    Ks = out[lay.stiffness : lay.corner_values].reshape(3, 6, 6)
    K0, K1, K2 = Ks[0], Ks[1], Ks[2]
    with np.errstate(all="ignore"):
        S = 0.5 * (K0 + l1 * K1 + l2 * K2 + K0.T + l1 * K1.T + l2 * K2.T)
    if not np.all(np.isfinite(S)):
        return float("nan")
    return float(np.linalg.eigvalsh(S)[0])


def test_the_compiled_eigenvalue_is_numpy_s() -> None:
    rng = np.random.default_rng(3)
    compared = 0
    for label, d in kernel_answers():
        out, kd, _, _ = d._record
        lay = kd.layout
        lam = out[lay.lam : lay.lam + 2].tolist()
        # at the answer's λ and elsewhere in λ (S then far from the answer's)
        for l1, l2 in (lam, rng.normal(0.0, 200.0, 2).tolist()):
            want = numpy_stability(out, lay, l1, l2)
            got = record_stability(out, lay, l1, l2)
            # the same LAPACK routine from two OpenBLAS builds (SciPy's for the compiled
            # code, numpy's own): equal here, but another CPU may pick other kernels in one
            # of them, so the rule is the golden records' (1e-12 of the matrix's scale)
            Ks = out[lay.stiffness : lay.corner_values].reshape(3, 6, 6)
            scale = float(np.abs(Ks[0]).max() + abs(l1) * np.abs(Ks[1]).max())
            scale += abs(l2) * float(np.abs(Ks[2]).max())
            if math.isnan(want):
                assert math.isnan(got), (label, got)
            else:
                assert abs(got - want) <= 1e-12 * max(1.0, scale), (label, got, want)
            compared += 1
    assert compared > 400


def test_a_non_finite_stiffness_has_no_eigenvalue() -> None:
    _, d = next(kernel_answers(1))
    out, kd, _, _ = d._record
    out = out.copy()
    out[kd.layout.stiffness + 7] = np.inf
    assert math.isnan(record_stability(out, kd.layout, 1.0, 2.0))


def test_lapack_failing_to_converge_is_numpy_s_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def failed(*_: Any) -> float:
        raise ValueError("Internal algorithm failed to converge.")

    _, d = next(kernel_answers(1))
    out, kd, _, _ = d._record
    monkeypatch.setattr(polygon, "_stability", failed)
    with pytest.raises(np.linalg.LinAlgError):
        record_stability(out, kd.layout, 1.0, 2.0)


def plain(value: Any) -> Any:
    """A built ``details`` value as ``plain_details`` gives it."""
    if isinstance(value, Polygon):
        return {"kind": value.kind, "area": value.area, "vertices": value.vertices.tolist()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def test_plain_details_are_the_details() -> None:
    seen: set[str] = set()
    for label, d in kernel_answers():
        if "details" in d.__dict__:  # given at construction (an empty polygon): not read
            assert d.plain_details() is None  # from the record; the caller converts them
            seen.add(f"given {d.status.value}")
            continue
        got = d.plain_details()
        assert got is not None
        assert "details" not in d.__dict__  # nothing built
        want = {k: plain(v) for k, v in d.details.items()}
        assert list(got) == list(want), label
        assert repr(got) == repr(want), label  # the same numbers and types, NaN included
        assert d.plain_details() is None  # built now: the caller converts those
        seen.add(f"{got['polygon']['kind']} {d.status.value}")
    assert {"polygon feasible", "given infeasible"} <= seen, seen
