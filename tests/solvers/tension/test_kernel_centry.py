"""The kernel's C entry (solvers.tension.kernel.centry, ``_entry.c``) answers exactly what the
Python entry answers: ``distribute`` behind its C front door against the Python lean entry,
and a StreamSolver's C ``solve`` against its Python ``solve``, bit for bit on every field
(details included), for feasible, infeasible, degenerate and unstable cycles on both
robots and models; the calls the C entry hands on (other keywords, shapes, types, rate
limits, overridden bounds, bad arguments) get the Python entry's answers and errors."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import types
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError, UnsupportedError
from models.presets import preset
from solvers.tension import DistributionContext, distribute, warmup
from solvers.tension.dispatch import _finish_outcome
from solvers.tension.kernel import centry
from solvers.tension.kernel.lean import distribute_lean
from solvers.tension.kernel.stream import StreamSolver
from solvers.tension.result import Distribution
from tests.solvers.tension.kernel_golden import exact, snapshot

pytestmark = pytest.mark.skipif(
    not centry.available(), reason="the C entry is not built (no C compiler at install)"
)

DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
ROBOTS = {"rowc": preset("rowc"), "romp": preset("romp")}
METHODS = ("barycenter", "sotda_corners", "intermediate")


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def python_distribute(robot: Any, pose: Any, ctx: DistributionContext, **kw: Any) -> Any:
    """The same call through the Python entry only (distribute_lean, then the full path)."""
    args = {
        "wrench": None,
        "external_wrench": None,
        "controller_force": None,
        "method": "barycenter",
        "nu": 0.0,
        "direction": DIRECTION,
        "model": "I",
    } | kw
    lean = distribute_lean(
        robot,
        pose,
        args["wrench"],
        args["external_wrench"],
        args["controller_force"],
        args["method"],
        args["nu"],
        args["direction"],
        args["model"],
        ctx,
    )
    if isinstance(lean, Distribution):
        return lean
    return _finish_outcome(robot, pose, lean, context=ctx, **args)


def answers(fn: Any, *args: Any, **kw: Any) -> Any:
    """The exact snapshot of fn(*args, **kw)'s answer (a Distribution, a stream reply or
    None), or its error's type and message."""
    try:
        r = fn(*args, **kw)
    except (InvalidInputError, UnsupportedError, ValueError, TypeError) as exc:
        return (type(exc).__name__, str(exc))
    if isinstance(r, Distribution):
        return exact(snapshot(r))
    return None if r is None else (type(r).__name__, exact(list(r)))


def test_the_c_entry_is_in_front() -> None:
    assert type(distribute).__name__ == "Front"
    assert distribute.__name__ == "distribute"
    assert "Cable tensions" in (distribute.__doc__ or "")
    assert pickle.loads(pickle.dumps(distribute)) is distribute
    solver = StreamSolver(ROBOTS["rowc"], DistributionContext(ROBOTS["rowc"]))
    assert type(solver.solve).__name__ == "StreamFront"


def test_python_entry_when_switched_off() -> None:
    code = (
        "from solvers.tension import distribute; from solvers.tension.kernel import centry;"
        "print(centry.available(), type(distribute).__name__)"
    )
    env = dict(os.environ, CDPR_KERNEL_ENTRY="python")
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["False", "function"]


