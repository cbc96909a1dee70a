"""The elastic catenary (models.catenary) against closed forms, an independent shooting
solution of its boundary-value problem, the straight elastic cable (its limit of vanishing
linear mass), finite differences of its stiffness, and the cable's own equilibrium."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from models.catenary import (
    cable_catenaries,
    cable_catenaries_from_lengths,
    minimum_tension,
    solve_from_length,
    solve_from_tension,
)
from models.definition import robot_from_dict, robot_to_dict
from models.errors import DefinitionError, InvalidInputError
from models.kinematics import cable_geometry
from tests.robots_testlib import sagging_definition

EA = 3.5e6  # [N]: 70 GPa × 5e-5 m²
W = 0.7  # [N/m]
# spans [m], heights [m], anchor tensions [N]: level, rising, falling, steep, short and taut
SPANS = np.array([100.0, 80.0, 50.0, 5.0, 3.0])
HEIGHTS = np.array([0.0, 30.0, -20.0, 40.0, 2.0])
TENSIONS = np.array([1000.0, 400.0, 300.0, 200.0, 500.0])


def test_level_span_matches_irvines_closed_form() -> None:
    """A level span with end forces (H, ∓w L/2): x = H L/EA + (2H/w) asinh(w L/2H), and the
    mid-span sag (τ_B − H)/w + w L²/(8 EA); the small-sag parabola w x²/(8H) within its
    O((sag/span)²) error."""
    H, L = np.array([2000.0, 500.0, 90.0]), np.array([100.0, 60.0, 120.0])
    x = H * L / EA + 2 * H / W * np.arcsinh(W * L / (2 * H))
    c = solve_from_length(x, np.zeros(3), L, W, EA)
    assert c.converged.all()
    np.testing.assert_allclose(c.horizontal, H, rtol=1e-10)
    np.testing.assert_allclose(c.vertical_anchor, -W * L / 2, rtol=1e-10)
    sag = (np.hypot(H, W * L / 2) - H) / W + W * L**2 / (8 * EA)
    np.testing.assert_allclose(c.sag, sag, rtol=1e-9)
    ratio = c.sag / x
    parabola = W * x**2 / (8 * H)
    assert np.all(np.abs(c.sag / parabola - 1) <= 3 * ratio**2 + 2 * H / EA)


def _shooting(x: float, z: float, L: float, guess: tuple[float, float]) -> tuple[float, float]:
    """(H, V_B) of the elastic catenary through (x, z) by shooting: integrate the equilibrium
    and Hooke's law ds' = (1 + τ/EA) ds along the unstrained arc (DOP853), root-find the end."""

    def end(v: np.ndarray) -> np.ndarray:
        H, VB = v

        def rhs(s: float, _y: np.ndarray) -> list[float]:
            V = VB + W * s
            tau = np.hypot(H, V)
            return [H / tau + H / EA, V / tau + V / EA]

        sol = solve_ivp(rhs, (0.0, L), [0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-13)
        return sol.y[:, -1] - [x, z]

    H, VB = fsolve(end, guess, xtol=1e-12)
    return float(H), float(VB)


def test_from_length_matches_an_independent_shooting_solution() -> None:
    """solve_from_length agrees with a shooting solution of the boundary-value problem to
    1e-9 relative (end forces)."""
    c0 = solve_from_tension(SPANS, HEIGHTS, TENSIONS, W, EA)
    c = solve_from_length(SPANS, HEIGHTS, c0.unstrained_length, W, EA)
    assert c.converged.all()
    for i in range(SPANS.size):
        H, VB = _shooting(
            SPANS[i],
            HEIGHTS[i],
            c.unstrained_length[i],
            (0.9 * c.horizontal[i], 0.9 * c.vertical_anchor[i]),
        )
        scale = c.tension_anchor[i]
        assert abs(H - c.horizontal[i]) <= 1e-9 * scale
        assert abs(VB - c.vertical_anchor[i]) <= 1e-9 * scale


def test_from_tension_and_from_length_are_inverse() -> None:
    """The anchor tension returned by solve_from_length at solve_from_tension's length is the
    tension asked for (1e-10 relative), and the end of the cable is where it must be."""
    c = solve_from_tension(SPANS, HEIGHTS, TENSIONS, W, EA)
    assert c.converged.all()
    np.testing.assert_allclose(c.tension_anchor, TENSIONS, rtol=1e-14)
    x, z = c.position(c.unstrained_length)
    np.testing.assert_allclose(x, SPANS, rtol=0, atol=1e-11)
    np.testing.assert_allclose(z, HEIGHTS, rtol=0, atol=1e-11)
    back = solve_from_length(SPANS, HEIGHTS, c.unstrained_length, W, EA)
    np.testing.assert_allclose(back.tension_anchor, TENSIONS, rtol=1e-10)


@pytest.mark.parametrize("weight", [1e-13, 1e-10])
def test_vanishing_linear_mass_is_the_straight_elastic_cable(weight: float) -> None:
    """w → 0: L = chord / (1 + τ/EA) and the tangent is the chord, to 1e-9 (relative, rad)."""
    c = solve_from_tension(SPANS, HEIGHTS, TENSIONS, weight, EA)
    chord = np.hypot(SPANS, HEIGHTS)
    np.testing.assert_allclose(c.unstrained_length, chord / (1 + TENSIONS / EA), rtol=1e-9)
    assert np.all(c.chord_tangent_angle <= 1e-9)
    np.testing.assert_allclose(c.tension_exit, TENSIONS, rtol=1e-9)


def test_departure_from_straight_is_first_order_in_the_mass() -> None:
    """The chord–tangent angle and the length change are O(w): halving w halves them
    (to 1 %), the angle is w x / (2 τ) (the parabolic estimate, to 1e-3), and the length
    change is at most first order (second order on a level span)."""
    chord = np.hypot(SPANS, HEIGHTS)
    straight = chord / (1 + TENSIONS / EA)
    a, b = (solve_from_tension(SPANS, HEIGHTS, TENSIONS, w, EA) for w in (1e-3, 5e-4))
    np.testing.assert_allclose(a.chord_tangent_angle / b.chord_tangent_angle, 2.0, rtol=1e-2)
    cos_chord = SPANS / chord
    estimate = 1e-3 * chord * cos_chord / (2 * TENSIONS)
    np.testing.assert_allclose(a.chord_tangent_angle, estimate, rtol=1e-3)
    c, d = (solve_from_tension(SPANS, HEIGHTS, TENSIONS, w, EA) for w in (2e-6, 1e-6))
    dc, dd = (c.unstrained_length - straight) / 2e-6, (d.unstrained_length - straight) / 1e-6
    level = np.abs(HEIGHTS) == 0  # no first-order term on a level span: by symmetry
    np.testing.assert_allclose(dc[~level], dd[~level], rtol=1e-2)
    assert np.all(np.abs(dc[level]) <= 2.01 * np.abs(dd[level]))


def test_stiffness_matches_finite_differences() -> None:
    """K = d(H, V_B)/d(x, z) at fixed L against central differences of solve_from_length
    (1e-6 relative to ‖K‖), and symmetric."""
    c = solve_from_tension(SPANS, HEIGHTS, TENSIONS, W, EA)
    K = c.stiffness
    np.testing.assert_allclose(K, np.swapaxes(K, 1, 2), rtol=1e-9)
    h = 1e-6
    for j, (dx, dz) in enumerate([(h, 0.0), (0.0, h)]):
        p = solve_from_length(SPANS + dx, HEIGHTS + dz, c.unstrained_length, W, EA)
        m = solve_from_length(SPANS - dx, HEIGHTS - dz, c.unstrained_length, W, EA)
        fd = np.stack(
            [
                (p.horizontal - m.horizontal) / (2 * h),
                (p.vertical_anchor - m.vertical_anchor) / (2 * h),
            ],
            axis=1,
        )
        scale = np.linalg.norm(K, axis=(1, 2))
        assert np.all(np.abs(fd - K[:, :, j]).max(axis=1) <= 1e-6 * scale)


def test_end_forces_differ_by_the_cable_weight() -> None:
    """Each cable of a sagging ROMP and camera4 is in equilibrium: F_A + F_B = −w L e_z (3D,
    1e-12 relative), and its end tensions satisfy τ_A² − τ_B² = V_A² − V_B²."""
    for name in ("romp", "camera4"):
        robot = robot_from_dict(sagging_definition(name))
        t = np.full(robot.m, 0.5 * (robot.t_min[0] + robot.t_max[0]))
        cc = cable_catenaries(robot, robot.home_pose, t, robot.own_model)
        assert cc.converged
        c = cc.catenary
        total = cc.anchor_forces + cc.exit_forces
        weight = -(c.weight * c.unstrained_length)[:, None] * cc.vertical_axis
        np.testing.assert_allclose(total, weight, rtol=0, atol=1e-12 * t.max())
        np.testing.assert_allclose(
            c.tension_exit**2 - c.tension_anchor**2,
            c.vertical_exit**2 - c.vertical_anchor**2,
            rtol=1e-9,
        )


def test_robot_lengths_round_trip_and_model_ii_adds_the_wrap() -> None:
    """Unstrained total lengths from the tensions give those tensions back
    (cable_catenaries_from_lengths, 1e-9 relative); with model II they contain the sheave wrap
    and exceed the catenary part by it (at the exit tension's strain)."""
    robot = robot_from_dict(sagging_definition("romp"))
    X = robot.home_pose
    t = np.linspace(300.0, 1500.0, robot.m)
    for model in ("I", "II"):
        cc = cable_catenaries(robot, X, t, model)
        back = cable_catenaries_from_lengths(robot, X, cc.unstrained_lengths, model)
        np.testing.assert_allclose(back.catenary.tension_anchor, t, rtol=1e-9)
    geom = cable_geometry(robot, X, "II")
    cc = cable_catenaries(robot, X, t, "II")
    extra = cc.unstrained_lengths - cc.catenary.unstrained_length
    np.testing.assert_allclose(
        extra, geom.wrap_lengths / (1 + cc.catenary.tension_exit / robot.stiffness_coefficients)
    )


def test_no_catenary_below_the_minimum_tension_is_a_flag_not_an_exception() -> None:
    """A 100 m level span of 0.7 N/m cannot be held with 50 N at its end (the minimum is
    (w x/2) min cosh(a)/a ≈ 63 N): ``converged`` is False, nothing is raised."""
    c = solve_from_tension([100.0, 100.0], [0.0, 0.0], [50.0, 100.0], W, EA)
    assert c.converged.tolist() == [False, True]


def test_bad_inputs_name_their_field() -> None:
    with pytest.raises(InvalidInputError) as err:
        solve_from_tension([1.0], [0.0], [-1.0], W, EA)
    assert err.value.field == "tension"
    with pytest.raises(InvalidInputError) as err:
        solve_from_length([-1.0], [0.0], [1.0], W, EA)
    assert err.value.field == "span"
    with pytest.raises(InvalidInputError) as err:
        solve_from_length([1.0], [np.nan], [1.0], W, EA)
    assert err.value.field == "height"


def test_definition_carries_the_cable_model() -> None:
    """cable_model and cable_material.linear_mass load, round-trip, and are checked: a
    catenary robot needs a positive linear mass on every cable and is not planar; a straight
    robot serialises as before (no new keys)."""
    d = sagging_definition("camera4")
    robot = robot_from_dict(d)
    assert robot.cable_model == "catenary"
    assert robot.sags
    np.testing.assert_allclose(robot.cable_weight, 0.072 * 9.81)
    again = robot_from_dict(robot_to_dict(robot))
    assert again.cable_model == "catenary"
    np.testing.assert_array_equal(again.linear_mass, robot.linear_mass)
    assert again.without_cable(0).linear_mass.shape == (3,)
    d["cable_material"]["linear_mass"] = [0.07, 0.07, 0.0, 0.07]
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(d)
    assert err.value.field == "cable_material.linear_mass"
    d["cable_model"] = "rope"
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(d)
    assert err.value.field == "cable_model"
    plain = robot_from_dict(sagging_definition("romp") | {"cable_model": "straight"})
    assert plain.cable_model == "straight"
    from models.presets import preset

    assert "cable_model" not in robot_to_dict(preset("romp"))
    assert "linear_mass" not in robot_to_dict(preset("romp"))["cable_material"]


def test_minimum_tension_is_the_fold_and_below_the_span_weight() -> None:
    """The level-span minimum is (w x/2) min cosh(a)/a (a ≈ 1.1997, tanh a = 1/a), 1e-9; a
    little above it a catenary exists, a little below none; it never exceeds w (x + |h|)."""
    tau = minimum_tension([100.0], [0.0], [W])
    a = 1.19967864025773  # root of a tanh(a) = 1
    assert abs(tau[0] - W * 50.0 * np.cosh(a) / a) <= 1e-9 * tau[0]
    c = solve_from_tension([100.0, 100.0], [0.0, 0.0], [1.001 * tau[0], 0.999 * tau[0]], W, 1e12)
    assert c.converged.tolist() == [True, False]
    h = np.linspace(-200.0, 200.0, 81)
    assert np.all(minimum_tension(np.ones_like(h), h, 1.0) < 1.0 + np.abs(h))


def test_straight_robot_with_linear_mass_is_warned_when_it_sags() -> None:
    """camera4 with straight cables but 0.072 kg/m: warned (about 29° at t_min = 50 N over
    its ~80 m spans, w x / 2 t_min); with the catenary model, or without linear mass (the
    presets), no such warning."""
    d = sagging_definition("camera4")
    d["cable_model"] = "straight"
    warned = [w for w in robot_from_dict(d).warnings if "sags" in w]
    assert len(warned) == 1
    assert "consider cable_model: catenary" in warned[0]
    assert not [w for w in robot_from_dict(sagging_definition("camera4")).warnings if "sags" in w]
    from models.presets import preset

    assert not [w for w in preset("camera4").warnings if "sags" in w]


def test_warmup_loads_the_compiled_solves() -> None:
    """The service's warm-up entry runs every compiled per-cable solve once, without error."""
    from models.catenary import warmup

    warmup()
