"""Tension distribution with sagging cables (solvers.tension.sag): the fixed point balances
the platform with the catenaries' own end forces, computed independently from the returned
unstrained lengths; the bounds hold at both ends of every cable; the straight answer is the
limit of vanishing linear mass; ROMP barely sags, camera4 does."""

from __future__ import annotations

import numpy as np
import pytest

from models.catenary import cable_catenaries_from_lengths
from models.definition import robot_from_dict
from models.errors import UnsupportedError
from models.presets import preset
from models.robot import Robot
from models.statics import wrench_to_balance
from solvers.tension import distribute
from solvers.tension.result import Status
from solvers.tension.sag import distribute_sag
from tests.robots_testlib import sagging_definition

METHODS = [
    "barycenter",
    "qp_min_norm",
    "closed_form",
    "pseudo_inverse",
    "analytic_centre",
    "qp_reference",
    "qp_stiffness",
]


def _robot(name: str, linear_mass: float | None = None) -> Robot:
    return robot_from_dict(sagging_definition(name, linear_mass))


def _platform_wrench(robot: Robot, pose: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Σ [F_B,i ; (R b_i) × F_B,i] (rows of the robot) of the catenaries of unstrained
    lengths L, solved from the lengths (not from the tensions the distribution returned)."""
    cc = cable_catenaries_from_lengths(robot, pose, L, robot.own_model)
    assert cc.converged
    f = cc.anchor_forces
    total = np.concatenate([f.sum(axis=0), np.cross(cc.anchors, f).sum(axis=0)])
    return robot.rows_of(total)


@pytest.mark.parametrize(
    ("name", "pose_name"), [("romp", "home"), ("camera4", "home"), ("camera4", "corner_flag")]
)
@pytest.mark.parametrize("method", METHODS)
def test_equilibrium_with_independent_catenaries(name: str, pose_name: str, method: str) -> None:
    """‖W(τ) τ + w‖ ≤ 1e-9 ‖w‖ with the end forces of catenaries solved from the returned
    unstrained lengths, and t_min ≤ τ_B, τ_A ≤ t_max at every cable (feasible answers)."""
    robot = _robot(name)
    X = robot.reference_poses[pose_name]
    s = distribute_sag(robot, X, method=method)
    d = s.distribution
    if method in ("pseudo_inverse", "closed_form") and pose_name == "corner_flag":
        # the bound-blind forms: no applicable answer there (none with straight cables
        # either), and never an exception
        assert d.action == "emergency_stop" or d.feasible
        return
    assert s.converged, d.message
    assert d.status in (Status.FEASIBLE, Status.DEGENERATE), d.message
    w = robot.rows_of(wrench_to_balance(robot, X))
    residual = _platform_wrench(robot, X, s.unstrained_lengths) + w
    assert np.abs(residual).max() <= 1e-9 * np.abs(w).max()
    np.testing.assert_allclose(s.cables.catenary.tension_anchor, d.tensions, rtol=1e-12)
    for ends in (d.tensions, s.exit_tensions):
        assert np.all(ends >= robot.t_min - 1e-9)
        assert np.all(ends <= robot.t_max + 1e-9)
    figures = d.details["catenary"]
    assert figures["converged"]
    assert figures["iterations"] == s.iterations <= 25


@pytest.mark.parametrize("method", ["barycenter", "qp_min_norm", "closed_form"])
def test_vanishing_linear_mass_gives_the_straight_answer(method: str) -> None:
    """ROMP with μ = 1e-9 kg/m: the tensions of the straight model (model II) within 1e-6 N."""
    robot = _robot("romp", 1e-9)
    X = robot.home_pose
    s = distribute_sag(robot, X, method=method)
    straight = distribute(robot, X, method=method, model="II")
    np.testing.assert_allclose(s.distribution.tensions, straight.tensions, rtol=0, atol=1e-6)


def test_romp_barely_sags_camera4_does() -> None:
    """ROMP (steel, ~3 m spans): tensions within 0.5 % of the straight ones, sag ratios below
    1e-3; camera4 (aramid, ~80 m spans): barycenter tensions ~50 % higher, sag ratio > 1 %,
    unstrained lengths ~0.1 m longer than the straight elastic cable's."""
    romp = _robot("romp")
    s = distribute_sag(romp, romp.home_pose)
    st = distribute(romp, romp.home_pose, model="II")
    assert np.all(np.abs(s.distribution.tensions / st.tensions - 1) <= 5e-3)
    assert s.cables.catenary.sag_ratio.max() <= 1e-3
    cam = _robot("camera4")
    s = distribute_sag(cam, cam.home_pose)
    st = distribute(cam, cam.home_pose)
    assert np.all(s.distribution.tensions / st.tensions - 1 >= 0.3)
    assert s.cables.catenary.sag_ratio.min() >= 1e-2
    straight_L = np.linalg.norm(cam.exit_points - cam.home_pose[:3], axis=1) / (
        1 + st.tensions / cam.stiffness_coefficients
    )
    assert np.all(s.unstrained_lengths - straight_L >= 0.05)


def test_the_grid_form_is_refused_with_the_reason() -> None:
    """sotda_grid's discrete choice moves with the polygon (test_sag_sotda.py serves the
    other SOTDA forms)."""
    robot = _robot("romp")
    with pytest.raises(UnsupportedError) as err:
        distribute_sag(robot, robot.home_pose, method="sotda_grid")
    assert err.value.field == "method"
    assert "grid" in err.value.message


def test_a_straight_robot_without_linear_mass_is_refused() -> None:
    with pytest.raises(UnsupportedError) as err:
        distribute_sag(preset("romp"), preset("romp").home_pose)
    assert err.value.field == "cable_material.linear_mass"


def test_the_iteration_bound_is_a_status() -> None:
    """One pass is not enough on camera4: the answer is solver_error naming the count, with
    an emergency stop, no exception."""
    cam = _robot("camera4")
    s = distribute_sag(cam, cam.home_pose, max_iterations=1)
    assert not s.converged
    assert s.distribution.status is Status.SOLVER_ERROR
    assert s.distribution.action == "emergency_stop"
    assert "1 iterations" in s.distribution.message


def test_too_heavy_to_hang_within_t_max_is_infeasible() -> None:
    """A tension ceiling below what a 80 m aramid cable needs to hang is infeasible, saying
    which cable and how much it needs."""
    cam = _robot("camera4")
    s = distribute_sag(cam, cam.home_pose, t_min=1.0, t_max=20.0)
    assert s.distribution.status is Status.INFEASIBLE
    assert "its own weight needs at least" in s.distribution.message


def test_lengths_along_a_path_are_the_statics_lengths() -> None:
    """sag_lengths along a straight camera4 path: each row is distribute_sag's unstrained
    lengths at that pose (1e-12 m), and the catenaries of those lengths hold the platform
    (equilibrium 1e-9 relative); lengths vary smoothly along the path."""
    from solvers.tension.sag import sag_lengths

    cam = _robot("camera4")
    poses = np.array([[x, 0.5 * x, 20.0 - 0.1 * x, 0, 0, 0] for x in np.linspace(-20, 20, 5)])
    out = sag_lengths(cam, poses)
    assert all(s is Status.FEASIBLE for s in out.statuses)
    for k, X in enumerate(poses):
        s = distribute_sag(cam, X)
        np.testing.assert_allclose(
            out.unstrained_lengths[k], s.unstrained_lengths, rtol=0, atol=1e-12
        )
        w = cam.rows_of(wrench_to_balance(cam, X))
        residual = _platform_wrench(cam, X, out.unstrained_lengths[k]) + w
        assert np.abs(residual).max() <= 1e-9 * np.abs(w).max()
    steps = np.abs(np.diff(out.unstrained_lengths, axis=0))
    assert steps.max() <= 20.0  # 10 m of path between samples: no jump


#: camera4 poses where the fixed point of Φ stalls for the methods below (the far cables
#: hang near their minimum tension, a slice corner and two interior points)
STALLING = [(-47.2, -29.25, 5.0), (-23.6, -9.75, 20.0), (23.6, -29.25, 5.0)]


@pytest.mark.parametrize("point", STALLING)
@pytest.mark.parametrize(
    "method", ["qp_min_norm", "qp_reference", "closed_form_improved", "smooth_slack"]
)
def test_stalled_fixed_points_settle_on_the_tangent(
    point: tuple[float, float, float], method: str
) -> None:
    """Where the fixed point stalls, the method's choice on the tangent of the equilibrium set
    settles: feasible, ‖W(τ) τ + w‖ ≤ 1e-9 ‖w‖ with catenaries re-solved from the returned
    lengths, both ends within the bounds, and the formulation named."""
    robot = _robot("camera4")
    X = np.array([*point, 0.0, 0.0, 0.0])
    s = distribute_sag(robot, X, method=method)
    d = s.distribution
    assert s.converged, d.message
    assert d.status in (Status.FEASIBLE, Status.DEGENERATE), d.message
    assert d.details["catenary"]["formulation"] in ("fixed_point", "tangent")
    w = robot.rows_of(wrench_to_balance(robot, X))
    residual = _platform_wrench(robot, X, s.unstrained_lengths) + w
    assert np.abs(residual).max() <= 1e-9 * np.abs(w).max()
    assert s.cables is not None
    c = s.cables.catenary
    for ends in (c.tension_anchor, c.tension_exit):
        assert np.all(ends >= robot.t_min * (1 - 1e-9))
        assert np.all(ends <= robot.t_max * (1 + 1e-9))


def test_tangent_formulation_is_used_where_the_fixed_point_stalls() -> None:
    """qp_reference at camera4's slice corner: the fixed point does not settle, the tangent
    formulation does."""
    robot = _robot("camera4")
    s = distribute_sag(robot, np.array([*STALLING[0], 0.0, 0.0, 0.0]), method="qp_reference")
    assert s.converged
    assert s.distribution.details["catenary"]["formulation"] == "tangent"


@pytest.mark.parametrize("name", ["romp", "camera4"])
def test_fast_barycenter_is_the_methods_barycenter(name: str) -> None:
    """The fixed point's fast barycenter (segment midpoint at r = 1, polygon centroid at
    r = 2) equals the full method's tensions on the same raw problem."""
    from solvers.tension.problem import solve_problem
    from solvers.tension.sag import barycenter_tensions

    robot = _robot(name)
    X = robot.home_pose
    s = distribute_sag(robot, X)
    assert s.cables is not None
    W = robot.rows_of(s.cables.wrench_matrix, axis=-2)
    w = robot.rows_of(wrench_to_balance(robot, X))
    full = solve_problem(W, w, robot.t_min, robot.t_max, method="barycenter")
    fast = barycenter_tensions(W, w, robot.t_min, robot.t_max)
    assert fast is not None
    np.testing.assert_allclose(fast, full.tensions, rtol=0, atol=1e-9 * robot.t_max.max())
    assert barycenter_tensions(W, w, robot.t_max * 2, robot.t_max * 3) is None  # empty
