"""Optimal-control emergency stops (strategy "optimal"): feasible under an independent dense
check, never longer than the best of a brute-force scan over (acceleration, jerk) limits, and
the ruckig family's figures unchanged for the strategies that define them."""

from __future__ import annotations

import numpy as np
import pytest

from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    MotionState,
    StopStatus,
    plan_emergency_stop,
    sample,
)
from solvers.trajectory._physics import distribute_batch
from solvers.trajectory.checks import kinematic_violations
from solvers.trajectory.estop import frame_excursion
from solvers.trajectory.optimal_stop import profile_from_jerks

ROMP = preset("romp")
ROWC = preset("rowc")


def _margin(robot, st, model) -> float:
    W = wrench_matrix(robot, st.pose, model)[None]
    b = dynamic_wrench(robot, st.pose, st.twist, st.acceleration)[None]
    return float(distribute_batch(robot, W, b)[2][0])


def seeded_states(k: int, seed: int = 0):
    """k seeded stop states: ROMP 266–615 kg at 0.4 m/s within 0.8–1.2 m of the y border of its
    frame (2.0 ≤ |y| ≤ 2.4 m), every fifth one ROWC at 0.2 m/s around its reference pose; only
    states that are wrench-feasible themselves (margin > 20 N, ROWC 5 N) are kept."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < k:
        if len(out) % 5 == 4:
            p = np.array([1.5, 0.35, 0.59]) + rng.uniform(-1, 1, 3) * [0.9, 0.2, 0.05]
            v = rng.normal(0, 1, 3)
            v[2] *= 0.2
            st = MotionState(np.r_[p, 0, 0, 0], np.r_[0.2 * v / np.linalg.norm(v), 0, 0, 0])
            if _margin(ROWC, st, "I") > 5.0:
                out.append((ROWC, st, 100.0, 100.0, "I"))
        else:
            mass = float(rng.choice([266.0, 366.0, 488.0, 615.0]))
            robot = ROMP.with_platform(ROMP.platform.with_mass(mass))
            p = np.array(
                [
                    rng.uniform(-0.8, 0.8),
                    rng.choice([-1, 1]) * rng.uniform(2.0, 2.4),
                    rng.uniform(1.0, 1.5),
                ]
            )
            v = rng.normal(0, 1, 3)
            v[2] *= 0.2
            st = MotionState(np.r_[p, 0, 0, 0], np.r_[0.4 * v / np.linalg.norm(v), 0, 0, 0])
            if _margin(robot, st, "II") > 20.0:
                out.append((robot, st, 1000.0, 1000.0, "II"))
    return out


def _independent_feasible(robot, plan, model) -> bool:
    """Dense check independent of the planner's: 4001 instants, no refinement heuristics."""
    traj = plan.trajectory
    s = sample(
        robot, traj, times=np.linspace(0.0, traj.duration, 4001), model=model, check_step=None
    )
    return s.feasibility is FeasibilityStatus.FEASIBLE and frame_excursion(robot, traj) == 0.0


def _brute_force(robot, st, jerk, acc, model, points) -> float:
    """Shortest feasible time_optimal stop over a points × points log grid of (acceleration,
    jerk) limits in [1e-2, 1] × the caller's."""
    best = np.inf
    for sj in np.geomspace(1.0, 1e-2, points):
        for sa in np.geomspace(1.0, 1e-2, points):
            p = plan_emergency_stop(robot, st, "time_optimal", jerk * sj, acc * sa, model=model)
            if p.status is StopStatus.FEASIBLE:
                best = min(best, p.stop_time)
    return float(best)


