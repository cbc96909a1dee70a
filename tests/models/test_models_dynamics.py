"""Spatial inertia, Coriolis/centrifugal wrench and the dynamic wrench (Eq. 2.18–2.24),
checked against a finite-difference Newton–Euler of a rigid body with an offset CoM."""

from __future__ import annotations

import numpy as np
import pytest

from models.dynamics import coriolis_wrench, dynamic_wrench, first_moment, spatial_inertia
from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset
from models.robot import Platform, _frozen
from models.rotation import euler_xyz_to_matrix
from models.statics import gravity_wrench

COM = np.array([0.12, -0.07, -0.35])
INERTIA = np.array([[60.0, 2.0, -3.0], [2.0, 75.0, 1.5], [-3.0, 1.5, 90.0]])


def _robot():
    base = preset("romp")
    return base.with_platform(
        Platform(mass=366.0, com=_frozen(COM), inertia=_frozen(INERTIA), box=base.platform.box)
    )


def _pose(t: float) -> np.ndarray:
    """A smooth, non-trivial motion X(t) = [p(t), φ(t)]."""
    return np.array(
        [
            0.3 * np.sin(1.3 * t),
            -0.12 + 0.2 * t**2,
            1.5 + 0.1 * np.cos(2.1 * t),
            0.2 * np.sin(0.9 * t),
            -0.15 * t + 0.1 * t**3,
            0.4 * np.sin(1.7 * t),
        ]
    )