def _pose(robot_name: str, u: float, v: float, w: float) -> np.ndarray:
    """A pose across (and beyond) the robot's workspace: u, v, w ∈ [0, 1]."""
    if robot_name == "rowc":
        return np.array([0.2 + 2.6 * u, 0.05 + 0.6 * v, 0.2 + 0.8 * w, 0.0, 0.0, 0.1 * (u - v)])
    return np.array([-2.0 + 4.0 * u, -1.5 + 3.0 * v, 0.5 + 2.5 * w, 0.05 * (v - w), 0.0, 0.0])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    robot_name=st.sampled_from(sorted(ROBOTS)),
    model=st.sampled_from(("I", "II")),
    method=st.sampled_from(METHODS),
    u=st.floats(0.0, 1.0),
    v=st.floats(0.0, 1.0),
    w=st.floats(0.0, 1.0),
    force=st.floats(-200.0, 200.0),
    nu=st.sampled_from((0.0, 0.5, 0.9, 0)),
    gravity=st.booleans(),
)
def test_distribute_matches_the_python_entry(
    robot_name: str,
    model: str,
    method: str,
    u: float,
    v: float,
    w: float,
    force: float,
    nu: float,
    gravity: bool,
) -> None:
    robot = ROBOTS[robot_name]
    X = _pose(robot_name, u, v, w)
    part = np.array([0.0, force, 0.1 * force, 0.0, 0.0, 0.0])
    kw: dict[str, Any] = {"method": method, "nu": nu, "model": model, "direction": DIRECTION}
    if gravity:
        kw["external_wrench"] = part
    else:
        kw["wrench"] = part - np.array([0.0, 0.0, robot.platform.mass * 9.81, 0.0, 0.0, 0.0])
    c_ctx, py_ctx = DistributionContext(robot), DistributionContext(robot)
    home = robot.home_pose.astype(float)
    # a first call of the stream's kind: the C state made, its kernel cfunc and the probe of
    # the direction cached (the C entry hands a first call of a new direction on)
    distribute(robot, home, context=c_ctx, **kw)
    python_distribute(robot, home, py_ctx, **kw)
    served = c_ctx.kernel_data.c_entry.served()
    for k in range(2):  # a first call, then one with the context's previous tensions
        got = answers(distribute, robot, X, context=c_ctx, **kw)
        assert c_ctx.kernel_data.c_entry.served() == served + k + 1  # the C entry ran it
        want = answers(python_distribute, robot, X, py_ctx, **kw)
        assert got == want
        assert exact(c_ctx.previous.tolist() if c_ctx.previous is not None else None) == exact(
            py_ctx.previous.tolist() if py_ctx.previous is not None else None
        )


def _handed_on_cases(robot: Any) -> list[dict[str, Any]]:
    X = robot.home_pose.astype(float)
    w = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    return [
        {"pose": X.tolist(), "external_wrench": w},  # a list pose
        {"pose": X.astype(np.float32), "external_wrench": w},  # another dtype
        {"pose": X[::1].repeat(2)[::2], "external_wrench": w},  # a strided pose
        {"pose": X, "external_wrench": w.tolist()},
        {"pose": X, "external_wrench": w, "controller_force": w * 0.1},
        {"pose": X, "external_wrench": w, "method": "intermediate", "nu": 1.5},
        {"pose": X, "external_wrench": w, "method": "intermediate", "nu": True},
        {"pose": X, "external_wrench": w, "method": "qp_min_norm"},
        {"pose": X, "external_wrench": w, "method": "no_such_method"},
        {"pose": X, "external_wrench": w, "method": "sotda_corners", "direction": [0, 2, 0, 0, 0]},
        {"pose": X, "external_wrench": w, "method": "sotda_corners", "direction": (0,) * 6},
        {
            "pose": X,
            "external_wrench": w,
            "method": "sotda_corners",
            "direction": [0, 2, 0, 0, 0, 0],
        },
        {"pose": X, "external_wrench": w, "model": "III"},
        {"pose": X, "external_wrench": w, "t_max": 5000.0},
        {"pose": X, "external_wrench": w, "twist": np.zeros(6), "acceleration": np.zeros(6)},
        {"pose": X + np.array([0, 0, 0, 0, 0, np.nan]), "external_wrench": w},
        {"pose": X, "external_wrench": w * 1e30},
        {"pose": X[:3], "external_wrench": w},
    ]


