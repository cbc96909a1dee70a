"""Sampled trajectories: joint space (IGM/IKM), feedforward, tension feasibility (ROMP path)."""

from __future__ import annotations

import numpy as np
import pytest

from models.drives import feedforward_torque, motor_positions
from models.kinematics import cable_lengths, wrench_matrix
from models.presets import preset
from solvers.trajectory import (
    FeasibilityStatus,
    Limits,
    MotionState,
    SampleStatus,
    plan_path,
    plan_point_to_point,
    reference_limits,
    reference_path,
    sample,
)
from solvers.trajectory._physics import distribute_batch, hold_tensions

ROMP = preset("romp")


@pytest.fixture(scope="module")
def romp_traj():
    lim, T = reference_limits("romp_pick_and_place")
    return plan_path(ROMP, reference_path("romp_pick_and_place"), lim, duration=T)


@pytest.mark.parametrize("model", ["I", "II"])
def test_joint_space_agrees_with_igm_and_ikm(model) -> None:
    traj = plan_point_to_point(
        ROMP,
        MotionState(np.array([0.0, -0.12, 1.5, 0, 0, 0]), np.r_[0.1, 0, 0, 0, 0.02, 0]),
        [0.5, 0.6, 1.1, 0.05, -0.05, 0.1],
        Limits.uniform(0.5, 1.0, 5.0),
    )
    s = sample(ROMP, traj, period=0.002, model=model, feasibility=False)
    np.testing.assert_allclose(s.cable_lengths, cable_lengths(ROMP, s.pose, model), atol=1e-12)
    np.testing.assert_allclose(s.motor_positions, motor_positions(ROMP, s.cable_lengths))
    # finite differences of q (IGM) vs q̇ (IKM, l̇ = −Wᵀ v)
    h = 1e-6
    t = s.time[1:-1]
    qp = sample(ROMP, traj, times=t + h, model=model, feasibility=False).motor_positions
    qm = sample(ROMP, traj, times=t - h, model=model, feasibility=False).motor_positions
    fd = (qp - qm) / (2 * h)
    np.testing.assert_allclose(fd, s.motor_velocities[1:-1], atol=1e-5 * np.abs(fd).max())


def test_feedforward_without_distribution_is_eq_4_1_plus_friction() -> None:
    traj = plan_point_to_point(
        ROMP,
        np.array([0.0, 0.0, 1.2, 0, 0, 0]),
        [0.4, 0.8, 1.4, 0, 0, 0.1],
        Limits.uniform(0.5, 1.0, 5.0),
    )
    s = sample(ROMP, traj, model="II", feasibility=False)
    ff = feedforward_torque(ROMP, s.pose, s.twist, s.acceleration, model="II")
    np.testing.assert_allclose(s.feedforward_torques, ff.total, atol=1e-9)


def test_distributed_tensions_balance_the_dynamic_wrench(romp_traj) -> None:
    s = sample(ROMP, romp_traj, period=0.02, model="II", mass=366.0)
    W = wrench_matrix(ROMP, s.pose, "II")
    res = np.einsum("nij,nj->ni", W, s.tensions) - s.cable_wrench
    assert np.abs(res).max() <= 1e-8
    assert (s.tensions >= ROMP.t_min - 1e-7).all()
    assert (s.tensions <= ROMP.t_max + 1e-7).all()
    # barycenter selection is continuous along the path (no corner jumps)
    assert np.abs(np.diff(s.tensions, axis=0)).max() < 20.0


@pytest.mark.parametrize("mass", [366.0, 615.0])
def test_romp_path_wrench_feasible_with_model_II(romp_traj, mass) -> None:
    s = sample(ROMP, romp_traj, period=0.002, model="II", mass=mass)
    assert s.n == 30001
    assert s.feasibility is FeasibilityStatus.FEASIBLE
    assert s.first_infeasible == -1
    assert (s.sample_status == SampleStatus.FEASIBLE).all()
    # the margin is reported (min slack of the selected tensions to [t_min, t_max]) [N]
    assert s.min_margin > 100.0
    print(f"ROMP path, {mass} kg, model II: min margin {s.min_margin:.1f} N")


def test_barycenter_matches_tension_package() -> None:
    tension = pytest.importorskip("solvers.tension")
    rng = np.random.default_rng(3)
    poses = np.c_[rng.uniform(-0.6, 0.6, (20, 2)), rng.uniform(0.8, 1.8, 20), np.zeros((20, 3))]
    W = wrench_matrix(ROMP, poses, "II")
    from models.dynamics import dynamic_wrench

    b = dynamic_wrench(ROMP, poses, accel=rng.normal(0, 0.5, (20, 6)) * [1, 1, 1, 0, 0, 0])
    t, status, _, _ = distribute_batch(ROMP, W, b)
    compared = 0
    for k in range(20):
        d = tension.distribute(ROMP, poses[k], wrench=-b[k], method="barycenter", model="II")
        if d.status.value == "feasible":
            assert status[k] == SampleStatus.FEASIBLE
            np.testing.assert_allclose(t[k], d.tensions, atol=1e-6)
            compared += 1
    assert compared >= 15


def test_infeasible_samples_are_reported() -> None:
    heavy = ROMP.with_tension_limits(100.0, 700.0)  # 366 kg needs more than 8 × 700 N here
    traj = plan_point_to_point(
        heavy,
        np.array([0.0, 0.0, 1.0, 0, 0, 0]),
        [1.2, 2.5, 1.0, 0, 0, 0],
        Limits.uniform(0.5, 1.0, 5.0),
    )
    s = sample(heavy, traj, period=0.01)
    assert s.feasibility is FeasibilityStatus.INFEASIBLE
    k = s.first_infeasible
    assert k >= 0
    assert s.sample_status[k] == SampleStatus.INFEASIBLE
    assert (s.sample_status[:k] == SampleStatus.FEASIBLE).all()
    assert s.margins[k] < 0
    assert np.isnan(s.tensions[k]).all()
    assert np.isfinite(s.feedforward_torques).all()  # falls back to Eq. 4.1 (W⁺)


def test_hold_tensions_lp_is_minimal() -> None:
    rowc = preset("rowc")
    pose = rowc.home_pose
    W = wrench_matrix(rowc, pose)
    from models.dynamics import dynamic_wrench

    b = dynamic_wrench(rowc, pose)
    h = hold_tensions(W, b, rowc.t_min, rowc.t_max)
    assert h.feasible
    assert h.residual < 1e-9
    t_bary = distribute_batch(rowc, W[None], b[None])[0][0]
    assert h.tensions.sum() <= t_bary.sum() + 1e-9
    assert (h.tensions >= rowc.t_min - 1e-9).all()
