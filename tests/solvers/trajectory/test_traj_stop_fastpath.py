"""Fast controlled-stop path: cached ruckig objects, compact (lazy) profiles, list metrics."""

from __future__ import annotations

import pickle
import threading

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from ruckig import ControlInterface, Ruckig, RuckigError, Synchronization
from ruckig import Trajectory as RuckigTrajectory

from models.presets import preset
from solvers.trajectory import (
    CompactPiecewiseJerk,
    MotionState,
    StopStatus,
    _ruckig,
    plan_controlled_stop,
    plan_emergency_stop,
    sample,
)
from solvers.trajectory._euler import body_to_euler_rates
from solvers.trajectory.estop import _stop_metrics
from solvers.trajectory.types import Trajectory, TrajectoryStatus

ROMP_266 = preset("romp").with_platform(preset("romp").platform.with_mass(266.0))
STATE = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))


def _eager(state: MotionState, jerk: float, acc: float, window: float | None = None):  # type: ignore[no-untyped-def]
    """The reference: fresh ruckig objects, eager numpy extraction."""
    Xd, Xdd = body_to_euler_rates(state.pose, state.twist, state.acceleration)
    inp = _ruckig.make_input(
        state.pose,
        Xd,
        Xdd,
        np.full(6, 1e3),
        np.full(6, acc),
        np.full(6, jerk),
        interface=ControlInterface.Velocity,
        synchronization=Synchronization.Phase,
        minimum_duration=window,
    )
    otg, tr = Ruckig(6), RuckigTrajectory(6)
    otg.calculate(inp, tr)
    return _ruckig.extract_profile(tr), float(tr.duration)


def test_plan_returns_compact_profile_materialised_only_on_demand() -> None:
    traj = plan_controlled_stop(STATE, 10.0, 10.0)
    assert isinstance(traj.profile, CompactPiecewiseJerk)
    plan = plan_emergency_stop(ROMP_266, STATE, "time_optimal", 10.0, 10.0, feasibility=False)
    assert plan.status is StopStatus.NOT_CHECKED
    assert plan.trajectory is not None
    prof = plan.trajectory.profile
    assert isinstance(prof, CompactPiecewiseJerk)
    assert not prof.materialised  # planning never built numpy arrays
    assert plan.stop_time == 0.4
    assert abs(plan.stop_distance - 0.08) < 1e-12
    s = sample(ROMP_266, plan.trajectory, feasibility=False)
    assert prof.materialised
    np.testing.assert_allclose(s.twist[-1], 0.0, atol=1e-12)
    # picklable, before and after materialisation
    again = pickle.loads(pickle.dumps(plan_controlled_stop(STATE, 10.0, 10.0)))
    np.testing.assert_array_equal(again.profile.p, prof.p)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(prof)).starts, prof.starts)


vec = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6)


@settings(max_examples=40, deadline=None)
@given(
    v=vec,
    a=vec,
    jerk=st.floats(2.0, 50.0),
    acc=st.floats(0.5, 10.0),
    window=st.one_of(st.none(), st.floats(0.05, 2.0)),
)
def test_compact_equals_eager_and_metrics_agree(v, a, jerk, acc, window) -> None:  # type: ignore[no-untyped-def]
    """Compact profiles (incl. ruckig brake pre-phases when |a| > limit) evaluate exactly like
    the eager extraction; the list-based stop metrics equal the numpy ones."""
    pose = np.array([0.1, -0.2, 1.1, 0.05, -0.03, 0.1])
    state = MotionState(pose, 0.5 * np.array(v), 2.0 * acc * np.array(a))  # |a| up to 2x limit
    traj = plan_controlled_stop(state, jerk, acc, window=window)
    assert traj.ok
    try:  # the bare phase-synchronised reference has no fallback; the planner has one
        ref, dur = _eager(state, jerk, acc, window)
    except RuckigError:
        assume(False)
    assert traj.duration == dur
    t = np.linspace(0.0, dur * 1.1, 57)
    for got, exp in zip(traj.profile.evaluate(t), ref.evaluate(t)):
        np.testing.assert_allclose(got, exp, rtol=0, atol=1e-12)
    eager_traj = Trajectory(TrajectoryStatus.OK, "stop", dur, ref, None)
    d1, p1, a1 = _stop_metrics(plan_controlled_stop(state, jerk, acc, window=window))
    d2, p2, a2 = _stop_metrics(eager_traj)
    assert abs(d1 - d2) < 1e-12
    assert abs(a1 - a2) < 1e-9
    np.testing.assert_allclose(p1, p2, atol=1e-12)


def test_thread_local_engines_give_identical_results() -> None:
    states = [
        MotionState(STATE.pose, np.array([0.0, -0.1 * k, 0.02 * k, 0, 0, 0.01 * k]))
        for k in range(1, 9)
    ]
    expected = [
        plan_emergency_stop(ROMP_266, s, "time_optimal", 10.0, 10.0, feasibility=False)
        for s in states
    ]
    out: dict[int, list[float]] = {}

    def work(i: int) -> None:
        res = []
        for _ in range(200):
            for s in states:
                p = plan_emergency_stop(
                    ROMP_266, s, "window", 10.0, 10.0, 0.01 * (i + 1), feasibility=False
                )
                res.append(p.stop_distance)
        out[i] = res

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in range(4):  # windows shorter than the optimal stop: the time-optimal stop
        np.testing.assert_allclose(out[i][:8], [e.stop_distance for e in expected], atol=1e-15)


def test_input_cache_is_bounded_and_keyed_by_limits() -> None:
    for k in range(300):
        plan_controlled_stop(STATE, 10.0 + k, 10.0)
    assert len(_ruckig._CACHE.inputs) <= _ruckig._MAX_CACHED_INPUTS
    a = plan_controlled_stop(STATE, 10.0, 10.0)
    b = plan_controlled_stop(STATE, 20.0, 10.0)
    assert a.duration != b.duration
    assert plan_controlled_stop(STATE, 10.0, 10.0).duration == a.duration