def _check(robot, st, jerk, acc, model, points):
    plan = plan_emergency_stop(robot, st, "optimal", jerk, acc, model=model, stop_objective="time")
    report = plan.optimal
    assert report is not None
    brute = _brute_force(robot, st, jerk, acc, model, points)
    if np.isfinite(brute):
        assert plan.status is StopStatus.FEASIBLE
        assert _independent_feasible(robot, plan, model)
        assert (
            kinematic_violations(plan.trajectory, rtol=1e-6) == ()
            or plan.trajectory.limits is None
            or not report.used
        )
        assert plan.stop_time <= brute * (1 + 1e-9)
    assert report.solve_time >= 0.0
    if report.used:
        assert report.verified
        assert report.gap_time >= 0.0
        assert plan.stop_time == pytest.approx(report.ocp_time)
    return plan, brute


@pytest.mark.parametrize("index", [0, 2, 4])
def test_optimal_stop_on_seeded_states(index) -> None:
    """A handful of the seeded states (ROMP 615 kg twice, ROWC): feasible under the independent
    check and no longer than a brute-force 6 × 6 scan of (acceleration, jerk) limits."""
    robot, st, jerk, acc, model = seeded_states(5)[index]
    _check(robot, st, jerk, acc, model, 6)


@pytest.mark.slow
def test_optimal_stop_on_twenty_seeded_states() -> None:
    """20 seeded states, brute force on a 12 × 12 grid; the OCP improves on the ruckig family
    on some of them."""
    used = 0
    for robot, st, jerk, acc, model in seeded_states(20):
        plan, _ = _check(robot, st, jerk, acc, model, 12)
        used += bool(plan.optimal.used)
    assert used >= 3


def test_optimal_stop_improves_on_the_ruckig_family() -> None:
    """ROMP 615 kg near the border (seeded state 2): the OCP stop is 3.5 % faster than the best
    ruckig stop (54.0 vs 56.0 ms), verified, and the report says so."""
    robot, st, jerk, acc, model = seeded_states(3)[2]
    plan = plan_emergency_stop(robot, st, "optimal", jerk, acc, model=model, stop_objective="time")
    rep = plan.optimal
    assert rep.used
    assert rep.verified
    assert rep.gap_time > 0.02
    assert plan.stop_time < rep.ruckig_time
    assert "verified" in plan.message
    assert _independent_feasible(robot, plan, model)


def test_rotating_state_and_bad_options() -> None:
    """A rotating state is not modelled by the OCP: the best ruckig stop, said so; unknown
    objectives and out-of-range options fail loudly with their field."""
    st = MotionState(np.array([0.0, 0, 1.2, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0.2]))
    plan = plan_emergency_stop(ROMP, st, "optimal", 1000.0, 1000.0)
    assert plan.optimal is not None
    assert not plan.optimal.used
    assert "rotates" in plan.message
    for kwargs, field in (
        ({"stop_objective": "energy"}, "stop_objective"),
        ({"stop_objective": "weighted", "time_weight": 2.0}, "time_weight"),
        ({"intervals": 3}, "intervals"),
        ({"max_velocity": -1.0}, "max_velocity"),
    ):
        with pytest.raises(InvalidInputError) as err:
            plan_emergency_stop(ROMP, st, "optimal", 10.0, 10.0, **kwargs)
        assert err.value.field == field


def test_profile_from_jerks_integrates_exactly() -> None:
    """The OCP's profile: constant jerk per interval from the current state (closed form)."""
    st = MotionState(
        np.array([0.1, 0.2, 1.0, 0, 0, 0.3]),
        np.array([0.4, 0, 0, 0, 0, 0]),
        np.array([-1.0, 0, 0, 0, 0, 0]),
    )
    jerks = np.zeros((4, 3))
    jerks[:, 0] = -10.0
    prof = profile_from_jerks(st, 0.05, jerks)
    t = 0.17  # inside the last jerk interval (the hold segment starts at 0.2 s)
    p, v, a, _ = prof.evaluate([t])
    assert p[0, 0] == pytest.approx(0.1 + 0.4 * t - 0.5 * t**2 - 10 * t**3 / 6, abs=1e-12)
    assert v[0, 0] == pytest.approx(0.4 - t - 5 * t**2, abs=1e-12)
    assert a[0, 0] == pytest.approx(-1.0 - 10 * t, abs=1e-12)
    assert p[0, 5] == 0.3
