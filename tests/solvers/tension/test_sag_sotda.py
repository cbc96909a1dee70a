"""The SOTDA family and the ν-intermediate solution with sagging cables (solvers.tension.sag):
the answer balances the platform with catenaries re-solved from its unstrained lengths, the
corner chosen is the best corner of its polygon by the catenaries' stiffness (checked per
corner with the single-pose stiffness), and as the linear mass vanishes the choice is the
straight methods'."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from models.catenary import cable_catenaries_from_lengths, cable_planes
from models.catenary_stiffness import catenary_stiffness
from models.definition import robot_from_dict
from models.presets import preset
from models.robot import Robot
from solvers.tension import distribute
from solvers.tension.polygon import particular_and_basis, polygon_from_parametrisation
from solvers.tension.sag import distribute_sag
from tests.robots_testlib import sagging_definition

METHODS = [("sotda_corners", 0.0), ("sotda_exact", 0.0), ("intermediate", 0.5)]


def _robot(name: str, linear_mass: float | None = None) -> Robot:
    return robot_from_dict(sagging_definition(name, linear_mass))


CASES = [
    *(("romp", None, m, nu) for m, nu in METHODS),
    ("camera4", None, "sotda_exact", 0.0),
    ("camera4", (10.0, 5.0, 20.0), "intermediate", 0.5),
    ("camera4", (-20.0, 10.0, 10.0), "sotda_exact", 0.0),
]


@pytest.mark.parametrize(("name", "position", "method", "nu"), CASES)
def test_answer_balances_with_its_own_catenaries(
    name: str, position: tuple[float, ...] | None, method: str, nu: float
) -> None:
    """‖W(τ) τ + w‖ ≤ 1e-9 ‖w‖ with every catenary re-solved from the answer's unstrained
    lengths; the choice was made with the catenaries' stiffness."""
    robot = _robot(name)
    X = robot.home_pose if position is None else np.r_[position, 0.0, 0.0, 0.0]
    s = distribute_sag(robot, X, method=method, nu=nu)
    d = s.distribution
    assert d.status.value == "feasible", d.message
    assert d.details["so_stiffness"] == "catenary"
    assert d.details["stable"]
    assert s.unstrained_lengths is not None
    assert d.details["catenary"]["formulation"] == "fixed_point"
    cc = cable_catenaries_from_lengths(robot, X, s.unstrained_lengths, robot.own_model)
    W = robot.rows_of(cc.wrench_matrix, axis=-2)
    res = W @ cc.catenary.tension_anchor + d.wrench
    assert np.abs(res).max() <= 1e-9 * np.abs(d.wrench).max()


def test_corners_choose_the_best_corner_by_the_catenary_stiffness() -> None:
    """ROMP (r = 2): at the answer, every corner of the polygon of W(τ) evaluated one at a
    time (catenaries of rigidity E S − τ at that corner's tensions, catenary_stiffness): the
    answer is the corner of smallest |δp_y| and its value the one reported."""
    robot = _robot("romp")
    X = robot.home_pose
    s = distribute_sag(robot, X, method="sotda_corners")
    d = s.distribution
    assert s.cables is not None
    W = s.cables.wrench_matrix
    lo_e = np.full(8, 100.0) + np.maximum(
        s.cables.catenary.tension_anchor - s.cables.catenary.tension_exit, 0
    )
    hi_e = np.full(8, 2667.0) - np.maximum(
        s.cables.catenary.tension_exit - s.cables.catenary.tension_anchor, 0
    )
    t_p, N, _ = particular_and_basis(W, d.wrench)
    poly = polygon_from_parametrisation(t_p, N, lo_e, hi_e)
    planes = cable_planes(robot, X, robot.own_model)
    values = []
    for lam in poly.vertices:
        t = t_p + N @ lam
        cc = replace(planes, axial_rigidity=planes.axial_rigidity - t).catenaries(t)
        K = catenary_stiffness(robot, X, cc, robot.own_model).K
        values.append(np.linalg.solve(K, [0, 1.0, 0, 0, 0, 0])[1])
    best = int(np.argmin(np.abs(values)))
    np.testing.assert_allclose(d.tensions, t_p + N @ poly.vertices[best], rtol=0, atol=1e-6)
    assert d.details["so_displacement"] == pytest.approx(values[best], rel=1e-9)


@pytest.mark.parametrize(("method", "nu"), METHODS)
def test_vanishing_linear_mass_gives_the_straight_choice(method: str, nu: float) -> None:
    """μ = 1e-9 kg/m: ROMP's tensions are the straight method's (same geometric model) to
    1e-5 N; camera4's criterion, flat along its segment (both ends within 1e-8), is the
    straight one's to 1e-8."""
    for name in ("romp", "camera4"):
        robot, straight = _robot(name, 1e-9), preset(name)
        X = robot.home_pose
        s = distribute_sag(robot, X, method=method, nu=nu).distribution
        st = distribute(straight, X, method=method, nu=nu, model=straight.own_model)
        assert s.status.value == st.status.value == "feasible"
        if name == "romp":
            np.testing.assert_allclose(s.tensions, st.tensions, rtol=0, atol=1e-5)
        assert s.details["displacement"] == pytest.approx(st.details["displacement"], rel=1e-8)


def test_sag_moves_romps_stiffest_corner() -> None:
    """ROMP's stiffness along y is nearly the same at all its corners; with sag the cables
    held near t_min = 100 N are softer (their sag compliance grows as 1/H³): the platform is
    softer (larger δp_y) and the choice moves to another corner (docs/catenary.md)."""
    robot, straight = _robot("romp"), preset("romp")
    X = robot.home_pose
    s = distribute_sag(robot, X, method="sotda_corners").distribution
    st = distribute(straight, X, method="sotda_corners", model=straight.own_model)
    assert s.status.value == "feasible"
    assert np.abs(s.tensions - st.tensions).max() > 100.0
    assert s.details["displacement"] > st.details["displacement"]


def test_an_unsettled_stiffness_choice_is_a_status() -> None:
    """camera4's corners (its feasible segment turns with the tensions, the choice jumps
    between its ends): solver_error with an emergency stop and the reason, not the tangent
    formulation's extrapolated choice."""
    robot = _robot("camera4")
    d = distribute_sag(robot, robot.home_pose, method="sotda_corners").distribution
    assert d.status.value == "solver_error"
    assert d.action == "emergency_stop"
    assert "stiffness-oriented" in d.message
    assert d.details["catenary"]["formulation"] == "fixed_point"
