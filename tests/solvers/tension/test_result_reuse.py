"""The C entry refills a result nobody holds any more (``_entry.c``, "result reuse"): a loop
that drops its answers gets the same few result objects back, each with the numbers of its
own call (those of a fresh context, details included when read after the call); whatever a
caller keeps — the result, a weak reference to it, its details, a number of it, a pickle or
a copy of it, a list of results — keeps its numbers, and is never handed out again. The
same for a StreamSolver's replies (tuples of lists)."""

from __future__ import annotations

import copy
import gc
import pickle
import weakref
from typing import Any

import numpy as np
import pytest

from models.presets import preset
from solvers.tension import DistributionContext, distribute, warmup
from solvers.tension.kernel import _entry, centry, lean
from solvers.tension.kernel.stream import StreamSolver
from tests.solvers.tension.kernel_golden import exact, snapshot

pytestmark = pytest.mark.skipif(
    not centry.available() or not _entry.reuses(),
    reason="the C entry is not built, or does not reuse results on this interpreter",
)

DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
WATER = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
FIELDS = (*lean.ENTRY_FIELDS, "message")
METHODS = ("barycenter", "sotda_corners", "intermediate")


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def _poses(n: int) -> list[np.ndarray]:
    return [np.array([0.6 + 1.8 * i / n, 0.35, 0.59, 0.0, 0.0, 0.0]) for i in range(n)]


def _call(
    ctx: DistributionContext, X: np.ndarray, method: str = "barycenter", nu: float = 0.5
) -> Any:
    """One call of the control cycle's shape (the C entry takes it); every field differs
    between poses (the water-jet wrench grows with x)."""
    return distribute(
        ctx.robot,
        X,
        external_wrench=WATER * X[0],
        method=method,
        nu=nu,
        direction=DIRECTION,
        context=ctx,
    )


def fields(d: Any) -> Any:
    """Every field but details, exactly (floats as hex, arrays as lists)."""
    return exact(
        [
            v.tolist() if isinstance(v, np.ndarray) else str(v) if isinstance(v, str) else v
            for v in (getattr(d, f) for f in FIELDS)
        ]
    )


def _fresh(X: np.ndarray, method: str = "barycenter", nu: float = 0.5) -> Any:
    return _call(DistributionContext(preset("rowc")), X, method, nu)


@pytest.mark.parametrize("method", METHODS)
def test_a_loop_that_drops_its_answers_gets_refilled_results(method: str) -> None:
    ctx = DistributionContext(preset("rowc"))
    ids = []
    for k, X in enumerate(_poses(12)):
        nu = 0.25 + 0.05 * k  # ν changes too (intermediate's details read it)
        d = _call(ctx, X, method, nu)
        ids.append(id(d))
        assert fields(d) == fields(_fresh(X, method, nu))
        del d
    assert len(set(ids)) <= 3  # the same objects again (a new one per call otherwise)


@pytest.mark.parametrize("method", METHODS)
def test_details_of_a_refilled_result_are_its_own_call(method: str) -> None:
    ctx = DistributionContext(preset("rowc"))
    for k, X in enumerate(_poses(6)):
        for _ in range(3):  # dropped answers, the last read late
            _call(ctx, X - 0.05, method, 0.3)
        d = _call(ctx, X, method, 0.2 + 0.1 * k)
        assert exact(snapshot(d)) == exact(snapshot(_fresh(X, method, 0.2 + 0.1 * k)))


def test_a_result_with_a_weak_reference_is_never_refilled() -> None:
    ctx = DistributionContext(preset("rowc"))
    poses = _poses(10)
    d = _call(ctx, poses[0])
    seen, ref = fields(d), weakref.ref(d)
    del d
    for X in poses[1:]:
        r = _call(ctx, X)
        assert r is not ref()
        assert fields(r) == fields(_fresh(X))
        del r
        if ref() is not None:
            assert fields(ref()) == seen


def test_a_result_whose_details_were_read_is_never_refilled() -> None:
    ctx = DistributionContext(preset("rowc"))
    poses = _poses(10)
    d = _call(ctx, poses[0], "intermediate")
    details = d.details
    kept = exact(snapshot(d))
    del d
    for X in poses[1:]:
        r = _call(ctx, X, "intermediate")
        assert r.details is not details
        assert exact(snapshot(r)) == exact(snapshot(_fresh(X, "intermediate")))
        del r
    assert exact(snapshot_details(details)) == exact(
        snapshot_details(_fresh(poses[0], "intermediate").details)
    )
    assert kept["details_keys"] == list(details)