@pytest.mark.parametrize("robot_name", sorted(ROBOTS))
def test_handed_on_calls_answer_as_the_python_entry(robot_name: str) -> None:
    robot = ROBOTS[robot_name]
    for case in _handed_on_cases(robot):
        kw = dict(case)
        pose = kw.pop("pose")
        extra = {k: kw.pop(k) for k in ("t_max", "twist", "acceleration") if k in kw}
        c_ctx, py_ctx = DistributionContext(robot), DistributionContext(robot)
        got = answers(distribute, robot, pose, context=c_ctx, **kw, **extra)
        if extra:  # the full path alone: the Python function is the reference
            want = answers(distribute.__wrapped__, robot, pose, context=py_ctx, **kw, **extra)
        else:
            want = answers(python_distribute, robot, pose, py_ctx, **kw)
        assert got == want, case


def test_rate_limited_and_other_contexts_take_the_python_entry() -> None:
    robot = ROBOTS["rowc"]
    X = robot.home_pose.astype(float)
    w = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    for make in (
        lambda: DistributionContext(robot, max_step=5.0),
        lambda: DistributionContext(robot, max_deviation=1.0),
        lambda: DistributionContext(robot, so_form="exact"),
        lambda: DistributionContext(robot, use_kernel=False),
    ):
        c_ctx, py_ctx = make(), make()
        for k in range(3):
            Xk = X + np.array([0.02 * k, 0.0, 0.0, 0.0, 0.0, 0.0])
            kw = {"external_wrench": w, "method": "intermediate", "nu": 0.5}
            got = answers(distribute, robot, Xk, context=c_ctx, **kw)
            want = answers(python_distribute, robot, Xk, py_ctx, **kw)
            assert got == want


def test_another_robot_on_the_context_is_refused_as_before() -> None:
    ctx = DistributionContext(ROBOTS["rowc"])
    X = ROBOTS["romp"].home_pose.astype(float)
    got = answers(distribute, ROBOTS["romp"], X, context=ctx)
    want = answers(distribute.__wrapped__, ROBOTS["romp"], X, context=ctx)
    assert got == want
    assert got[0] == "InvalidInputError"


def test_kept_results_keep_their_numbers() -> None:
    robot = ROBOTS["romp"]
    ctx = DistributionContext(robot)
    kept = []
    for k in range(8):  # more results kept than a plan has records
        X = robot.home_pose.astype(float) + np.array([0.05 * k, 0.0, 0.0, 0.0, 0.0, 0.0])
        d = distribute(robot, X, method="intermediate", nu=0.5, model="II", context=ctx)
        kept.append((d, exact(snapshot(d))))
    for d, seen in kept:
        assert exact(snapshot(d)) == seen
    assert len({id(d.tensions.base) for d, _ in kept}) == len(kept)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    robot_name=st.sampled_from(sorted(ROBOTS)),
    model=st.sampled_from(("I", "II")),
    method=st.sampled_from(METHODS),
    poses=st.lists(
        st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
        min_size=1,
        max_size=6,
    ),
    force=st.floats(-300.0, 300.0),
    as_tuple=st.booleans(),
)
def test_stream_solver_matches_its_python_solve(
    robot_name: str,
    model: str,
    method: str,
    poses: list[tuple[float, float, float]],
    force: float,
    as_tuple: bool,
) -> None:
    robot = ROBOTS[robot_name]
    c_solver = StreamSolver(robot, DistributionContext(robot))
    py_solver = StreamSolver(robot, DistributionContext(robot))
    py_solve = types.MethodType(StreamSolver.solve, py_solver)
    nu = 0.5
    wrench: Any = [0.0, force, 0.0, 0.0, 0.0, 1]
    first = _pose(robot_name, 0.5, 0.5, 0.5).tolist()  # the stream's first message: prepared
    c_solver.solve(first, wrench, None, method, nu, DIRECTION, model)
    py_solve(first, wrench, None, method, nu, DIRECTION, model)
    served = c_solver.context.kernel_data.c_entry.served()
    for k, (u, v, w) in enumerate(poses):
        pose: Any = _pose(robot_name, u, v, w).tolist()
        if as_tuple:
            pose, wrench = tuple(pose), tuple(wrench)
        args = (pose, wrench, None, method, nu, DIRECTION, model)
        got, want = answers(c_solver.solve, *args), answers(py_solve, *args)
        assert got == want
        assert c_solver.context.kernel_data.c_entry.served() == served + k + 1
        prev = c_solver.context.previous, py_solver.context.previous
        assert exact(None if prev[0] is None else prev[0].tolist()) == exact(
            None if prev[1] is None else prev[1].tolist()
        )


