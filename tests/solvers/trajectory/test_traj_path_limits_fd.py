"""Every path type respects the v, a, j limits with default settings.

Property: sampled at 1 kHz, the finite differences of the pose coordinates X(t) (first, second
and third differences over h = 1 ms) stay within the per-coordinate limits. A k-th difference
is a positive-kernel average of the k-th derivative, so it is bounded by the limit whenever the
derivative is; a tolerance covers rounding (≈ 8 ε |X| / h³ ≈ 1e-5 for the jerk). A curvature
jump passed at speed shows up as a jerk of ṡ² Δκ / h (the old circular blends: 109 × the limit).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.presets import preset
from solvers.trajectory import (
    Arc,
    Limits,
    Line,
    Path,
    line,
    parse_gcode,
    plan_path,
    reference_limits,
    reference_path,
    rotation,
    waypoints,
)

ROMP = preset("romp")
ROWC = preset("rowc")
LIM = Limits.uniform(0.5, 0.3, 1.0)
H = 1e-3
CORNERS = np.array([[-0.5, -1.0, 1.0], [0.5, -1.0, 1.0], [0.5, 0.5, 1.3], [-0.3, 1.0, 1.0]])


def _fd_peaks(traj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, traj.duration + H / 2, H)
    X = traj.pose(t)
    return (
        np.abs(np.diff(X, 1, axis=0)).max(axis=0) / H,
        np.abs(np.diff(X, 2, axis=0)).max(axis=0) / H**2,
        np.abs(np.diff(X, 3, axis=0)).max(axis=0) / H**3,
    )


def _line_arc_line() -> Path:
    a = np.array([-0.6, -1.0, 1.0])
    b = np.array([0.0, -1.0, 1.0])
    arc = Arc.through(b, [0.3, -0.7, 1.0], [0.0, -0.4, 1.0])
    end = arc.evaluate(np.array([arc.length]))[0][0]
    tang = arc.tangent(True)
    return Path((line(a, b), arc, Line(end, np.r_[end[:3] + 0.4 * tang, 0, 0, 0])))


PATHS = {
    "line": lambda: (ROMP, Path((line([0, 0, 1.0], [0.5, 0.3, 1.2]),)), LIM, None),
    "polyline_corners": lambda: (ROMP, waypoints(CORNERS), LIM, None),
    "waypoints_blend_default": lambda: (ROMP, waypoints(CORNERS, blend_radius=0.3), LIM, None),
    "waypoints_blend_arc": lambda: (
        ROMP,
        waypoints(CORNERS, blend_radius=0.3, blend="arc"),
        LIM,
        None,
    ),
    "line_arc_line_segments": lambda: (ROMP, _line_arc_line(), LIM, None),
    "gcode": lambda: (
        ROMP,
        parse_gcode("G0 X0 Y0 Z1000\nG1 X300 F3000\nG1 Y400\nG1 X0 Y0"),
        LIM,
        None,
    ),
    "romp_reference_one_way": lambda: (
        ROMP,
        reference_path("romp_pick_and_place_one_way"),
        reference_limits("romp_pick_and_place")[0],
        30.0,
    ),
    "rowc_reference_line": lambda: (
        ROWC,
        reference_path("rowc_line"),
        *reference_limits("rowc_line"),
    ),
    "rotation_then_slerp_arc": lambda: (
        ROMP,
        Path(
            (
                rotation([0.3, 0.0, 1.0, 0, 0, 0], [0, 0, 0.4]),
                Arc.through(
                    [0.3, 0.0, 1.0],
                    [0.0, 0.3, 1.0],
                    [-0.3, 0.0, 1.0],
                    orientation=[0, 0, 0.4],
                    end_orientation=[0.1, 0, -0.2],
                ),
                Line(
                    np.array([-0.3, 0.0, 1.0, 0.1, 0, -0.2]),
                    np.array([-0.3, -0.5, 1.1, 0, 0, 0]),
                    slerp=True,
                ),
            )
        ),
        Limits.uniform(0.5, 0.3, 1.0, max_angular_velocity=0.5),
        None,
    ),
}


@pytest.mark.parametrize("name", sorted(PATHS))
def test_path_respects_limits_by_finite_differences(name: str) -> None:
    robot, path, lim, duration = PATHS[name]()
    traj = plan_path(robot, path, lim, duration=duration)
    assert traj.ok
    v, a, j = _fd_peaks(traj)
    assert np.all(v <= lim.max_velocity * (1 + 1e-6) + 1e-6), (name, v)
    assert np.all(a <= lim.max_acceleration * (1 + 1e-6) + 1e-4), (name, a)
    assert np.all(j <= lim.max_jerk * (1 + 1e-6) + 1e-3), (name, j)


def test_old_circular_blend_without_stops_breaks_the_jerk_limit() -> None:
    """Regression: blend_radius 0.3, limits 0.5 / 0.3 / 1, circular blends passed at speed:
    the FD jerk is ≈ 109 × the limit; plan_path says so in ``message``."""
    traj = plan_path(
        ROMP, waypoints(CORNERS, blend_radius=0.3, blend="arc"), LIM, stop_at_curvature_jumps=False
    )
    _, _, j = _fd_peaks(traj)
    assert j.max() > 50.0
    assert "curvature jump" in traj.message


@settings(max_examples=10, deadline=None)
@given(
    pts=st.lists(
        st.tuples(st.floats(-0.8, 0.8), st.floats(-1.5, 1.5), st.floats(0.8, 1.8)),
        min_size=3,
        max_size=5,
        unique=True,
    ),
    blend=st.sampled_from([0.05, 0.3]),
)
def test_property_random_blended_polylines_keep_the_limits(pts, blend) -> None:
    """Any polyline with (default, clothoid) blends keeps v, a, j by 1 kHz finite differences."""
    P = np.array(pts)
    if np.min(np.linalg.norm(np.diff(P, axis=0), axis=1)) < 0.05:
        return
    traj = plan_path(ROMP, waypoints(P, blend_radius=blend), LIM)
    assert traj.ok
    v, a, j = _fd_peaks(traj)
    assert np.all(v <= LIM.max_velocity * (1 + 1e-6) + 1e-6)
    assert np.all(a <= LIM.max_acceleration * (1 + 1e-6) + 1e-4)
    assert np.all(j <= LIM.max_jerk * (1 + 1e-6) + 1e-3)
