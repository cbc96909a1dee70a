"""Emergency stops: controlled (ruckig velocity interface), immediate (elasto-dynamic),
shortest feasible, holding tensions (thesis ch. 5)."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.trajectory import (
    MotionState,
    StopStatus,
    StopStrategy,
    plan_emergency_stop,
)

ROMP = preset("romp")
ROMP_266 = ROMP.with_platform(ROMP.platform.with_mass(266.0))  # MPNC, §5.3.1
# §5.3.1: P0 = [0, 0.5, 1], moving along −y at 0.4 m/s; the stop is requested mid-workspace
STATE = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))


def test_time_optimal_stop_from_04_ms() -> None:
    plan = plan_emergency_stop(
        ROMP_266, STATE, "time_optimal", max_jerk=10.0, max_acceleration=10.0
    )
    assert plan.strategy is StopStrategy.TIME_OPTIMAL
    assert plan.stop_time == pytest.approx(0.4, abs=1e-9)
    assert plan.stop_distance == pytest.approx(0.080, abs=1e-9)
    assert plan.peak_deceleration == pytest.approx(2.0, abs=1e-9)  # √(v j) < a_max
    assert plan.status is StopStatus.FEASIBLE
    np.testing.assert_allclose(plan.stop_pose, [0, -0.08, 1.0, 0, 0, 0], atol=1e-9)
    s = plan.sampled
    assert s is not None
    np.testing.assert_allclose(s.twist[-1], 0.0, atol=1e-12)
    assert np.abs(s.jerk[:, :3]).max() <= 10.0 + 1e-9
    assert np.abs(s.acceleration[:, :3]).max() <= 10.0 + 1e-9


def test_500ms_window_stop_travels_100_mm() -> None:
    """The thesis expected ≈100 mm for the 500 ms soft stop (§5.3.1)."""
    plan = plan_emergency_stop(ROMP_266, STATE, "window", 10.0, 10.0, window=0.5)
    assert plan.stop_time == pytest.approx(0.5, abs=1e-9)
    assert plan.stop_distance == pytest.approx(0.100, abs=1e-9)
    assert plan.peak_deceleration == pytest.approx(1.0, abs=1e-6)
    assert plan.status is StopStatus.FEASIBLE
    # continuity of the stop at 2 ms: no velocity or acceleration jumps
    s = plan.sampled
    assert np.abs(np.diff(s.twist[:, 1])).max() <= 1.0 * 0.002 + 1e-12
    assert np.abs(np.diff(s.acceleration[:, 1])).max() <= 10.0 * 0.002 + 1e-12


def test_window_shorter_than_optimal_returns_optimal() -> None:
    plan = plan_emergency_stop(ROMP_266, STATE, "window", 10.0, 10.0, window=0.1, feasibility=False)
    assert plan.stop_time == pytest.approx(0.4)
    assert "time-optimal" in plan.message
    assert plan.status is StopStatus.WINDOW_NOT_MET  # never plain feasible / not_checked
    assert plan.window_met is False
    assert any("window" in v for v in plan.violations)


def test_window_not_met_is_its_own_status_when_the_tensions_hold() -> None:
    """A 0.01 s window from 0.4 m/s cannot be met: the time-optimal stop (0.4 s) is returned
    with status window_not_met (not feasible) when its tensions stay in bounds; a window that
    is met is feasible with window_met True."""
    short = plan_emergency_stop(ROMP_266, STATE, "window", 10.0, 10.0, window=0.01)
    assert short.status in (StopStatus.WINDOW_NOT_MET, StopStatus.INFEASIBLE)
    assert short.status is not StopStatus.FEASIBLE
    assert short.window_met is False
    met = plan_emergency_stop(ROMP_266, STATE, "window", 10.0, 10.0, window=0.5)
    assert met.window_met is True
    assert not any("window" in v for v in met.violations)
    assert plan_emergency_stop(ROMP_266, STATE, "time_optimal").window_met is None


def test_stop_from_accelerating_diagonal_state() -> None:
    st = MotionState(
        np.array([0.2, 0.3, 1.3, 0, 0, 0.05]),
        np.array([0.2, -0.3, 0.1, 0.0, 0.0, 0.05]),
        np.array([0.5, 0.0, -0.2, 0.0, 0.0, 0.0]),
    )
    plan = plan_emergency_stop(ROMP, st, "time_optimal", 10.0, 5.0)
    s = plan.sampled
    assert plan.status is StopStatus.FEASIBLE
    np.testing.assert_allclose(s.twist[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(s.acceleration[0], st.acceleration, atol=1e-9)
    assert np.abs(s.euler_rates[:, :3]).max() <= np.abs(st.twist[:3]).max() + 0.5**2 / 20 + 1e-9


def test_immediate_stop_elastodynamic_vs_thesis() -> None:
    """Brakes at 0.4 m/s, 266 kg: the thesis measured ≈7 mm of travel within ≈0.1 s and
    tension peaks up to +66 % (§5.3.2). The locked-motor model (no dead lengths, ζ = 3 %)
    predicts the same travel within 2 mm, sooner (≈30 ms: the first quarter period of the
    y mode, ≈8 Hz), and larger peaks (the model is stiffer than the real cables + drives)."""
    plan = plan_emergency_stop(ROMP_266, STATE, "immediate")
    e = plan.elastic
    assert e is not None
    assert plan.trajectory is None
    assert e.stop_distance == pytest.approx(0.007, abs=0.002)
    assert 0.01 < e.stop_time < 0.1
    assert e.peak_increase > 0.66  # at least as violent as measured
    assert 2.0 < e.first_mode_frequency < 10.0


def test_elastic_model_starts_in_equilibrium() -> None:
    from solvers.trajectory import simulate_elastic
    from solvers.trajectory.estop import initial_tensions

    rest = MotionState(STATE.pose)
    t0 = initial_tensions(ROMP_266, rest, "I", None)
    e = simulate_elastic(ROMP_266, rest.pose, rest.twist, t0, duration=0.2)
    np.testing.assert_allclose(e.tensions, np.broadcast_to(t0, e.tensions.shape), rtol=1e-7)
    assert e.max_displacement < 1e-9


def test_soft_stop_reduces_tension_peaks() -> None:
    soft = plan_emergency_stop(ROMP_266, STATE, "window", 10.0, 10.0, window=0.5, elastic=True)
    hard = plan_emergency_stop(ROMP_266, STATE, "immediate")
    assert soft.elastic is not None
    assert hard.elastic is not None
    assert soft.elastic.peak_increase < 0.5 * hard.elastic.peak_increase
    assert soft.elastic.stop_distance == pytest.approx(0.100, abs=0.005)


def test_shortest_feasible_stop_scales_limits_down() -> None:
    # with 1000 m/s³ and 1000 m/s² the time-optimal stop needs ≈ 20 m/s²: infeasible for ROMP
    fast = plan_emergency_stop(ROMP_266, STATE, "time_optimal", 1000.0, 1000.0)
    assert fast.status is StopStatus.INFEASIBLE
    plan = plan_emergency_stop(ROMP_266, STATE, "shortest_feasible", 1000.0, 1000.0)
    assert plan.status is StopStatus.FEASIBLE
    assert min(plan.scale, plan.acceleration_scale) < 1.0
    assert plan.stop_time < 0.4  # still faster than the 10 m/s³ stop
    slightly_faster = plan_emergency_stop(
        ROMP_266, STATE, "time_optimal", plan.max_jerk * 1.05, plan.max_acceleration * 1.05
    )
    assert slightly_faster.status is StopStatus.INFEASIBLE


def test_fully_constrained_robot_gets_holding_tensions() -> None:
    rowc = preset("rowc")
    st = MotionState(np.array([1.5, 0.35, 0.59, 0, 0, 0]), np.array([0.1, 0, 0, 0, 0, 0]))
    plan = plan_emergency_stop(rowc, st, "time_optimal", 10.0, 10.0, model="I")
    assert plan.hold is not None
    assert plan.hold.feasible
    assert plan.hold.residual < 1e-9
    assert (plan.hold.tensions >= rowc.t_min - 1e-9).all()
    assert np.isclose(plan.hold.tensions, rowc.t_min).sum() >= 2  # LP optimum at the bounds
    assert plan_emergency_stop(ROMP_266, STATE, feasibility=False).hold is None


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"max_jerk": 0.0}, "max_jerk"),
        ({"max_acceleration": -1.0}, "max_acceleration"),
        ({"max_jerk": float("nan")}, "max_jerk"),
        ({"strategy": "window"}, "window"),
        ({"strategy": "fastest"}, "strategy"),
        ({"state": MotionState(np.array([0, 0, np.nan, 0, 0, 0]))}, "state.pose"),
    ],
)
def test_invalid_stop_requests(kwargs, field) -> None:
    args = {"state": STATE, "strategy": "time_optimal", "max_jerk": 10.0, "max_acceleration": 10.0}
    args.update(kwargs)
    with pytest.raises(InvalidInputError) as err:
        plan_emergency_stop(ROMP_266, args.pop("state"), **args)
    assert err.value.field == field
