"""One tension rule: every tension a sampled trajectory, path or stop reports is the one
``solvers.tension.distribute`` selects for that method at that sample (barycenter: the area
centroid of the feasible polygon), and the reported margins are that distribution's margins."""

from __future__ import annotations

import numpy as np
import pytest

from models.presets import preset
from solvers.tension import distribute_batch as tension_batch
from solvers.trajectory import (
    Limits,
    MotionState,
    plan_emergency_stop,
    plan_path,
    plan_point_to_point,
    reference_limits,
    reference_path,
    sample,
)

ROMP = preset("romp")
ROWC = preset("rowc")


def _assert_same_rule(robot, s, model, *, dense: bool = False) -> int:
    """Every feasible sample of ``s`` equals distribute(barycenter) to 1e-6 N, its margin too,
    and min_margin is the smallest of them (``dense``: no larger, the check between samples
    adds instants); returns the number of samples compared."""
    ref = tension_batch(
        robot, s.pose, wrenches=-s.cable_wrench, method="barycenter", model=model, use_kernel=False
    )
    ok = np.isfinite(s.tensions).all(axis=1)
    ref_ok = np.array([st.value == "feasible" for st in ref.status])
    # the verdicts agree except within rounding of a bound
    differ = ok != ref_ok
    assert (np.abs(ref.margin[differ]) < 1e-6 * float(robot.t_max.max())).all()
    both = ok & ref_ok
    np.testing.assert_allclose(s.tensions[both], ref.tensions[both], rtol=0, atol=1e-6)
    np.testing.assert_allclose(s.margins[both], ref.margin[both], rtol=0, atol=1e-6)
    if ok.all() and dense:
        assert s.min_margin <= float(ref.margin.min()) + 1e-6
    elif ok.all():
        assert s.min_margin == pytest.approx(float(ref.margin.min()), abs=1e-6)
    return int(both.sum())


def _random_pose(rng, robot) -> np.ndarray:
    lo, hi = robot.frame_box
    c, h = (lo + hi) / 2, (hi - lo) / 2
    p = c + rng.uniform(-0.6, 0.6, 3) * h
    return np.r_[p, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("model", ["I", "II"])
def test_point_to_point_samples_follow_distribute(model) -> None:
    """30 seeded ROMP moves (the area centroid was replaced by the mean of the corners on most
    of them: up to 85 N off, 10 N steps between samples)."""
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(30):
        a = np.r_[rng.uniform(-1.5, 1.5, 2) * [1, 1.2], rng.uniform(0.8, 1.8), 0, 0, 0]
        b = np.r_[rng.uniform(-1.5, 1.5, 2) * [1, 1.2], rng.uniform(0.8, 1.8), 0, 0, 0]
        traj = plan_point_to_point(ROMP, a, b, Limits.uniform(0.5, 1.0, 5.0))
        s = sample(ROMP, traj, period=0.05, model=model, check_step=None)
        compared += _assert_same_rule(ROMP, s, model)
    assert compared > 500


def test_rowc_moves_and_romp_path_follow_distribute() -> None:
    rng = np.random.default_rng(1)
    compared = 0
    for _ in range(10):
        a, b = ROWC.home_pose.copy(), ROWC.home_pose.copy()
        a[:3] += rng.uniform(-0.3, 0.3, 3) * [2, 0.5, 0.3]
        b[:3] += rng.uniform(-0.3, 0.3, 3) * [2, 0.5, 0.3]
        traj = plan_point_to_point(ROWC, a, b, Limits.uniform(0.2, 0.5, 2.0))
        compared += _assert_same_rule(
            ROWC, sample(ROWC, traj, period=0.05, model="I", check_step=None), "I"
        )
    lim, T = reference_limits("romp_pick_and_place")
    path = plan_path(ROMP, reference_path("romp_pick_and_place"), lim, duration=T)
    s = sample(ROMP, path, period=0.1, model="II", mass=488.0, check_step=None)
    compared += _assert_same_rule(ROMP, s, "II")
    assert compared > 700


def test_stop_samples_follow_distribute() -> None:
    rng = np.random.default_rng(2)
    for _ in range(8):
        pose = _random_pose(rng, ROMP)
        v = rng.normal(0, 1, 3)
        v *= 0.4 / np.linalg.norm(v)
        plan = plan_emergency_stop(
            ROMP, MotionState(pose, np.r_[v, 0, 0, 0]), "time_optimal", 10.0, 10.0, model="II"
        )
        assert plan.sampled is not None
        _assert_same_rule(ROMP, plan.sampled, "II", dense=True)