def snapshot_details(details: dict[str, Any]) -> dict[str, Any]:
    plain = {k: v for k, v in details.items() if k != "polygon"}
    plain = {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in plain.items()}
    poly = details["polygon"]
    plain["polygon"] = [poly.vertices.tolist(), poly.tensions.tolist(), poly.kind, poly.area]
    return plain


@pytest.mark.parametrize(
    ("keep", "seen"),
    [
        (lambda d: [d.residual, d.scaled_residual, d.margin_min, d.margin_max], exact),
        (pickle.dumps, lambda p: fields(pickle.loads(p))),
        (copy.copy, fields),
        (copy.deepcopy, fields),
    ],
    ids=["numbers", "pickle", "copy", "deepcopy"],
)
def test_kept_numbers_pickles_and_copies_keep_their_values(keep: Any, seen: Any) -> None:
    ctx = DistributionContext(preset("rowc"))
    poses = _poses(10)
    for X in poses[:2]:
        _call(ctx, X)
    d = _call(ctx, poses[2])
    want = fields(d)
    part = keep(d)
    before = seen(part)
    del d
    for X in poses[3:]:
        for _ in range(2):
            assert fields(_call(ctx, X)) == fields(_fresh(X))
    assert seen(part) == before
    if not isinstance(part, list):
        assert before == want


def test_results_kept_in_a_list_are_never_refilled() -> None:
    ctx = DistributionContext(preset("romp"))
    robot = ctx.robot
    kept = []
    for k in range(10):
        X = robot.home_pose.astype(float) + np.array([0.04 * k, 0.0, 0.0, 0.0, 0.0, 0.0])
        d = distribute(robot, X, method="barycenter", model="II", context=ctx)
        kept.append((d, fields(d)))
        del d
        for _ in range(2):  # answers dropped between the kept ones
            distribute(robot, X, method="barycenter", model="II", context=ctx)
    assert len({id(d) for d, _ in kept}) == len(kept)
    for d, seen in kept:
        assert fields(d) == seen


def test_a_dropped_context_is_collected() -> None:
    """The kept results refer to their KernelData (its state keeps them): the cycle is the
    collector's to free."""
    ctx = DistributionContext(preset("rowc"))
    for X in _poses(4):
        _call(ctx, X)
    ref = weakref.ref(ctx.kernel_data)
    assert len(ctx.kernel_data.c_entry.kept()) >= 1
    del ctx
    gc.collect()
    assert ref() is None


def _solve(solver: StreamSolver, X: np.ndarray) -> Any:
    return solver.solve(
        X.tolist(), (WATER * X[0]).tolist(), None, "barycenter", 0.5, DIRECTION, "I"
    )


def _reply(r: Any) -> Any:
    return exact(list(r))


def test_stream_replies_are_refilled() -> None:
    robot = preset("rowc")
    solver = StreamSolver(robot, DistributionContext(robot))
    ids = []
    for X in _poses(6):
        r = _solve(solver, X)
        ids.append(id(r))
        assert _reply(r) == _reply(_solve(StreamSolver(robot, DistributionContext(robot)), X))
        del r
    assert len(set(ids)) < len(ids)


@pytest.mark.parametrize(
    "keep",
    [lambda r: r, lambda r: r.tensions, lambda r: r.motor_torques[0]],
    ids=["reply", "list", "number"],
)
def test_a_kept_part_of_a_stream_reply_keeps_its_numbers(keep: Any) -> None:
    robot = preset("rowc")
    solver = StreamSolver(robot, DistributionContext(robot))
    poses = _poses(8)
    for X in poses[:2]:
        _solve(solver, X)
    part = keep(_solve(solver, poses[2]))
    seen = exact(list(part) if isinstance(part, tuple | list) else part)
    for X in poses[3:]:
        other = _solve(solver, X)
        assert other is not part
        assert _reply(other) == _reply(_solve(StreamSolver(robot, DistributionContext(robot)), X))
        del other
    assert exact(list(part) if isinstance(part, tuple | list) else part) == seen
