"""Payload estimation on 3-DoF robots against simulated data with known truth.

The data come from :func:`models.dynamics.dynamic_wrench` (the wrench the cables must produce,
an independent code path from the estimator's regressor) with a known platform (mass, CoM,
inertia), tensions solving W t = that wrench (least norm plus a positive null-space offset).
Noise-free: the truth to 1e-9 (relative). Noisy (Gaussian σ_t on every tension, seeded): over
many draws the error spread matches the reported std (within 15 %) and the bias is below
3 std / √draws. A horizontal planar robot at rest identifies nothing (the plane carries the
weight), J needs an angular acceleration, s_z is never identified.
"""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.dynamics import dynamic_wrench
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Platform, Robot
from solvers.estimation.payload.reduced import estimate_payload_reduced
from tests.robots_testlib import planar_definition

MASS, COM, IZZ = 3.2, (0.03, -0.02, 0.0), 0.011


def _loaded(robot: Robot) -> Robot:
    inertia = np.diag([0.01, 0.01, IZZ])
    com = COM if robot.planar else (0.0, 0.0, 0.0)
    return robot.with_platform(Platform(MASS, np.array(com), inertia, robot.platform.box))


def _tensions(robot: Robot, poses: np.ndarray, acc: np.ndarray | None) -> np.ndarray:
    """Tensions producing the truth's dynamic wrench at every pose (least norm + offset)."""
    b = dynamic_wrench(robot, poses, accel=acc)
    out = []
    for X, bk in zip(poses, b, strict=True):
        W = wrench_matrix(robot, X)
        t = np.linalg.lstsq(W, bk, rcond=None)[0]
        N = np.linalg.svd(W)[2][robot.dof :].T
        n = N[:, 0] * np.sign(N[:, 0].sum())
        out.append(t + n * (50.0 - (t / np.where(n > 1e-6, n, np.inf)).min(initial=0.0)))
    return np.array(out)


def _planar_poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.zeros((n, 6))
    X[:, 0] = rng.uniform(-0.3, 0.3, n)
    X[:, 1] = rng.uniform(-0.2, 0.2, n)
    X[:, 5] = rng.uniform(-0.3, 0.3, n)
    return X


def _vertical_planar() -> Robot:
    return _loaded(robot_from_dict(planar_definition(gravity=[0.0, -9.81, 0.0])))


def test_vertical_planar_static_noise_free() -> None:
    """Gravity in the plane, static, several θ: m, s_x, s_y to 1e-9; J and s_z unobservable."""
    robot = _vertical_planar()
    X = _planar_poses(8, 0)
    t = _tensions(robot, X, None)
    assert (
        np.abs(np.einsum("kdm,km->kd", wrench_matrix(robot, X), t) - dynamic_wrench(robot, X)).max()
        < 1e-9
    )
    e = estimate_payload_reduced(robot, X, t)
    assert e.mass == pytest.approx(MASS, rel=1e-9)
    assert e.com[0] == pytest.approx(COM[0], abs=1e-9)
    assert e.com[1] == pytest.approx(COM[1], abs=1e-9)
    assert e.com[2] is None
    assert e.com_observable == (True, True, False)
    assert list(e.observable) == [True, True, True, False]
    assert e.std_inertia_normal == np.inf
    assert e.status.value == "partially_observable"


def test_horizontal_planar_with_accelerations_identifies_j() -> None:
    """Gravity along the normal, in-plane accelerations and θ̈: m, s_x, s_y and J about P."""
    robot = _loaded(preset("planar4"))
    rng = np.random.default_rng(1)
    X = _planar_poses(10, 1)
    acc = np.zeros((10, 6))
    acc[:, 0], acc[:, 1], acc[:, 5] = rng.normal(0, 2.0, (3, 10))
    t = _tensions(robot, X, acc)
    e = estimate_payload_reduced(robot, X, t, accelerations=acc)
    J = IZZ + MASS * (COM[0] ** 2 + COM[1] ** 2)
    np.testing.assert_allclose(
        e.theta, [MASS, MASS * COM[0], MASS * COM[1], J], rtol=1e-9, atol=1e-12
    )
    assert e.status.value == "ok"
    assert e.inertia_normal == pytest.approx(J, rel=1e-9)
    static = estimate_payload_reduced(robot, X, _tensions(robot, X, None))
    assert not static.observable.any()  # at rest the plane carries the weight
    assert static.std_mass == np.inf


def test_point_mass_noise_free() -> None:
    robot = _loaded(preset("camera4"))
    home = np.asarray(robot.home_pose)
    X = np.array(
        [
            home + [dx, dy, dz, 0, 0, 0]
            for dx, dy, dz in np.random.default_rng(2).uniform(-2, 2, (5, 3))
        ]
    )
    e = estimate_payload_reduced(robot, X, _tensions(robot, X, None))
    assert e.parameters == ("mass",)
    assert e.mass == pytest.approx(MASS, rel=1e-9)
    assert e.com == (None, None, None)
    assert e.status.value == "ok"


@pytest.mark.parametrize("known", [True, False])
def test_vertical_planar_noisy_within_reported_std(known: bool) -> None:
    """σ_t = 0.5 N on every tension, 400 draws: the spread of m̂ and ŝ_x matches the
    reported std (15 %), the mean error is within 3 std / √400."""
    robot = _vertical_planar()
    X = _planar_poses(8, 3)
    t0 = _tensions(robot, X, None)
    rng = np.random.default_rng(4)
    sigma, draws = 0.5, 400
    est = [
        estimate_payload_reduced(
            robot, X, t0 + rng.normal(0, sigma, t0.shape), tension_std=sigma if known else None
        )
        for _ in range(draws)
    ]
    m = np.array([e.mass for e in est])
    sx = np.array([e.com[0] for e in est])
    std_m = np.mean([e.std_mass for e in est])
    std_sx = np.mean([e.std_com[0] for e in est])
    assert np.std(m, ddof=1) == pytest.approx(std_m, rel=0.15)
    assert np.std(sx, ddof=1) == pytest.approx(std_sx, rel=0.15)
    assert abs(m.mean() - MASS) < 3 * std_m / np.sqrt(draws)
    assert abs(sx.mean() - COM[0]) < 3 * std_sx / np.sqrt(draws)
