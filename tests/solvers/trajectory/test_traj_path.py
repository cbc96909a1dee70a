"""Geometric paths, G-code, and jerk-limited time scaling along them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError, UnsupportedError
from models.presets import preset
from solvers.trajectory import (
    Arc,
    Limits,
    Path,
    parse_gcode,
    plan_path,
    reference_limits,
    reference_path,
    romp_points,
    sample,
    waypoints,
)
from solvers.trajectory.path import Line

ROMP = preset("romp")
ROWC = preset("rowc")


def _distance_to_romp_path(P: np.ndarray) -> np.ndarray:
    """Distance of points (N, 3) to the ROMP geometry, computed independently of Path."""
    pts = romp_points()
    A, B, C, D, E = (pts[k] for k in "ABCDE")

    # vertical lines AB, DE
    def seg_dist(p, a, b):
        ab = b - a
        u = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
        return np.linalg.norm(p - (a + u[:, None] * ab), axis=1)

    d_ab, d_de = seg_dist(P, A, B), seg_dist(P, D, E)
    # circle through B, C, D: centre below C on the vertical through C
    h = np.linalg.norm((D - B)[:2]) / 2
    R = (h**2 + 0.3**2) / (2 * 0.3)
    centre = C - np.array([0, 0, R])
    horiz = (D - B)[:2] / np.linalg.norm((D - B)[:2])
    n = np.array([-horiz[1], horiz[0], 0.0])  # plane normal
    rel = P - centre
    off_plane = rel @ n
    in_plane = rel - off_plane[:, None] * n
    d_arc = np.hypot(off_plane, np.linalg.norm(in_plane, axis=1) - R)
    d_arc = np.where(P[:, 2] >= B[2] - 1e-9, d_arc, np.inf)
    return np.minimum(np.minimum(d_ab, d_de), d_arc)


def test_romp_reference_path_is_followed_within_1e6_m() -> None:
    path = reference_path("romp_pick_and_place")
    lim, T = reference_limits("romp_pick_and_place")
    traj = plan_path(ROMP, path, lim, duration=T)
    assert traj.ok
    assert traj.duration == pytest.approx(60.0, abs=1e-6)
    t = np.arange(0.0, traj.duration, 0.002)
    X, Xd, Xdd, Xddd = traj.euler_derivatives(t)
    assert _distance_to_romp_path(X[:, :3]).max() <= 1e-6
    np.testing.assert_allclose(X[:, 3:], 0.0)
    # each way takes 30 s: the platform is at E (at rest) at t = 30 s
    XE = traj.euler_derivatives(np.array([30.0]))
    np.testing.assert_allclose(XE[0][0, :3], romp_points()["E"], atol=1e-6)
    np.testing.assert_allclose(XE[1][0], 0.0, atol=1e-9)
    # Cartesian limits at every sample
    tol = 1e-9
    assert (np.abs(Xd) <= lim.max_velocity + tol).all()
    assert (np.abs(Xdd) <= lim.max_acceleration + tol).all()
    assert (np.abs(Xddd) <= lim.max_jerk + tol).all()


def test_romp_path_is_continuous_in_position_velocity_acceleration() -> None:
    path = reference_path("romp_pick_and_place_one_way")
    lim, T = reference_limits("romp_pick_and_place_one_way")
    traj = plan_path(ROMP, path, lim, duration=T)
    # around every profile breakpoint and every segment joint
    times = list(traj.profile.starts.ravel())
    for s_joint in path.offsets[1:-1]:
        i = np.searchsorted(traj.profile.evaluate(np.linspace(0, T, 60001))[0][:, 0], s_joint)
        times.append(i * T / 60000)
    h = 1e-7
    for t0 in times:
        if not h < t0 < T - h:
            continue
        b = traj.euler_derivatives(np.array([t0 - h]))
        a = traj.euler_derivatives(np.array([t0 + h]))
        assert np.abs(b[0] - a[0]).max() < 1e-6
        assert np.abs(b[1] - a[1]).max() < 1e-6
        assert np.abs(b[2] - a[2]).max() < 1e-5


def test_rowc_gcode_line() -> None:
    path = reference_path("rowc_line")
    assert all(isinstance(s, Line) for s in path.segments)
    np.testing.assert_allclose(path.start[:3], [1.0, 0.35, 0.59])
    lim, _ = reference_limits("rowc_line")
    traj = plan_path(ROWC, path, lim)
    s = sample(ROWC, traj, model="I")
    assert np.abs(s.twist[:, 0]).max() == pytest.approx(0.1, rel=1e-6)
    assert np.abs(s.acceleration[:, 0]).max() <= 0.2 + 1e-9
    np.testing.assert_allclose(s.pose[:, 1:3], [[0.35, 0.59]] * s.n, atol=1e-12)
    assert s.feasibility.value == "feasible"


def test_gcode_subset() -> None:
    text = """N10 G21 G90 (mm, absolute)
    G0 X100 Y200 Z1000
    G1 X200 F600 ; 10 mm/s
    G91
    G1 Y50
    G20 G1 Z1
    """
    p = parse_gcode(text)
    ends = [s.end[:3] for s in p.segments]
    np.testing.assert_allclose(ends[0], [0.2, 0.2, 1.0])
    np.testing.assert_allclose(ends[1], [0.2, 0.25, 1.0])
    np.testing.assert_allclose(ends[2], [0.2, 0.25, 1.0254])
    assert p.segments[0].feed == pytest.approx(0.01)
    with pytest.raises(UnsupportedError) as err:
        parse_gcode("G2 X1 Y1 I1")
    assert err.value.field == "gcode"
    with pytest.raises(InvalidInputError):
        parse_gcode("G21\n")


def test_feed_caps_the_path_speed() -> None:
    p = parse_gcode("G0 X0 Y0 Z1000\nG1 X500 F1200", start=None)  # 20 mm/s
    traj = plan_path(ROMP, p, Limits.uniform(0.5, 1.0, 10.0))
    s = sample(ROMP, traj, feasibility=False)
    assert np.abs(s.twist[:, 0]).max() == pytest.approx(0.02, rel=1e-9)


def test_arc_through_three_points_and_blends() -> None:
    arc = Arc.through([0, 0, 1], [1, 1, 1], [2, 0, 1])
    np.testing.assert_allclose(arc.center, [1, 0, 1], atol=1e-12)
    assert arc.radius == pytest.approx(1.0)
    assert arc.angle == pytest.approx(np.pi)
    X = arc.evaluate(np.array([arc.length]))[0][0]
    np.testing.assert_allclose(X[:3], [2, 0, 1], atol=1e-12)
    # circular blend: tangent continuous, the path passes the corner at r (1/cos(θ/2) − 1);
    # the curvature jumps at both ends of the arc, where the platform stops by default
    pts = [[0, 0, 1], [1, 0, 1], [1, 1, 1]]
    path = waypoints(pts, blend_radius=0.2, blend="arc")
    assert len(path.chunks()) == 3
    assert len(path.chunks(stop_at_curvature_jumps=False)) == 1
    traj = plan_path(ROMP, path, Limits.uniform(0.5, 1.0, 10.0))
    t = np.arange(0, traj.duration, 0.002)
    X, Xd, Xdd, _ = traj.euler_derivatives(t)
    assert np.abs(Xdd[:, :3]).max() <= 1.0 + 1e-9
    corner_gap = np.linalg.norm(X[:, :3] - [1, 0, 1], axis=1).min()
    assert corner_gap == pytest.approx(0.2 * (np.sqrt(2) - 1), rel=1e-3)
    # clothoid blend (default): same tangent points, curvature continuous, no stop needed,
    # closer to the corner than the arc
    path = waypoints(pts, blend_radius=0.2)
    assert len(path.chunks()) == 1
    traj = plan_path(ROMP, path, Limits.uniform(0.5, 1.0, 10.0))
    X = traj.pose(np.linspace(0, traj.duration, 20001))
    gap = np.linalg.norm(X[:, :3] - [1, 0, 1], axis=1).min()
    assert 0.0 < gap < corner_gap


def test_reversed_path_and_invalid_paths() -> None:
    p = reference_path("romp_pick_and_place_one_way")
    r = p.reversed()
    np.testing.assert_allclose(r.start, p.end, atol=1e-12)
    np.testing.assert_allclose(r.end, p.start, atol=1e-12)
    s = np.linspace(0, p.length, 101)
    np.testing.assert_allclose(r.evaluate(p.length - s)[0], p.evaluate(s)[0], atol=1e-9)
    outside = Path((Line(np.array([0, 0, 1.0, 0, 0, 0]), np.array([0, 0, 5.0, 0, 0, 0])),))
    with pytest.raises(InvalidInputError) as err:
        plan_path(ROMP, outside, Limits.uniform(0.5, 1, 10))
    assert err.value.field == "path"
    with pytest.raises(InvalidInputError):
        reference_path("nope")


@settings(max_examples=15, deadline=None)
@given(
    pts=st.lists(
        st.tuples(st.floats(-0.8, 0.8), st.floats(-1.5, 1.5), st.floats(0.8, 1.8)),
        min_size=2,
        max_size=5,
        unique=True,
    ),
    blend=st.sampled_from([0.0, 0.05, 0.3]),
)
def test_property_blended_waypoints_respect_cartesian_limits(pts, blend) -> None:
    """For any polyline with blends, every 2 ms sample respects the per-axis v/a/j limits,
    and the motion starts and ends at rest at the first and last waypoint."""
    P = np.array(pts)
    if np.min(np.linalg.norm(np.diff(P, axis=0), axis=1)) < 1e-3:
        return
    lim = Limits.uniform(0.5, 1.0, 5.0)
    traj = plan_path(ROMP, waypoints(P, blend_radius=blend), lim)
    assert traj.ok
    X, Xd, Xdd, Xddd = traj.euler_derivatives(np.arange(0.0, traj.duration, 0.002))
    tol = 1e-9
    assert (np.abs(Xd) <= 0.5 + tol).all()
    assert (np.abs(Xdd) <= 1.0 + tol).all()
    assert (np.abs(Xddd) <= 5.0 + tol).all()
    end = traj.euler_derivatives(np.array([0.0, traj.duration]))
    np.testing.assert_allclose(end[0][:, :3], P[[0, -1]], atol=1e-9)
    np.testing.assert_allclose(end[1], 0.0, atol=1e-9)
