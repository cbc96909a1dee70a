"""The platform stiffness with sagging cables (models.catenary_stiffness) against central
differences of the equilibrium wrench with every catenary re-solved from its unstrained length
at the perturbed poses, and its limit of vanishing linear mass against the straight elastic
cables (models.elastostatics' exact wrench, models.stiffness' K)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from models.catenary import cable_catenaries_from_lengths
from models.catenary_stiffness import (
    catenary_stiffness,
    sag_stiffness_matrix,
    tension_linearisation,
)
from models.definition import robot_from_dict
from models.elastostatics import cables_from_unstrained, equilibrium_residual
from models.kinematics import GeometricModel
from models.presets import preset
from models.robot import Robot
from models.rotation import perturb_pose
from models.statics import gravity_wrench
from models.stiffness import stiffness_matrix
from solvers.tension.sag import distribute_sag
from tests.robots_testlib import sagging_definition

Array = npt.NDArray[np.float64]


def _sagging(name: str, linear_mass: float | None = None) -> Robot:
    return robot_from_dict(sagging_definition(name, linear_mass))


def _wrench_fd(
    robot: Robot, X: Array, lengths: Array, model: GeometricModel, h: float = 1e-6
) -> Array:
    """−∂(Σ anchor forces/moments + w_g)/∂X by central differences, each catenary re-solved
    from its unstrained total length at the perturbed pose (independent of the formulas)."""

    def wrench(pose: Array) -> Array:
        cc = cable_catenaries_from_lengths(robot, pose, lengths, model)
        assert cc.converged
        F = cc.anchor_forces
        return np.concatenate([F.sum(0), np.cross(cc.anchors, F).sum(0)]) + gravity_wrench(
            robot, pose
        )

    K = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        K[:, j] = -(wrench(perturb_pose(X, e)) - wrench(perturb_pose(X, -e))) / (2 * h)
    return K


CASES = [("romp", "I"), ("romp", "II"), ("camera4", "I")]


@pytest.mark.parametrize(("name", "model"), CASES)
def test_stiffness_matches_finite_differences_of_the_equilibrium(
    name: str, model: GeometricModel
) -> None:
    """At the home pose and at an offset pose (ROMP tilted, camera4 near a corner: sag ratio
    ~0.2 on its far cable), K on the robot's rows within 1e-6 of ‖K‖."""
    robot = _sagging(name)
    poses = [robot.home_pose]
    if name == "romp":
        poses.append(robot.home_pose + np.array([0.3, 0.2, -0.4, 0.05, -0.04, 0.1]))
    else:
        poses.append(np.array([-40.0, -25.0, 8.0, 0.0, 0.0, 0.0]))
    rows = np.asarray(robot.wrench_rows)
    for X in poses:
        s = distribute_sag(robot, X, model=model)
        assert s.cables is not None
        assert s.distribution.action == "none"
        S = catenary_stiffness(robot, X, s.cables, model)
        K_fd = _wrench_fd(robot, X, s.cables.unstrained_lengths, model)[np.ix_(rows, rows)]
        err = np.abs(S.block - K_fd).max() / np.abs(K_fd).max()
        assert err < 1e-6, err
        np.testing.assert_allclose(S.K, S.K_c + S.K_r + S.K_g, rtol=0, atol=1e-9)
        # the end stiffness is symmetric, and the transverse part holds: positive definite
        C = S.end_stiffness
        np.testing.assert_allclose(C, np.swapaxes(C, 1, 2), rtol=0, atol=1e-9 * np.abs(C).max())
        assert np.all(np.linalg.eigvalsh(C)[:, 0] > 0)


