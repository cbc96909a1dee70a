"""The tangent's turn with the anchor tension, dθ_B/dτ_B, against central differences of the
catenary solved from its tension, and the sagging statics' first Jacobian built from it."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models import catenary_compiled as compiled
from models.catenary import solve_from_tension

Array = npt.NDArray[np.float64]


def _rate(span: Array, height: Array, tau: Array, w: Array, EA: Array | float) -> Array:
    """dθ_B/dτ_B (m,) [rad/N] of the catenaries with these anchor tensions."""
    c = solve_from_tension(span, height, tau, w, EA)
    out = np.empty(np.size(span))
    compiled.anchor_angle_rate(
        c.horizontal, c.vertical_anchor, c.unstrained_length, c.weight, c.axial_rigidity, out
    )
    return out


def test_anchor_angle_rate_matches_central_differences() -> None:
    span = np.array([3.0, 80.0, 120.0, 40.0, 10.0])
    height = np.array([1.5, 30.0, -20.0, 0.0, -8.0])
    tau = np.array([900.0, 275.0, 120.0, 60.0, 40.0])
    w = np.array([0.55, 0.7, 0.7, 0.7, 2.0])
    EA = np.array([2e5, 1e5, 1e5, 1e5, 5e4])
    rate = _rate(span, height, tau, w, EA)
    h = 1e-4 * tau
    up = solve_from_tension(span, height, tau + h, w, EA).anchor_angle
    down = solve_from_tension(span, height, tau - h, w, EA).anchor_angle
    fd = (up - down) / (2 * h)
    assert np.all(rate > 0)  # a tauter cable's anchor tangent turns up, towards the chord
    np.testing.assert_allclose(rate, fd, rtol=1e-6)


def test_anchor_angle_rate_vanishes_without_weight() -> None:
    rate = _rate(np.array([5.0]), np.array([2.0]), np.array([100.0]), np.array([1e-12]), 1e5)
    assert abs(rate[0]) < 1e-12


def test_wrench_column_rate_matches_central_differences() -> None:
    from models.catenary import cable_planes
    from models.presets import sagging_preset

    robot = sagging_preset("camera4")
    X = np.asarray(robot.home_pose, dtype=float) + np.array([7.0, -4.0, 3.0, 0.0, 0.0, 0.0])
    planes = cable_planes(robot, X, robot.own_model)
    tau = np.array([260.0, 300.0, 240.0, 280.0])
    cc = planes.catenaries(tau)
    c = cc.catenary
    out = np.empty((6, robot.m))
    compiled.wrench_column_rate(
        c.horizontal,
        c.vertical_anchor,
        c.unstrained_length,
        c.weight,
        c.axial_rigidity,
        cc.horizontal_axes,
        cc.vertical_axis,
        cc.anchors,
        out,
    )
    h = 1e-4 * tau
    fd = (planes.catenaries(tau + h).wrench_matrix - planes.catenaries(tau - h).wrench_matrix) / (
        2 * h
    )
    assert np.abs(out).max() > 1e-5  # the tangents of camera4's cables do turn
    np.testing.assert_allclose(out, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
