"""Path segments with orientation change: slerp along lines and arcs, pure rotations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.presets import preset
from models.rotation import euler_xyz_to_matrix
from solvers.trajectory import Arc, Limits, Line, Path, plan_path, rotation, sample

ROMP = preset("romp")
LIM = Limits.uniform(
    0.3, 0.5, 2.0, max_angular_velocity=0.2, max_angular_acceleration=0.4, max_angular_jerk=2.0
)
TOL = 1e-9  # limit checks (the chunk limits carry a 1e-3 grid margin)


def _angle_between(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """Rotation angle of R1ᵀ R2 (N,) [rad]."""
    c = (np.einsum("nij,nij->n", R1, R2) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def _geodesic(phi0: np.ndarray, phi1: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Reference slerp computed independently (quaternions): R(σ) (N, 3, 3)."""

    def quat(R: np.ndarray) -> np.ndarray:
        w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
        if w > 1e-6:
            return np.array(
                [
                    w,
                    (R[2, 1] - R[1, 2]) / (4 * w),
                    (R[0, 2] - R[2, 0]) / (4 * w),
                    (R[1, 0] - R[0, 1]) / (4 * w),
                ]
            )
        raise AssertionError("test orientations stay away from 180°")

    q0, q1 = quat(euler_xyz_to_matrix(phi0)), quat(euler_xyz_to_matrix(phi1))
    if q0 @ q1 < 0:
        q1 = -q1
    om = np.arccos(np.clip(q0 @ q1, -1, 1))
    q = (np.sin((1 - sigma) * om)[:, None] * q0 + np.sin(sigma * om)[:, None] * q1) / np.sin(om)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