@pytest.mark.parametrize(("name", "model"), CASES)
def test_vanishing_linear_mass_gives_the_straight_elastic_stiffness(
    name: str, model: GeometricModel
) -> None:
    """At μ = 1e-9 kg/m the catenary K equals the exact derivative of the straight elastic
    cables of the same unstrained lengths (Hooke's law on L_t, models.elastostatics), to
    1e-6; models.stiffness (K_a exact, K_p with E S / l_total of the strained length) within
    its strain τ / E S (here < 4e-3)."""
    robot = _sagging(name, 1e-9)
    straight = preset(name)
    X = robot.home_pose
    s = distribute_sag(robot, X, model=model)
    assert s.cables is not None
    S = catenary_stiffness(robot, X, s.cables, model)
    rows = np.asarray(robot.wrench_rows)
    cables = cables_from_unstrained(straight, s.cables.unstrained_lengths, model)
    K_el = np.empty((6, 6))
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        Fp = equilibrium_residual(straight, cables, perturb_pose(X, e), np.zeros(6))[0]
        Fm = equilibrium_residual(straight, cables, perturb_pose(X, -e), np.zeros(6))[0]
        K_el[:, j] = -(Fp - Fm) / (2 * h)
    K_el = K_el[np.ix_(rows, rows)]
    assert np.abs(S.block - K_el).max() / np.abs(K_el).max() < 1e-6
    t = s.distribution.tensions
    K_st = stiffness_matrix(straight, X, t, model).block
    strain = float((t / straight.stiffness_coefficients).max())
    assert strain < 4e-3
    assert np.abs(S.block - K_st).max() / np.abs(K_st).max() < 2 * strain
    # the axial part is the series spring E S / L_t along the cable
    np.testing.assert_allclose(
        S.axial_stiffness,
        straight.stiffness_coefficients / s.cables.unstrained_lengths,
        rtol=1e-6,
    )


def test_sag_softens_camera4_and_barely_changes_romp() -> None:
    """The figures of docs/catenary.md: with sag camera4's smallest eigenvalue drops (its far
    cables' in-plane stiffness is that of a hanging cable), ROMP's moves by < 1 %."""
    for name, lo, hi in (("romp", 0.99, 1.01), ("camera4", 0.0, 0.9)):
        robot, straight = _sagging(name), preset(name)
        X = robot.home_pose
        s = distribute_sag(robot, X)
        assert s.cables is not None
        K = catenary_stiffness(robot, X, s.cables).block
        t0 = distribute_sag(_sagging(name, 1e-9), X).distribution.tensions
        K0 = stiffness_matrix(straight, X, t0, straight.own_model).block
        e, e0 = (float(np.linalg.eigvalsh(0.5 * (A + A.T))[0]) for A in (K, K0))
        assert lo < e / e0 < hi, (name, e, e0)


def test_tension_linearisation_is_exact_at_its_point_and_first_order() -> None:
    """K(τ) ≈ constant + Σ τ_i G_i: equal to K at τ₀; at τ₀ + δ (δ ~ 1 % of τ) the error is
    second order (shrinks ~4× when δ halves)."""
    robot = _sagging("camera4")
    X = robot.home_pose
    s = distribute_sag(robot, X)
    assert s.cables is not None
    lin = tension_linearisation(robot, X, s.cables)
    assert lin is not None
    tau = s.distribution.tensions

    def model_at(t: Array) -> Array:
        return lin.constant + np.tensordot(t, lin.per_tension, axes=1)

    np.testing.assert_allclose(
        model_at(tau), catenary_stiffness(robot, X, s.cables).block, rtol=0, atol=1e-6
    )
    errs = []
    for scale in (0.02, 0.01):
        t = tau * (1 + scale * np.array([1.0, -1.0, 0.5, -0.5]))
        exact = sag_stiffness_matrix(robot, X, t)
        assert exact is not None
        errs.append(np.abs(model_at(t) - exact.block).max())
    assert errs[1] < 0.35 * errs[0]


def test_no_catenary_is_none() -> None:
    """Anchor tensions too small for a cable to hang between its ends: no stiffness."""
    robot = _sagging("camera4")
    assert sag_stiffness_matrix(robot, robot.home_pose, np.full(4, 1.0)) is None
