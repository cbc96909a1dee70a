"""Edge atlas: the safety contract of design §9 at every edge, as a property.

Property: for ROMP (models I and II), ROWC and user robots (12 cables; 7, 9 and 10 cables —
redundancy 1, 3, 4, served by the polytope methods; 3-DoF point masses with 4, 5, 6 cables;
one with every anchor at one point, singular everywhere), at poses on and
within 1e-12…1e-6 m of every exit point, at singular poses, outside the frame and with the
whole frame shifted by 1e3…1e6 m, with random cables fixed (t_min = t_max) and extreme but
valid wrenches, every method of ``distribute``, ``distribute_batch`` and ``StreamSolver``

- returns (a watchdog thread fails the test if one call exceeds 10 s: a hang detector under
  load, not a timing test), and
- answers either tensions within the bounds whose residual, recomputed here from an
  independently computed W (differences A − p − R b, or the reference pulley geometry), is
  small, or a status with ``action == "emergency_stop"`` and finite numbers;
- raises nothing but the documented input errors (InvalidInputError / UnsupportedError).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.definition import robot_from_dict
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import cable_geometry, wrench_from_geometry
from models.presets import preset
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix
from solvers.tension import (
    DistributionContext,
    Method,
    Status,
    distribute,
    distribute_batch,
    warmup,
)
from solvers.tension.kernel.stream import StreamSolver
from tests.robots_testlib import FRAME_CORNERS, point_mass_definition
from tests.solvers.tension.tension_helpers import extended_robot
from tests.testlib import call_with_watchdog

HANG_LIMIT = 10.0  # [s] per call; generous: a hang detector on a loaded machine
KERNEL = (Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE)
EXPENSIVE = (Method.SOTDA_GRID, Method.SOTDA_EXACT)  # study forms: one context only
STOP_STATUSES = {
    Status.INFEASIBLE,
    Status.SINGULAR,
    Status.OUT_OF_BOUNDS,
    Status.UNSTABLE,
    Status.SOLVER_ERROR,
    Status.WRENCH_ERROR,
}  # smooth_slack past the border, default threshold 0
DIRECTION = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
SETTINGS = settings(
    max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


@pytest.fixture(scope="module", autouse=True)
def _loaded() -> None:
    """Compile / load the kernels and import cvxpy before the watchdog starts counting."""
    import solvers.tension.reference  # noqa: F401 - imports cvxpy (seconds under load)

    warmup()
    rowc = robots()["rowc"][0]
    distribute(rowc, rowc.home_pose, method="lp_feasibility")


# --- robots ---------------------------------------------------------------------------------
@functools.cache
def robots() -> dict[str, tuple[Robot, str]]:
    """name -> (robot, geometric model)."""
    rowc, romp = preset("rowc"), preset("romp")
    skycam = robot_from_dict(
        {
            "name": "skycam5",
            "dof": 3,
            "kind": "suspended",
            "cables": [
                {"exit_point": c}
                for c in [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3], [2, 1.5, 3.5]]
            ],
            "cable_material": {"young_modulus": 1e11, "cross_section": 1e-6},
            "tension_limits": {"min": 1.0, "max": 500.0},
            "drives": {"winch_radius": 0.05, "gear_ratio": 10},
            "platform": {"mass": 5.0, "box": [0.1, 0.1, 0.1]},
            "reference_poses": {"home": [2.0, 1.5, 1.0, 0, 0, 0]},
        }
    )
    return {
        "rowc": (rowc, "I"),
        "romp-I": (romp, "I"),
        "romp-II": (romp, "II"),
        "user12": (extended_robot(rowc, 12, 5, "user12"), "I"),
        "rowc7": (rowc.without_cable(6), "I"),
        # the polytope methods at redundancy 1, 3, 4 (rigid) and 1, 3 (point mass)
        "user9": (extended_robot(rowc, 9, 6, "user9"), "I"),
        "romp10-II": (extended_robot(romp, 10, 7, "romp10"), "II"),
        "skycam4": (skycam.without_cable(4), "I"),
        "skycam6": (
            robot_from_dict(
                point_mass_definition([*FRAME_CORNERS, [2, 1.5, 3.5], [2, 0, 3.2]], name="skycam6")
            ),
            "I",
        ),
        "skycam5": (skycam, "I"),
        "one-point": (replace(rowc, anchor_points=np.zeros((8, 3)), name="one-point"), "I"),
    }


def shifted(robot: Robot, offset: float) -> Robot:
    """The same robot with the base frame origin moved by −(offset, offset, offset)."""
    if offset == 0.0:
        return robot
    return replace(
        robot,
        exit_points=robot.exit_points + offset,
        frame_box=robot.frame_box + offset,
        name=f"{robot.name}+{offset:g}",
    )


# --- independent checks ---------------------------------------------------------------------
def independent_wrench_matrix(robot: Robot, X: np.ndarray, model: str) -> np.ndarray:
    """W from differences (model I here, model II by the reference pulley geometry)."""
    R = euler_xyz_to_matrix(X[3:])
    b = robot.anchor_points @ R.T
    if model == "II" and robot.has_pulleys:
        W = wrench_from_geometry(cable_geometry(robot, X, "II"))
    else:
        vec = robot.exit_points - X[:3] - b
        with np.errstate(divide="ignore", invalid="ignore"):
            u = vec / np.linalg.norm(vec, axis=1)[:, None]
        W = np.vstack([u.T, np.cross(b, u).T])
    return W[: robot.dof]


def check_answer(
    robot: Robot,
    X: np.ndarray,
    model: str,
    tensions: np.ndarray,
    wrench: Any,
    status: Status,
    action: str,
    lo: np.ndarray,
    hi: np.ndarray,
    offset: float,
) -> None:
    assert np.all(np.isfinite(tensions)), status
    if action == "emergency_stop":
        assert status in STOP_STATUSES
        return
    assert status in (Status.FEASIBLE, Status.DEGENERATE)
    assert np.all(tensions >= lo)  # exactly: applicable answers are clamped into the bounds
    assert np.all(tensions <= hi)
    if wrench is None:
        return
    W = independent_wrench_matrix(robot, X, model)
    assert np.all(np.isfinite(W)), "feasible at a pose where W is undefined"
    w = np.asarray(wrench, dtype=float)[: robot.dof]
    honest = float(np.abs(W @ tensions + w).max())
    scale = (
        1.0
        + float(np.abs(w).max())
        + float(np.abs(W).sum(axis=1).max()) * float(np.abs(tensions).max())
    )
    lmin = float(
        np.linalg.norm(
            robot.exit_points - X[:3] - robot.anchor_points @ euler_xyz_to_matrix(X[3:]).T, axis=1
        ).min()
    )
    geometry = 1e-14 * (10.0 + offset) / max(lmin, 1e-300) * scale
    assert honest <= 1e-7 * scale + geometry, (status, honest, scale)


def watchdog(fn: Callable[[], Any]) -> Any:
    """fn() in a thread; the test fails if it does not return within HANG_LIMIT."""
    return call_with_watchdog(fn, HANG_LIMIT)


def documented(fn: Callable[[], Any]) -> Any:
    """fn() under the watchdog; the documented input errors return None."""
    try:
        return watchdog(fn)
    except (InvalidInputError, UnsupportedError):
        return None


# --- the property ---------------------------------------------------------------------------
def run_everything(
    robot: Robot,
    model: str,
    X: np.ndarray,
    wrench: np.ndarray | None,
    lo: np.ndarray,
    hi: np.ndarray,
    offset: float,
) -> None:
    """Every method through distribute (kernel and reference contexts), distribute_batch
    and StreamSolver; every answer must satisfy :func:`check_answer`."""
    ext = None if wrench is None else wrench.tolist()
    for method in Method:
        for use_kernel in (True,) if method in EXPENSIVE else (True, False):
            ctx = DistributionContext(robot, use_kernel=use_kernel)
            d = documented(
                lambda c=ctx, mt=method: distribute(
                    robot,
                    X,
                    external_wrench=ext,
                    method=mt,
                    nu=0.5,
                    direction=DIRECTION,
                    model=model,
                    t_min=lo,
                    t_max=hi,
                    context=c,
                )
            )
            if d is not None:
                check_answer(
                    robot, X, model, d.tensions, d.wrench, d.status, d.action, lo, hi, offset
                )
                assert (d.command_tensions is None) is (d.action != "none")  # the reply rule
        b = documented(
            lambda mt=method: distribute_batch(
                robot,
                np.array([X, X]),
                external_wrench=ext,
                method=mt,
                nu=0.5,
                direction=DIRECTION,
                model=model,
                t_min=lo,
                t_max=hi,
            )
        )
        if b is not None:
            command = b.command_tensions
            for k in range(2):
                stop = b.status[k] not in (Status.FEASIBLE, Status.DEGENERATE)
                check_answer(
                    robot,
                    X,
                    model,
                    b.tensions[k],
                    None,
                    b.status[k],
                    "emergency_stop" if stop else "none",
                    lo,
                    hi,
                    offset,
                )
                assert bool(np.all(np.isnan(command[k]))) is stop
    if robot.dof == 6 and robot.redundancy == 2:
        ctx = DistributionContext(robot)
        ctx.t_min, ctx.t_max = lo, hi
        lean = StreamSolver(robot, ctx)
        for method in KERNEL:
            r = watchdog(
                lambda mt=method: lean.solve(X.tolist(), ext, None, mt, 0.5, DIRECTION, model)
            )
            if r is not None:
                t, tq, status, feasible, action, diagnostic = r
                assert action == ("none" if feasible else "emergency_stop")
                assert (t is None) is (tq is None) is (not feasible)  # the reply rule
                shown = t if t is not None else diagnostic
                if shown is not None:
                    check_answer(
                        robot,
                        X,
                        model,
                        np.array(shown),
                        None,
                        Status(status),
                        action,
                        lo,
                        hi,
                        offset,
                    )


NAMES = st.sampled_from(list(robots()))
OFFSETS = st.sampled_from([0.0, 0.0, 1e3, 1e4, 1e5, 1e6])
GAPS = st.one_of(st.just(0.0), st.floats(-12.0, -6.0).map(lambda e: 10.0**e))
UNIT = (
    st.tuples(*[st.floats(-1.0, 1.0)] * 3)
    .filter(lambda v: float(np.linalg.norm(v)) > 0.1)
    .map(lambda v: np.array(v) / np.linalg.norm(v))
)
ANGLES = st.tuples(*[st.floats(-0.2, 0.2)] * 3)
WRENCHES = st.one_of(
    st.none(),
    st.tuples(*[st.floats(-1e8, 1e8, allow_subnormal=False)] * 6).map(np.array),
    st.tuples(*[st.floats(-50.0, 50.0)] * 6).map(np.array),
)


def _bounds(robot: Robot, data: st.DataObject) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = robot.t_min.astype(float).copy(), robot.t_max.astype(float).copy()
    fixed = data.draw(st.lists(st.integers(0, robot.m - 1), max_size=robot.m, unique=True))
    for i in fixed:
        lo[i] = hi[i] = data.draw(st.floats(float(lo[i]), float(hi[i])))
    return lo, hi


def _wrench_for(robot: Robot, w: np.ndarray | None) -> np.ndarray | None:
    if w is None or robot.dof == 6:
        return w
    out = w.copy()
    out[3:] = 0.0  # a point mass takes no moment (a non-zero one is an input error)
    return out


@pytest.mark.slow  # long tier (scripts/test.sh)
@SETTINGS
@given(
    name=NAMES,
    cable=st.integers(0, 11),
    gap=GAPS,
    direction=UNIT,
    angles=ANGLES,
    offset=OFFSETS,
    wrench=WRENCHES,
    data=st.data(),
)
def test_poses_at_and_near_exit_points(
    name: str,
    cable: int,
    gap: float,
    direction: np.ndarray,
    angles: tuple[float, ...],
    offset: float,
    wrench: np.ndarray | None,
    data: st.DataObject,
) -> None:
    """An anchor on (gap 0) or 1e-12…1e-6 m from an exit point, anywhere in space."""
    base, model = robots()[name]
    robot = shifted(base, offset)
    i = cable % robot.m
    phi = np.zeros(3) if robot.dof == 3 else np.array(angles)
    R = euler_xyz_to_matrix(phi)
    p = robot.exit_points[i] - R @ robot.anchor_points[i] + gap * direction
    X = np.r_[p, phi]
    lo, hi = _bounds(robot, data)
    run_everything(robot, model, X, _wrench_for(robot, wrench), lo, hi, offset)


@SETTINGS
@given(
    name=NAMES,
    centre=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    reach=st.sampled_from([0.0, 0.3, 2.0, 50.0]),
    angles=ANGLES,
    offset=OFFSETS,
    wrench=WRENCHES,
    data=st.data(),
)
def test_poses_inside_outside_and_far(
    name: str,
    centre: tuple[float, ...],
    reach: float,
    angles: tuple[float, ...],
    offset: float,
    wrench: np.ndarray | None,
    data: st.DataObject,
) -> None:
    """Poses in the frame, outside it (up to 50 frame sizes) and with the frame far away;
    "one-point" is singular at every pose."""
    base, model = robots()[name]
    robot = shifted(base, offset)
    box = robot.frame_box
    mid, half = box.mean(axis=0), 0.5 * (box[1] - box[0]) + 0.1
    p = mid + np.array(centre) * half * (1.0 + reach)
    phi = np.zeros(3) if robot.dof == 3 else np.array(angles)
    X = np.r_[p, phi]
    lo, hi = _bounds(robot, data)
    run_everything(robot, model, X, _wrench_for(robot, wrench), lo, hi, offset)