@pytest.mark.parametrize("target", [[0.0, 0.0, 0.5], [0.1, -0.08, 0.3], [-0.2, 0.15, -0.4]])
def test_pure_rotation_follows_the_geodesic_within_limits(target: list[float]) -> None:
    start = np.array([0.1, -0.2, 1.2, 0.02, 0.03, -0.1])
    seg = rotation(start, target)
    traj = plan_path(ROMP, Path((seg,)), LIM)
    assert traj.ok
    t = np.linspace(0.0, traj.duration, 4001)
    X, Xd, Xdd, Xddd = traj.euler_derivatives(t)
    # position does not move
    np.testing.assert_allclose(X[:, :3], np.broadcast_to(start[:3], X[:, :3].shape), atol=1e-12)
    # orientation on the geodesic at σ = s / length (path-following within 1e-6 rad)
    s_t = traj.profile.evaluate(t)[0][:, 0]
    sigma = s_t / seg.length
    err = _angle_between(
        euler_xyz_to_matrix(X[:, 3:]), _geodesic(start[3:], np.array(target), sigma)
    )
    assert err.max() < 1e-6
    np.testing.assert_allclose(X[-1, 3:], target, atol=1e-9)
    # per-coordinate limits (Euler rates, accelerations, jerks)
    assert np.all(np.abs(Xd) <= LIM.max_velocity + TOL)
    assert np.all(np.abs(Xdd) <= LIM.max_acceleration + TOL)
    assert np.all(np.abs(Xddd) <= LIM.max_jerk + TOL)
    # the angular velocity keeps its direction (constant axis in the base frame)
    smp = sample(ROMP, traj, feasibility=False)
    w = smp.twist[:, 3:]
    moving = np.linalg.norm(w, axis=1) > 1e-6
    axis = w[moving] / np.linalg.norm(w[moving], axis=1)[:, None]
    np.testing.assert_allclose(axis, np.broadcast_to(axis[0], axis.shape), atol=1e-9)
    np.testing.assert_allclose(smp.twist[[0, -1]], 0.0, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(
    phi=st.lists(st.floats(-0.4, 0.4), min_size=3, max_size=3),
    dp=st.lists(st.floats(-0.4, 0.4), min_size=3, max_size=3),
)
def test_combined_line_translation_and_rotation(phi: list[float], dp: list[float]) -> None:
    start = np.array([0.0, 0.0, 1.2, 0.0, 0.1, 0.0])
    end = np.concatenate([start[:3] + dp, phi])
    if np.linalg.norm(dp) < 1e-3:
        return
    seg = Line(start, end, slerp=True)
    traj = plan_path(ROMP, Path((seg,)), LIM)
    assert traj.ok
    t = np.linspace(0.0, traj.duration, 1501)
    X, Xd, Xdd, Xddd = traj.euler_derivatives(t)
    s_t = traj.profile.evaluate(t)[0][:, 0]
    sigma = s_t / seg.length
    # position on the segment at arc length s, orientation on the geodesic at s / L
    np.testing.assert_allclose(X[:, :3], start[:3] + sigma[:, None] * np.array(dp), atol=1e-6)
    err = _angle_between(euler_xyz_to_matrix(X[:, 3:]), _geodesic(start[3:], end[3:], sigma))
    assert err.max() < 1e-6
    assert np.all(np.abs(Xd) <= LIM.max_velocity + TOL)
    assert np.all(np.abs(Xdd) <= LIM.max_acceleration + TOL)
    assert np.all(np.abs(Xddd) <= LIM.max_jerk + TOL)


def test_arc_with_orientation_change_and_reverse() -> None:
    arc = Arc.through(
        [0.0, 0.0, 1.2],
        [0.25, 0.25, 1.2],
        [0.5, 0.0, 1.2],
        orientation=[0.05, -0.05, 0.4],
        end_orientation=[0.0, 0.0, -0.2],
    )
    for path in (Path((arc,)), Path((arc,)).reversed()):
        traj = plan_path(ROMP, path, LIM)
        assert traj.ok
        t = np.linspace(0.0, traj.duration, 3001)
        X, Xd, Xdd, Xddd = traj.euler_derivatives(t)
        # position stays on the circle (centre [0.25, 0, 1.2], r 0.25, plane z = 1.2)
        r = np.linalg.norm(X[:, :3] - [0.25, 0.0, 1.2], axis=1)
        assert np.abs(r - 0.25).max() < 1e-6
        assert np.abs(X[:, 2] - 1.2).max() < 1e-9
        s_t = traj.profile.evaluate(t)[0][:, 0]
        sigma = s_t / arc.length
        a, b = path.start[3:], path.end[3:]
        err = _angle_between(euler_xyz_to_matrix(X[:, 3:]), _geodesic(a, b, sigma))
        assert err.max() < 1e-6
        assert np.all(np.abs(Xd) <= LIM.max_velocity + TOL)
        assert np.all(np.abs(Xdd) <= LIM.max_acceleration + TOL)
        assert np.all(np.abs(Xddd) <= LIM.max_jerk + TOL)
    np.testing.assert_allclose(Path((arc,)).reversed().start[3:], [0.0, 0.0, -0.2], atol=1e-12)


def test_rotation_then_translation_stops_at_the_joint() -> None:
    """A pure rotation followed by a translation is a corner (φ' jumps): the platform stops."""
    start = np.array([0.0, 0.0, 1.2, 0.0, 0.0, 0.0])
    turn = rotation(start, [0.0, 0.0, 0.3])
    mid = turn.end
    move = Line(mid, mid + np.array([0.3, 0.0, 0.0, 0, 0, 0]))
    path = Path((turn, move))
    assert path.chunks() == [(0, 1), (1, 2)]
    traj = plan_path(ROMP, path, LIM)
    assert traj.ok
    smp = sample(ROMP, traj, feasibility=False, times=np.array([0.0]))  # API smoke
    assert smp.n == 1
    t_joint = traj.profile.starts[0][np.argmin(np.abs(traj.profile.p[0] - turn.length))]
    _, Xd, _, _ = traj.euler_derivatives(np.array([t_joint]))
    np.testing.assert_allclose(Xd, 0.0, atol=1e-9)
    # the s coordinate of a pure rotation is rotation_length × angle
    assert turn.length == pytest.approx(0.3)
    assert rotation(start, [0.0, 0.0, 0.3], rotation_length=2.0).length == pytest.approx(0.6)


def test_invalid_orientation_segments() -> None:
    p = np.array([0.0, 0.0, 1.2, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError) as err:
        Line(p, p.copy(), slerp=True)  # neither translation nor rotation
    assert err.value.field == "path"
    with pytest.raises(InvalidInputError) as err:
        rotation(p, [0.0, 0.0, 0.3], rotation_length=0.0)
    assert err.value.field == "path.rotation_length"
    with pytest.raises(InvalidInputError) as err:
        Arc.through([0, 0, 1], [0.1, 0.1, 1], [0.2, 0, 1], end_orientation=[0.0, np.nan, 0.0])
    assert err.value.field == "path.end_orientation"
    with pytest.raises(InvalidInputError):
        Line(p, p.copy())  # a non-slerp line still needs a translation


@settings(max_examples=25, deadline=None)
@given(
    a=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    b=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    length=st.floats(0.1, 3.0),
)
def test_slerp_derivatives_match_finite_differences(
    a: list[float], b: list[float], length: float
) -> None:
    from solvers.trajectory import Slerp

    seg = Slerp(np.array(a), np.array(b), length)
    if seg.angle < 1e-3 or seg.angle > 3.0:
        return
    u = np.linspace(0.05, 0.95, 7) * length
    h = 1e-5 * length
    vals = seg.evaluate(u)
    plus, minus = seg.evaluate(u + h), seg.evaluate(u - h)
    if np.abs(plus[0] - minus[0]).max() > 1.0:  # Euler branch cut between the probes
        return
    for k in range(3):
        fd = (plus[k] - minus[k]) / (2 * h)
        np.testing.assert_allclose(fd, vals[k + 1], rtol=1e-5, atol=1e-5 * (1 + np.abs(fd).max()))
    np.testing.assert_allclose(
        euler_xyz_to_matrix(seg.evaluate(np.array([length]))[0][0]),
        euler_xyz_to_matrix(np.array(b)),
        atol=1e-12,
    )
