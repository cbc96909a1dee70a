"""The lean entry and the stream solver reuse a plan's output records (kernel.lean.take_record)
only when nothing refers to them any more: whatever part of a result a caller keeps (the
result, its tensions, torques or wrench, a view of them, its details, the context's previous
tensions) keeps its numbers through later calls, and a loop that keeps nothing does reuse
them."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from models.presets import preset
from solvers.tension import DistributionContext, distribute, warmup
from solvers.tension.kernel.lean import MAX_RECORDS
from solvers.tension.kernel.plan import kernel_plan
from solvers.tension.kernel.stream import StreamSolver
from tests.solvers.tension.kernel_golden import exact, snapshot

DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
WATER = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def _poses(n: int) -> list[np.ndarray]:
    return [np.array([0.6 + 1.8 * i / n, 0.35, 0.59, 0.0, 0.0, 0.0]) for i in range(n)]


def _call(robot: Any, ctx: DistributionContext, X: np.ndarray, method: str = "intermediate") -> Any:
    """One lean call; the water-jet wrench grows with x (every field differs between poses)."""
    return distribute(
        robot,
        X,
        external_wrench=WATER * X[0],
        method=method,
        nu=0.5,
        direction=DIRECTION,
        context=ctx,
    )


def _reference(robot: Any, X: np.ndarray, method: str = "intermediate") -> Any:
    """The same call's answer from a fresh context (nothing reused)."""
    return exact(snapshot(_call(robot, DistributionContext(robot), X, method)))


@pytest.mark.parametrize(
    "keep",
    [
        lambda d: d,
        lambda d: d.tensions,
        lambda d: d.motor_torques,
        lambda d: d.wrench,
        lambda d: d.tensions[2:5],
        lambda d: d.tensions.base,
        lambda d: memoryview(d.motor_torques),
    ],
    ids=["result", "tensions", "torques", "wrench", "slice", "base", "memoryview"],
)
def test_a_kept_part_keeps_its_numbers(keep: Any) -> None:
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    poses = _poses(8)
    kept = []
    for X in poses:
        part = keep(_call(robot, ctx, X))
        kept.append((part, None if hasattr(part, "status") else bytes(part)))
    for X, (part, numbers) in zip(poses, kept, strict=True):
        if numbers is None:
            assert exact(snapshot(part)) == _reference(robot, X)
        else:  # every byte (the whole record for ``base``)
            assert bytes(part) == numbers


def test_details_read_late_come_from_their_own_call() -> None:
    """Details are built on first access from the result's record: a kept result's record is
    not reused, whatever the calls in between."""
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    poses = _poses(6)
    kept = [_call(robot, ctx, X) for X in poses]
    for X in poses[::-1]:
        _call(robot, ctx, X)
    for X, d in zip(poses, kept, strict=True):
        assert exact(snapshot(d)) == _reference(robot, X)
    details = [_call(robot, ctx, X).details for X in poses]  # the details alone kept
    for X in poses:
        _call(robot, ctx, X + 0.01)
    for X, kept_details in zip(poses, details, strict=True):
        fresh = _call(robot, DistributionContext(robot), X).details
        assert exact(snapshot_details(kept_details)) == exact(snapshot_details(fresh))


def snapshot_details(details: dict[str, Any]) -> dict[str, Any]:
    poly = details["polygon"]
    plain = {k: v for k, v in details.items() if k != "polygon"}
    plain = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in plain.items()}
    plain["polygon"] = [poly.vertices.tolist(), poly.tensions.tolist(), poly.kind, poly.area]
    return plain


def test_previous_tensions_survive_an_infeasible_call() -> None:
    """The context's previous tensions (a view of the last applicable answer's record) stay
    those of that answer when a later call is infeasible (and writes into another record)."""
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    X = _poses(3)[1]
    d = _call(robot, ctx, X)
    assert d.action == "none"
    expected = d.tensions.copy()
    del d
    for _ in range(2 * MAX_RECORDS):
        bad = distribute(robot, X, external_wrench=[0.0, 400.0, 0.0, 0.0, 0.0, 0.0], context=ctx)
        assert bad.action == "emergency_stop"
        del bad
        assert ctx.previous is not None
        assert np.array_equal(ctx.previous, expected)


def test_a_loop_that_keeps_nothing_reuses_its_records() -> None:
    """distribute and StreamSolver.solve in a loop that drops each answer: at most two
    records in use (the last answer and the context's previous tensions), the same ones
    again and again, and the answers those of fresh contexts."""
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    plan = kernel_plan(robot, "intermediate", ctx, "I")
    assert plan is not None
    records = plan.records
    for X in _poses(20):
        d = _call(robot, ctx, X)
        assert exact(snapshot(d)) == _reference(robot, X)
    assert len(records) == 2
    used = {id(r.out) for r in records}
    del d  # else its record stays in use (and the stream takes a third)
    solver = StreamSolver(robot, ctx)
    stream_plan = kernel_plan(robot, solver_method := "intermediate", ctx, "I")
    assert stream_plan is plan
    for X in _poses(20):
        r = solver.solve(
            X.tolist(), (WATER * X[0]).tolist(), None, solver_method, 0.5, DIRECTION, "I"
        )
        ref = _call(robot, DistributionContext(robot), X)
        assert r is not None
        assert r.tensions == ref.tensions.tolist()
        assert r.motor_torques == ref.motor_torques.tolist()
    assert len(records) == 2
    assert {id(r.out) for r in records} == used


def test_the_stream_leaves_a_kept_result_alone() -> None:
    """StreamSolver.solve shares the plan's records with distribute: a result kept from
    distribute (or its tensions alone) keeps its numbers through the stream's cycles."""
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    poses = _poses(10)
    d = _call(robot, ctx, poses[0])
    t = _call(robot, ctx, poses[1]).motor_torques
    expected, torques = exact(snapshot(d)), bytes(t)
    solver = StreamSolver(robot, ctx)
    for X in poses[2:]:
        r = solver.solve(
            X.tolist(), (WATER * X[0]).tolist(), None, "intermediate", 0.5, DIRECTION, "I"
        )
        assert r is not None
    assert exact(snapshot(d)) == expected
    assert bytes(t) == torques