def test_stream_solver_hands_on_what_it_does_not_take() -> None:
    robot = ROBOTS["rowc"]
    X = robot.home_pose.astype(float).tolist()
    w = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    c_solver = StreamSolver(robot, DistributionContext(robot))
    py_solver = StreamSolver(robot, DistributionContext(robot))
    py_solve = types.MethodType(StreamSolver.solve, py_solver)
    for args in (
        (X, w, None, "intermediate", 0.5, DIRECTION, "I"),
        (np.array(X), w, None, "intermediate", 0.5, DIRECTION, "I"),  # an array pose
        (X, w, w, "intermediate", 0.5, DIRECTION, "I"),  # a controller force
        (X, w, None, "intermediate", 0.5, list(DIRECTION), "I"),  # a list direction
        (X, w, None, "qp_min_norm", 0.5, DIRECTION, "I"),  # not a kernel method
        (X, w, None, "intermediate", 1.5, DIRECTION, "I"),  # ν out of range
        (X[:5], w, None, "intermediate", 0.5, DIRECTION, "I"),  # 5 numbers
        ([*X[:5], "1"], w, None, "intermediate", 0.5, DIRECTION, "I"),  # a string
        (X, w, None, "barycenter", 0, DIRECTION, "II"),
    ):
        got, want = answers(c_solver.solve, *args), answers(py_solve, *args)
        assert got == want, args


def test_a_context_changed_between_calls_is_read_again() -> None:
    """The C gate's reads of a context stand only while it is unchanged: a rate limit, the
    SOTDA form, the bounds or the kernel switch set between calls take effect at the next
    call, as in the Python entry (the same changes on a second context)."""
    robot = ROBOTS["rowc"]
    X = robot.home_pose.astype(float)
    w = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])
    c_ctx, py_ctx = DistributionContext(robot), DistributionContext(robot)
    t_min = c_ctx.t_min
    changes: dict[int, tuple[str, Any]] = {
        3: ("max_step", 5.0),
        5: ("max_step", None),
        7: ("so_form", "exact"),
        9: ("so_form", "corners"),
        11: ("t_min", t_min + 20.0),
        13: ("t_min", t_min),
        15: ("use_kernel", False),
        17: ("use_kernel", True),
    }
    served = []
    for k in range(19):
        if k in changes:
            for ctx in (c_ctx, py_ctx):
                setattr(ctx, *changes[k])
        Xk = X + np.array([0.01 * k, 0.0, 0.0, 0.0, 0.0, 0.0])
        kw = {"external_wrench": w, "method": "intermediate", "nu": 0.5}
        before = c_ctx.kernel_data.c_entry.served() if c_ctx.kernel_data else 0
        got = answers(distribute, robot, Xk, context=c_ctx, **kw)
        assert got == answers(python_distribute, robot, Xk, py_ctx, **kw)
        after = c_ctx.kernel_data.c_entry.served() if c_ctx.kernel_data else 0
        served.append(after - before)
    assert served[3:5] == [0, 0]  # rate limited: the Python entry
    assert served[7:9] == [0, 0]  # the exact SOTDA form: the Python entry
    # the C entry again once the change is undone (the first call sets the context up)
    assert [served[1:3], served[5:7], served[9:11], served[17:]] == [[1, 1]] * 4