def _d(f, t: float, h: float = 1e-3):
    """Five-point central derivative."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def _omega(t: float) -> np.ndarray:
    R = euler_xyz_to_matrix(_pose(t)[3:])
    S = _d(lambda s: euler_xyz_to_matrix(_pose(s)[3:]), t) @ R.T
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _newton_euler(t: float, mass: float) -> np.ndarray:
    """[f; n_P] = [d(m v_G)/dt ; dH_G/dt + (G − P) × f] by finite differences of the motion."""

    def G(s):
        X = _pose(s)
        return X[:3] + euler_xyz_to_matrix(X[3:]) @ COM

    def H_G(s):
        R = euler_xyz_to_matrix(_pose(s)[3:])
        return R @ INERTIA @ R.T @ _omega(s)

    f = _d(lambda s: mass * _d(G, s), t)
    n_P = _d(H_G, t) + np.cross(G(t) - _pose(t)[:3], f)
    return np.r_[f, n_P]


@pytest.mark.parametrize("t", [0.0, 0.4, 1.1])
def test_inertia_and_coriolis_match_newton_euler(t):
    """𝕀_p v̇ + C v = momentum rate about P for v = [ṗ, ω], v̇ = [p̈, ω̇] (F_b)."""
    robot = _robot()
    X = _pose(t)
    v = np.r_[_d(lambda s: _pose(s)[:3], t), _omega(t)]
    a = np.r_[_d(lambda s: _d(lambda r: _pose(r)[:3], s), t), _d(_omega, t)]
    lhs = spatial_inertia(robot, X) @ a + coriolis_wrench(robot, X, v)
    ref = _newton_euler(t, robot.platform.mass)
    np.testing.assert_allclose(lhs, ref, rtol=0, atol=1e-6 * np.abs(ref).max())


def test_spatial_inertia_structure_and_kinetic_energy():
    """𝕀_p symmetric positive definite; ½ vᵀ𝕀_p v = ½ m |v_G|² + ½ ωᵀ (R I_G Rᵀ) ω."""
    robot = _robot()
    X = np.array([0.1, 0.2, 1.3, 0.3, -0.2, 0.5])
    I = spatial_inertia(robot, X)
    np.testing.assert_allclose(I, I.T, atol=1e-12)
    assert np.linalg.eigvalsh(I).min() > 0
    R = euler_xyz_to_matrix(X[3:])
    v = np.array([0.3, -0.1, 0.2, 0.4, 0.1, -0.3])
    v_G = v[:3] + np.cross(v[3:], R @ COM)
    energy = 0.5 * 366.0 * v_G @ v_G + 0.5 * v[3:] @ R @ INERTIA @ R.T @ v[3:]
    assert 0.5 * v @ I @ v == pytest.approx(energy, rel=1e-12)
    np.testing.assert_allclose(first_moment(robot, X), 366.0 * R @ COM)


def test_coriolis_vanishes_without_rotation_and_does_no_work():
    robot = _robot()
    X = np.array([0.1, 0.2, 1.3, 0.3, -0.2, 0.5])
    np.testing.assert_array_equal(coriolis_wrench(robot, X, [1.0, 2.0, 3.0, 0, 0, 0]), 0.0)
    # Power of the gyroscopic moment about G is zero: ω · (ω × I_G ω) = 0 with CoM at P.
    centred = preset("romp")
    v = np.array([0.2, 0.1, 0.0, 0.5, -0.3, 0.2])
    assert coriolis_wrench(centred, X, v) @ v == pytest.approx(0.0, abs=1e-12)


def test_dynamic_wrench_sign_convention():
    """At rest W t = −w_g − w_e; in motion Eq. 2.18 W t − 𝕀 v̇ − C v + w_e + w_g = 0 holds
    for t = W⁺ · dynamic_wrench."""
    robot = _robot()
    X = np.array([0.1, -0.1, 1.4, 0.05, 0.02, -0.1])
    w_e = np.array([5.0, -3.0, 2.0, 0.5, 0.1, -0.2])
    np.testing.assert_allclose(
        dynamic_wrench(robot, X, external=w_e), -gravity_wrench(robot, X) - w_e, atol=1e-12
    )
    v = np.array([0.2, 0.1, -0.1, 0.1, 0.05, 0.2])
    a = np.array([0.5, -0.2, 0.3, 0.2, -0.1, 0.4])
    w = dynamic_wrench(robot, X, v, a, w_e)
    W = wrench_matrix(robot, X, "II")
    t = np.linalg.pinv(W) @ w
    eq_2_18 = (
        W @ t
        - spatial_inertia(robot, X) @ a
        - coriolis_wrench(robot, X, v)
        + w_e
        + gravity_wrench(robot, X)
    )
    np.testing.assert_allclose(eq_2_18, 0.0, atol=1e-9)
    no_cv = dynamic_wrench(robot, X, v, a, w_e, coriolis=False)
    np.testing.assert_allclose(w - no_cv, coriolis_wrench(robot, X, v), atol=1e-12)


def test_dynamic_wrench_batch_equals_single_and_mass_override():
    robot = _robot()
    rng = np.random.default_rng(3)
    X = robot.home_pose + rng.uniform(-0.1, 0.1, (5, 6))
    v = rng.normal(size=(5, 6))
    a = rng.normal(size=(5, 6))
    wb = dynamic_wrench(robot, X, v, a, mass=500.0)
    for k in range(5):
        np.testing.assert_allclose(
            wb[k], dynamic_wrench(robot, X[k], v[k], a[k], mass=500.0), atol=1e-10
        )
    # A single acceleration broadcasts over the batch.
    assert dynamic_wrench(robot, X, None, a[0]).shape == (5, 6)
    # The mass override scales inertia and first moment with the mass.
    np.testing.assert_allclose(
        spatial_inertia(robot, X[0], mass=732.0), 2 * spatial_inertia(robot, X[0]), rtol=1e-12
    )


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"accel": [0, 0, np.nan, 0, 0, 0]}, "accel"),
        ({"twist": np.zeros(4)}, "twist"),
        ({"external": [np.inf] * 6}, "external"),
    ],
)
def test_bad_inputs_name_the_field(kwargs, field):
    robot = preset("rowc")
    with pytest.raises(InvalidInputError) as err:
        dynamic_wrench(robot, robot.home_pose, **kwargs)
    assert err.value.field == field


def test_bad_mass_rejected():
    with pytest.raises(InvalidInputError) as err:
        spatial_inertia(preset("rowc"), preset("rowc").home_pose, mass=-1.0)
    assert err.value.field == "mass"
