"""Point-to-point jerk-limited motion (ruckig position interface) on the pose coordinates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Ruckig
from ruckig import Trajectory as RuckigTrajectory

from models.errors import InvalidInputError
from models.presets import preset
from models.rotation import euler_rates_to_omega_matrix
from solvers.trajectory import (
    Limits,
    MotionState,
    TrajectoryStatus,
    plan_point_to_point,
    sample,
)
from solvers.trajectory._ruckig import extract_profile

ROMP = preset("romp")
LIM = Limits.uniform(
    0.5, 1.0, 10.0, max_angular_velocity=0.2, max_angular_acceleration=0.5, max_angular_jerk=5.0
)
TOL = 1e-8  # ruckig's own tolerances are ~1e-12 relative; allow for the Euler/ω mapping


def _check_limits(X, Xd, Xdd, Xddd, lim: Limits) -> None:
    assert (np.abs(Xd) <= lim.max_velocity * (1 + 1e-9) + TOL).all()
    assert (np.abs(Xdd) <= lim.max_acceleration * (1 + 1e-9) + TOL).all()
    assert (np.abs(Xddd) <= lim.max_jerk * (1 + 1e-9) + TOL).all()


def test_reaches_target_at_rest_and_respects_limits() -> None:
    start = MotionState(
        np.array([0.0, -0.12, 1.5, 0.0, 0.0, 0.0]),
        np.array([0.1, 0.0, -0.05, 0.0, 0.02, 0.0]),
        np.array([0.0, 0.2, 0.0, 0.05, 0.0, 0.0]),
    )
    target = np.array([0.6, 0.5, 1.2, 0.05, -0.03, 0.1])
    traj = plan_point_to_point(ROMP, start, target, LIM)
    assert traj.status is TrajectoryStatus.OK
    t = np.linspace(0.0, traj.duration, 4001)
    X, Xd, Xdd, Xddd = traj.euler_derivatives(t)
    np.testing.assert_allclose(X[-1], target, atol=1e-9)
    np.testing.assert_allclose(Xd[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(Xdd[-1], 0.0, atol=1e-9)
    _check_limits(X, Xd, Xdd, Xddd, LIM)
    # the initial state is honoured, incl. ω -> Euler rates
    s = sample(ROMP, traj, times=np.array([0.0]), feasibility=False)
    np.testing.assert_allclose(s.twist[0], start.twist, atol=1e-12)
    np.testing.assert_allclose(s.acceleration[0], start.acceleration, atol=1e-12)


def test_profile_extraction_matches_ruckig_at_time() -> None:
    """The numpy evaluation of the copied profiles equals ruckig's own at_time."""
    inp = InputParameter(3)
    inp.current_position = [0.0, 0.0, 0.5]
    inp.current_velocity = [0.6, 0.0, -0.2]  # above max_velocity: exercises the brake profile
    inp.current_acceleration = [0.0, 0.3, 0.0]
    inp.target_position = [1.0, -0.5, 0.2]
    inp.max_velocity = [0.4, 0.5, 0.5]
    inp.max_acceleration = [1.0, 1.0, 2.0]
    inp.max_jerk = [5.0, 4.0, 6.0]
    tr = RuckigTrajectory(3)
    Ruckig(3).calculate(inp, tr)
    prof = extract_profile(tr)
    t = np.linspace(0.0, tr.duration + 0.3, 777)
    p, v, a, _ = prof.evaluate(t)
    for k, tk in enumerate(t):
        rp, rv, ra = tr.at_time(min(tk, tr.duration))
        np.testing.assert_allclose(p[k], rp, atol=1e-10)
        np.testing.assert_allclose(v[k], rv, atol=1e-10)
        np.testing.assert_allclose(a[k], ra, atol=1e-10)


def test_continuity_position_velocity_acceleration() -> None:
    traj = plan_point_to_point(
        ROMP, np.array([0.0, 0.0, 1.0, 0, 0, 0]), [1.0, 1.5, 1.6, 0.1, 0.1, -0.1], LIM
    )
    h = 1e-7
    for t0 in traj.profile.starts.ravel():
        if not 0 < t0 < traj.duration:
            continue
        before = traj.euler_derivatives(np.array([t0 - h]))
        after = traj.euler_derivatives(np.array([t0 + h]))
        for b, a, scale in zip(before[:3], after[:3], (1e-6, 1e-5, 1e-5)):
            assert np.abs(b - a).max() < scale


