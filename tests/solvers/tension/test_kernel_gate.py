"""One gate to the kernel: every entry runs the compiled kernel once per call (a counter on
the one Python entry, ``KernelData.run`` / ``run_batch``), on feasible and infeasible poses,
and ``distribute_batch`` answers as ``distribute`` does at an infeasible pose (the same
informative tensions: one selection code)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from models.presets import preset
from solvers.tension import (
    DistributionContext,
    Method,
    Status,
    StreamSolver,
    distribute,
    distribute_batch,
    warmup,
)
from solvers.tension.kernel.data import KernelData
from solvers.tension.kernel.plan import KERNEL_MODES, kernel_plan

KERNEL_METHODS = [Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE]
DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
#: (robot, model, external wrench that leaves the polygon empty at the home pose)
INFEASIBLE = [
    ("rowc", "I", [0.0, 120.0, 0.0, 0.0, 0.0, 0.0]),
    ("romp", "I", [0.0, 8000.0, 0.0, 0.0, 0.0, 0.0]),
    ("romp", "II", [0.0, 8000.0, 0.0, 0.0, 0.0, 0.0]),
]


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


@pytest.fixture
def runs(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, int]]:
    """Counts of the kernel's single-pose and batch runs."""
    counts = {"run": 0, "run_batch": 0}
    run, run_batch = KernelData.run, KernelData.run_batch

    def counted_run(self: KernelData, *args: Any) -> Any:
        counts["run"] += 1
        return run(self, *args)

    def counted_batch(self: KernelData, *args: Any) -> Any:
        counts["run_batch"] += 1
        return run_batch(self, *args)

    monkeypatch.setattr(KernelData, "run", counted_run)
    monkeypatch.setattr(KernelData, "run_batch", counted_batch)
    return counts


def _home(name: str) -> np.ndarray:
    return np.asarray(preset(name).home_pose, dtype=float).copy()


@pytest.mark.parametrize("method", KERNEL_METHODS)
@pytest.mark.parametrize(("name", "model", "infeasible"), INFEASIBLE)
def test_the_kernel_runs_once_per_call(
    runs: dict[str, int], name: str, model: str, infeasible: list[float], method: Method
) -> None:
    """distribute (lean entry with a context, full path without one, full path with
    bounds), distribute_batch and StreamSolver.solve: one kernel run per call, feasible
    (gravity only) and infeasible (an empty polygon)."""
    robot = preset(name)
    X = _home(name)
    for ext, status in ((None, Status.FEASIBLE), (infeasible, Status.INFEASIBLE)):
        kw: dict[str, Any] = {
            "external_wrench": None if ext is None else np.array(ext),
            "method": method,
            "nu": 0.5,
            "direction": DIRECTION,
            "model": model,
        }
        for extra in (
            {"context": DistributionContext(robot)},
            {},
            {"t_min": robot.t_min, "t_max": robot.t_max, "context": DistributionContext(robot)},
        ):
            runs["run"] = 0
            d = distribute(robot, X, **kw, **extra)
            assert d.status in (status, Status.DEGENERATE)
            assert runs["run"] == 1, (method, ext)
        runs["run"] = runs["run_batch"] = 0
        b = distribute_batch(robot, X[None], **kw)
        assert b.status[0] in (status, Status.DEGENERATE)
        assert (runs["run"], runs["run_batch"]) == (0, 1)
        lean = StreamSolver(robot, DistributionContext(robot))
        runs["run"] = 0
        r = lean.solve(X.tolist(), ext, None, method, 0.5, DIRECTION, model)
        assert r is not None
        assert r.status in (status.value, Status.DEGENERATE.value)
        assert runs["run"] == 1


@pytest.mark.parametrize("use_kernel", [True, False])
@pytest.mark.parametrize("method", KERNEL_METHODS)
@pytest.mark.parametrize(("name", "model", "infeasible"), INFEASIBLE)
def test_batch_and_distribute_give_the_same_informative_tensions(
    name: str, model: str, infeasible: list[float], method: Method, use_kernel: bool
) -> None:
    """At an infeasible pose the batch row is distribute's answer: status, and the same
    particular solution as the (never applicable) diagnostic tensions."""
    robot = preset(name)
    X = _home(name)
    d = distribute(
        robot,
        X,
        external_wrench=infeasible,
        method=method,
        nu=0.5,
        direction=DIRECTION,
        model=model,
        context=DistributionContext(robot, use_kernel=use_kernel),
    )
    b = distribute_batch(
        robot,
        X[None],
        external_wrench=infeasible,
        method=method,
        nu=0.5,
        direction=DIRECTION,
        model=model,
        use_kernel=use_kernel,
    )
    assert d.status is Status.INFEASIBLE
    assert b.status[0] is Status.INFEASIBLE
    assert d.diagnostic_tensions is not None
    np.testing.assert_allclose(b.tensions[0], d.diagnostic_tensions, rtol=1e-9, atol=1e-9)
    assert np.isnan(b.command_tensions[0]).all()


def test_one_table_decides_the_kernel_calls() -> None:
    """kernel_plan: the kernel methods of the table for model I and II, nothing else; the
    reference path when the context says so, or for the intermediate method's other SOTDA
    forms; none for a context of another robot."""
    robot = preset("romp")
    ctx = DistributionContext(robot)
    for method in Method:
        for model in ("I", "II"):
            plan = kernel_plan(robot, method, ctx, model)
            assert (plan is not None) == (method in KERNEL_MODES)
            if plan is not None:
                assert plan.mode == KERNEL_MODES[method]
                assert plan.point == (model == "I")
    assert kernel_plan(robot, "barycenter", ctx, "III") is None
    assert kernel_plan(robot, "barycenter", DistributionContext(robot, use_kernel=False)) is None
    ctx.so_form = "exact"
    assert kernel_plan(robot, Method.INTERMEDIATE, ctx) is None
    assert kernel_plan(robot, Method.SOTDA_CORNERS, ctx) is not None
    assert kernel_plan(robot, "barycenter", DistributionContext(preset("rowc"))) is None
