"""The lean entry of distribute (solvers.tension.kernel.lean) answers exactly as the full path:
same results bit for bit, the same exceptions for bad inputs, results that do not share
buffers with the next call."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from models.errors import CdprError
from models.presets import preset
from solvers.tension import DistributionContext, Method, distribute, warmup
from solvers.tension.kernel.stream import StreamResult, StreamSolver
from tests.solvers.tension.kernel_golden import exact, snapshot

DIRECTION = (0.3, 1.0, 0.0, 0.0, 0.0, 0.2)


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def full_path(robot: Any, pose: Any, ctx: DistributionContext, **kw: Any) -> Any:
    """distribute through its full path: explicit bounds (equal to the robot's) bypass the
    lean entry."""
    return distribute(robot, pose, t_min=robot.t_min, t_max=robot.t_max, context=ctx, **kw)


@pytest.mark.parametrize(("name", "model"), [("rowc", "I"), ("romp", "I"), ("romp", "II")])
@pytest.mark.parametrize("method", ["barycenter", "sotda_corners", Method.INTERMEDIATE])
def test_lean_entry_equals_full_path(name: str, model: str, method: Any) -> None:
    robot = preset(name)
    rng = np.random.default_rng(3)
    ca, cb = DistributionContext(robot), DistributionContext(robot)
    home = np.asarray(robot.home_pose, dtype=float)
    forms = [
        {},
        {"external_wrench": [0, 12, 0, 0, 0, 0]},  # ints mixed into a float request
        {"controller_force": np.array([1.0, 0.0, -2.0, 0.0, 0.1, 0.0])},
        {"external_wrench": (1.0, 2.0, 3.0, 0.0, 0.0, 0.0), "controller_force": [0.0] * 6},
        {"wrench": [0.0, 5.0, -150.0, 0.0, 0.0, 0.0], "controller_force": [1.0] * 6},
    ]
    for i in range(15):
        X = home + np.concatenate([rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.04, 0.04, 3)])
        pose: Any = [X.tolist(), X, X.astype(np.float32).astype(float)[::1]][i % 3]
        kw = dict(forms[i % len(forms)], method=method, nu=0.3, direction=DIRECTION, model=model)
        a = distribute(robot, pose, context=ca, **kw)
        b = full_path(robot, pose, cb, **kw)
        assert exact(snapshot(a)) == exact(snapshot(b))
        assert (ca.previous is None) == (cb.previous is None)
        if ca.previous is not None:
            assert np.array_equal(ca.previous, cb.previous)


BAD: list[dict[str, Any]] = [
    {"pose": [np.nan, 0.3, 0.6, 0, 0, 0]},
    {"pose": [1.0, 0.3, np.inf, 0, 0, 0]},
    {"pose": [1e10, 0.3, 0.6, 0, 0, 0]},
    {"pose": [1.0, 0.3, 0.6, 0, 0]},
    {"pose": np.ones((6, 1))},
    {"pose": "abcdef"},
    {"pose": None},
    {"external_wrench": [0, np.nan, 0, 0, 0, 0]},
    {
        "external_wrench": np.array([0, np.nan, 0, 0, 0, 0]),
        "pose": np.array([1.0, 0.3, 0.6, 0, 0, 0]),
    },
    {"external_wrench": np.zeros(6), "pose": np.array(["x"] * 6)},
    {"external_wrench": [0, 0, 0, 0, 0, 0, 0]},
    {"controller_force": [2e9, 0, 0, 0, 0, 0]},
    {"wrench": [0, 0, -np.inf, 0, 0, 0]},
    {"method": "intermediate", "nu": 1.5},
    {"method": "sotda_corners", "direction": (0, 0, 0, 0, 0, 0)},
    {"method": "sotda_corners", "direction": (0, 0, 0, 0, 0, 0), "pose": [np.nan] * 6},
    {"method": "no_such_method"},
    {"model": "III"},
]


@pytest.mark.parametrize("bad", BAD)
def test_bad_input_raises_as_the_full_path(bad: dict[str, Any]) -> None:
    robot = preset("rowc")
    kw: dict[str, Any] = {"method": "barycenter", "pose": [1.0, 0.35, 0.59, 0, 0, 0]}
    kw.update(bad)
    pose = kw.pop("pose")
    with pytest.raises(CdprError) as lean:
        distribute(robot, pose, context=DistributionContext(robot), **kw)
    with pytest.raises(CdprError) as full:
        full_path(robot, pose, DistributionContext(robot), **kw)
    assert type(lean.value) is type(full.value)
    assert str(lean.value) == str(full.value)
    assert getattr(lean.value, "field", None) == getattr(full.value, "field", None)


def test_results_do_not_share_buffers_with_the_next_call() -> None:
    robot = preset("rowc")
    ctx = DistributionContext(robot)
    first = distribute(
        robot,
        [1.0, 0.35, 0.59, 0, 0, 0],
        external_wrench=[0, 30, 0, 0, 0, 0],
        method="intermediate",
        nu=0.5,
        context=ctx,
    )
    kept = exact(snapshot(first))
    distribute(
        robot,
        [2.0, 0.3, 0.9, 0.05, 0, 0],
        external_wrench=[5, 0, 0, 0, 0, 0],
        method="intermediate",
        nu=0.5,
        context=ctx,
    )
    assert exact(snapshot(first)) == kept  # details are built now, from the first call's record


def test_stream_result_has_named_fields() -> None:
    robot = preset("rowc")
    r = StreamSolver(robot, DistributionContext(robot)).solve(
        [1.0, 0.35, 0.59, 0, 0, 0], None, None, Method.BARYCENTER, 0.0, DIRECTION, "I"
    )
    assert isinstance(r, StreamResult)
    assert (
        r.tensions,
        r.motor_torques,
        r.status,
        r.feasible,
        r.action,
        r.diagnostic_tensions,
    ) == tuple(r)
    assert r.tensions is not None
    assert (r.status, r.action, len(r.tensions)) == ("feasible", "none", robot.m)


@pytest.mark.parametrize(("name", "model"), [("rowc", "I"), ("romp", "II")])
def test_a_control_loop_keeps_every_result(name: str, model: str) -> None:
    """Many calls on one context (from the second on, the compiled entry point is called
    directly): each result equals the full path's, and stays so after the later calls, its
    details built then or at once (no buffer of the context is shared with a result)."""
    robot = preset(name)
    ctx, ref = DistributionContext(robot), DistributionContext(robot)
    home = np.asarray(robot.home_pose, dtype=float)
    rng = np.random.default_rng(7)
    kept = []
    for i in range(12):
        X = home + np.concatenate([rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.04, 0.04, 3)])
        w = np.array([0.0, 5.0 * i, 0.0, 0.0, 0.0, 0.0])
        kw: dict[str, Any] = {"external_wrench": w, "method": "barycenter", "model": model}
        d = distribute(robot, X, context=ctx, **kw)
        expected = exact(snapshot(full_path(robot, X, ref, **kw)))
        if i % 2:  # the others' details are built at the end, from their own records
            assert exact(snapshot(d)) == expected
        kept.append((d, expected))
    assert any(e is not None for e in ctx.kernel_data._direct)  # type: ignore[attr-defined]
    for d, snap in kept:
        assert exact(snapshot(d)) == snap


def test_a_kernel_result_behaves_as_any_distribution() -> None:
    """The fields read from the output record on first access are there for every way of
    reading a dataclass: attributes, dataclasses.replace / asdict, repr, pickle, copy."""
    import copy
    import dataclasses
    import pickle

    from solvers.tension.kernel.polygon import KernelDistribution
    from solvers.tension.result import Distribution

    robot = preset("rowc")
    kw: dict[str, Any] = {
        "external_wrench": [0, 30, 0, 0, 0, 0],
        "method": "intermediate",
        "nu": 0.5,
    }
    X = [1.2, 0.35, 0.59, 0.0, 0.0, 0.0]
    d = distribute(robot, X, context=DistributionContext(robot), **kw)
    assert type(d) is KernelDistribution
    assert "details" not in d.__dict__
    expected = exact(snapshot(full_path(robot, X, DistributionContext(robot), **kw)))
    for other in (
        pickle.loads(pickle.dumps(d)),
        copy.copy(d),
        copy.deepcopy(d),
        dataclasses.replace(d),
        d,
    ):
        assert exact(snapshot(other)) == expected
    plain = dataclasses.replace(d, message="x")
    assert isinstance(plain, Distribution)
    assert plain.message == "x"
    assert np.array_equal(plain.motor_torques, d.motor_torques)
    assert set(dataclasses.asdict(d)) == {f.name for f in dataclasses.fields(Distribution)}
    assert "residual=" in repr(d)
    assert not hasattr(d, "no_such_field")
    with pytest.raises(AttributeError):
        d.no_such_field  # noqa: B018