def test_angular_twist_is_E_times_euler_rates() -> None:
    traj = plan_point_to_point(
        ROMP, np.array([0.0, 0.0, 1.2, 0.1, -0.2, 0.3]), [0.2, 0.1, 1.3, -0.1, 0.2, 0.0], LIM
    )
    t = np.linspace(0, traj.duration, 50)
    s = sample(ROMP, traj, times=t, feasibility=False)
    for k in range(t.size):
        E = euler_rates_to_omega_matrix(s.pose[k, 3:])
        np.testing.assert_allclose(s.twist[k, 3:], E @ s.euler_rates[k, 3:], atol=1e-12)
    # ω̇ is the time derivative of ω (central differences)
    h = 1e-5
    tm = t[1:-1]
    sp = sample(ROMP, traj, times=tm + h, feasibility=False)
    sm = sample(ROMP, traj, times=tm - h, feasibility=False)
    sc = sample(ROMP, traj, times=tm, feasibility=False)
    np.testing.assert_allclose((sp.twist - sm.twist) / (2 * h), sc.acceleration, atol=1e-5)
    np.testing.assert_allclose((sp.acceleration - sm.acceleration) / (2 * h), sc.jerk, atol=1e-3)


@settings(max_examples=20, deadline=None)
@given(
    start=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    goal=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    v0=st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
)
def test_property_limits_hold_at_every_sample(start, goal, v0) -> None:
    """From any in-limit state to any target, every 2 ms sample respects v/a/j limits."""
    p0 = np.array([start[0], start[1], 1.2 + start[2], 0, 0, 0])
    traj = plan_point_to_point(
        ROMP,
        MotionState(p0, np.r_[v0, 0, 0, 0]),
        np.array([goal[0], goal[1], 1.2 + goal[2], 0, 0, 0]),
        LIM,
    )
    assert traj.ok
    X, Xd, Xdd, Xddd = traj.euler_derivatives(np.arange(0, traj.duration, 0.002))
    _check_limits(X, Xd, Xdd, Xddd, LIM)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"target": [np.nan, 0, 1, 0, 0, 0]}, "target"),
        ({"target": [0, 0, 9.0, 0, 0, 0]}, "target"),  # above the frame
        ({"target": [0, 0, 1.0]}, "target"),
        ({"limits": Limits(np.zeros(6), np.ones(6), np.ones(6))}, "limits.max_velocity"),
        (
            {"limits": {"max_velocity": 1.0, "max_acceleration": -1.0, "max_jerk": 1.0}},
            "limits.max_acceleration",
        ),
        ({"current": [0, 0, np.inf, 0, 0, 0]}, "current.pose"),
    ],
)
def test_invalid_requests_raise_with_field(kwargs, field) -> None:
    args = {
        "current": np.array([0.0, 0.0, 1.0, 0, 0, 0]),
        "target": [0.1, 0, 1, 0, 0, 0],
        "limits": LIM,
    }
    args.update(kwargs)
    with pytest.raises(InvalidInputError) as err:
        plan_point_to_point(ROMP, args["current"], args["target"], args["limits"])
    assert err.value.field == field


def test_limits_uniform_and_of() -> None:
    lim = Limits.of(1.0, 2.0, [1, 2, 3, 4, 5, 6])
    assert lim.max_velocity.shape == (6,)
    np.testing.assert_array_equal(lim.max_jerk, [1, 2, 3, 4, 5, 6])
    with pytest.raises(InvalidInputError):
        Limits.of(1.0, 2.0, [1, 2, 3])


def test_ruckig_results_map_to_statuses() -> None:
    from ruckig import Result

    from solvers.trajectory._ruckig import map_result

    assert map_result(Result.Working) is TrajectoryStatus.OK
    assert map_result(Result.Finished) is TrajectoryStatus.OK
    assert map_result(Result.ErrorInvalidInput) is TrajectoryStatus.INVALID_INPUT
    assert map_result(Result.ErrorPositionalLimits) is TrajectoryStatus.POSITION_LIMITS
    assert map_result(Result.ErrorExecutionTimeCalculation) is TrajectoryStatus.EXECUTION_TIME
    assert map_result(Result.ErrorSynchronizationCalculation) is TrajectoryStatus.SYNCHRONIZATION
    assert map_result(Result.Error) is TrajectoryStatus.ERROR


def test_ruckig_failure_is_a_status_not_an_exception() -> None:
    """A current velocity ruckig rejects (here: beyond ruckig's numeric range) gives a
    Trajectory with a non-OK status that holds the current pose."""
    start = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([1e12, 0, 0, 0, 0, 0]))
    traj = plan_point_to_point(ROMP, start, [0.1, 0, 1, 0, 0, 0], LIM)
    if traj.ok:  # pragma: no cover - depends on the ruckig build
        pytest.skip("this ruckig build plans from that state")
    assert traj.duration == 0.0
    np.testing.assert_allclose(traj.pose(np.array([0.0, 1.0]))[:, :3], [[0, 0, 1]] * 2)
