"""Lean stream solver (solvers.tension.kernel.stream) == distribute, value for value."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from models.presets import preset
from solvers.tension import DistributionContext, Method, distribute, warmup
from solvers.tension.kernel.stream import StreamSolver, result_of

FAST = [Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE]
DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def same(a: Any, b: Any) -> bool:
    """Both None, or equal arrays."""
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b))


@pytest.mark.parametrize(("name", "model"), [("rowc", "I"), ("romp", "I"), ("romp", "II")])
@pytest.mark.parametrize("method", FAST)
def test_lean_path_matches_distribute(name: str, model: str, method: Method) -> None:
    robot = preset(name)
    rng = np.random.default_rng(7)
    ctx_a, ctx_b = DistributionContext(robot), DistributionContext(robot)
    lean = StreamSolver(robot, ctx_b)
    home = np.asarray(robot.home_pose, dtype=float)
    span = 0.05 * (robot.frame_box[1] - robot.frame_box[0])
    handled = 0
    for i in range(40):
        X = home + np.concatenate([rng.uniform(-1, 1, 3) * span, rng.uniform(-0.05, 0.05, 3)])
        we = rng.normal(0.0, 20.0, 6).tolist() if i % 2 else None
        fc = rng.normal(0.0, 5.0, 6).tolist() if i % 3 == 0 else None
        ref = distribute(
            robot,
            X,
            external_wrench=we,
            controller_force=fc,
            method=method,
            nu=0.5,
            direction=DIRECTION,
            model=model,
            context=ctx_a,
        )
        r = lean.solve(X.tolist(), we, fc, method, 0.5, DIRECTION, model)
        if r is None:  # fallback: the caller uses distribute on the same context
            distribute(
                robot,
                X,
                external_wrench=we,
                controller_force=fc,
                method=method,
                nu=0.5,
                direction=DIRECTION,
                model=model,
                context=ctx_b,
            )
            continue
        handled += 1
        t, tq, status, feasible, action, diagnostic = r
        assert same(t, ref.command_tensions)  # the reply rule: None unless applicable
        assert same(tq, ref.command_motor_torques)
        assert same(diagnostic, ref.diagnostic_tensions)
        assert status == ref.status.value
        assert feasible == ref.feasible
        assert action == ref.action
        if ctx_a.previous is None:
            assert ctx_b.previous is None
        else:
            assert np.array_equal(ctx_a.previous, ctx_b.previous)
    assert handled >= 30


def test_lean_path_declines_what_it_does_not_cover() -> None:
    robot = preset("rowc")
    X = np.asarray(robot.home_pose, dtype=float).tolist()
    assert (
        StreamSolver(robot, DistributionContext(robot)).solve(
            X, None, None, Method.QP_MIN_NORM, 0.0, DIRECTION, "I"
        )
        is None
    )
    ctx = DistributionContext(robot, max_step=1.0)
    lean = StreamSolver(robot, ctx)
    assert lean.solve(X, None, None, Method.BARYCENTER, 0.0, DIRECTION, "I") is not None
    assert lean.solve(X, None, None, Method.BARYCENTER, 0.0, DIRECTION, "I") is None  # rate limit
    infeasible = StreamSolver(robot, DistributionContext(robot)).solve(
        X, [0, 5000, 0, 0, 0, 0], None, Method.BARYCENTER, 0.0, DIRECTION, "I"
    )
    full = distribute(
        robot,
        X,
        external_wrench=[0, 5000, 0, 0, 0, 0],
        method="barycenter",
        context=DistributionContext(robot),
    )
    assert infeasible == result_of(full)  # empty polygon: answered here, as distribute does


def test_prepared_session_follows_its_arguments_and_the_context() -> None:
    """What a stream prepares once (plan, probe) follows the arguments it is handed: other
    method / ν / direction / model objects give distribute's answer for those; a context
    switched to another SOTDA form or to rate limiting after the first call is declined."""
    robot = preset("romp")
    X = np.asarray(robot.home_pose, dtype=float).tolist()
    ctx_a, ctx_b = DistributionContext(robot), DistributionContext(robot)
    lean = StreamSolver(robot, ctx_b)
    calls = [
        (Method.INTERMEDIATE, 0.5, DIRECTION, "I"),
        (Method.INTERMEDIATE, 0.25, DIRECTION, "I"),
        (Method.SOTDA_CORNERS, 0.25, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "I"),
        ("barycenter", 0, [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], "II"),
        (Method.INTERMEDIATE, 0.5, DIRECTION, "II"),
    ]
    for method, nu, direction, model in calls * 2:
        ref = distribute(
            robot, X, method=method, nu=nu, direction=direction, model=model, context=ctx_a
        )
        r = lean.solve(X, None, None, method, nu, direction, model)
        assert r is not None
        assert same(r.tensions, ref.command_tensions)
        assert (r.status, r.action) == (ref.status.value, ref.action)
    moved = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]  # a list changed in place between two calls
    seen = []
    for axis in (1, 0, 2):
        moved[:3] = [0.0, 0.0, 0.0]
        moved[axis] = 1.0
        ref = distribute(robot, X, method="sotda_corners", direction=moved, context=ctx_a)
        r = lean.solve(X, None, None, "sotda_corners", 0.0, moved, "I")
        assert r is not None
        assert r.tensions is not None
        assert np.array_equal(r.tensions, ref.tensions)
        seen.append(tuple(r.tensions))
    assert len(set(seen)) > 1  # the directions choose different corners here
    assert lean.solve(X, None, None, Method.SOTDA_CORNERS, 0.5, (0.0,) * 6, "I") is None
    assert lean.solve(X, None, None, Method.INTERMEDIATE, 1.5, DIRECTION, "I") is None
    ctx_b.so_form = "exact"
    assert lean.solve(X, None, None, Method.INTERMEDIATE, 0.5, DIRECTION, "I") is None
    assert lean.solve(X, None, None, Method.BARYCENTER, 0.5, DIRECTION, "I") is not None
    ctx_b.max_step = 1.0  # rate limited from now on (previous tensions exist)
    assert lean.solve(X, None, None, Method.BARYCENTER, 0.5, DIRECTION, "I") is None
