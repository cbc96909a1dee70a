"""Feasible polygon: geometry, bounds, active sets, degenerate cases, basis independence."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from solvers.tension import feasible_polygon
from solvers.tension.polygon import centroid, particular_and_basis

ROWC_W = np.array([0.0, 30.0, -14.0 * 9.81, 0.0, 0.0, 0.0])


def _rowc(rowc, pose=None):
    pose = rowc.home_pose if pose is None else pose
    return wrench_matrix(rowc, pose)


def test_rowc_polygon_vertices_on_bounds(rowc):
    """Corners satisfy W t = −w, respect the bounds and sit on their two active bounds."""
    W = _rowc(rowc)
    P = feasible_polygon(W, ROWC_W, 10.0, 150.0)
    assert P.kind == "polygon"
    assert 3 <= P.vertices.shape[0] <= 16
    assert np.abs(W @ P.tensions.T + ROWC_W[:, None]).max() <= 1e-9
    assert P.tensions.min() >= 10.0 - 1e-9
    assert P.tensions.max() <= 150.0 + 1e-9
    for t, act in zip(P.tensions, P.active):
        for code in act:
            bound, i = (10.0, code) if code >= 0 else (150.0, -code - 1)
            assert t[i] == pytest.approx(bound, abs=1e-9)
    # counter-clockwise, convex
    V = P.vertices
    e = np.roll(V, -1, axis=0) - V
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    assert (cross > 0).all()


def test_barycenter_is_area_centroid_not_vertex_mean():
    """A trapezoid whose vertex mean differs from its area centroid."""
    xs, ys = [0.0, 4.0, 3.0, 1.0], [0.0, 0.0, 1.0, 1.0]
    area, cx, cy = centroid(xs, ys)
    assert area == pytest.approx(3.0)
    assert cy == pytest.approx((1.0 / 3.0) * (4 + 2 * 2) / (4 + 2))  # h (b + 2a) / 3 (a + b)
    assert cy != pytest.approx(np.mean(ys))
    assert cx == pytest.approx(2.0)


@pytest.mark.parametrize("kind", ["qr", "random"])
def test_barycenter_basis_independent(rowc, kind):
    """SVD, QR and a random non-orthogonal null basis give the same barycenter tensions."""
    W = _rowc(rowc)
    ref = feasible_polygon(W, ROWC_W, 10.0, 150.0)
    t_p, N, _ = particular_and_basis(W, ROWC_W)
    rng = np.random.default_rng(3)
    if kind == "qr":
        Q, _ = np.linalg.qr(N @ rng.normal(size=(2, 2)))
        basis = Q
    else:
        basis = N @ np.array([[3.0, 1.7], [-0.4, 0.25]])
    other_p = t_p + N @ np.array([12.0, -7.0])  # another particular solution
    P = feasible_polygon(W, ROWC_W, 10.0, 150.0, null_basis=basis, particular=other_p)
    np.testing.assert_allclose(P.barycenter_tensions, ref.barycenter_tensions, atol=1e-9)
    assert P.vertices.shape == ref.vertices.shape


def test_empty_point_segment_cases():
    """Hand-made parametrisations: empty, single point, segment."""
    from solvers.tension.polygon import polygon_from_parametrisation

    N = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    t_p = np.zeros(3)
    # t1 = λ1, t2 = λ2 in [1, 2], t3 = λ1 + λ2 in [2, 3]: the square minus a triangle
    P = polygon_from_parametrisation(t_p, N, np.array([1.0, 1.0, 2.0]), np.array([2.0, 2.0, 3.0]))
    assert P.kind == "polygon"
    assert P.area == pytest.approx(0.5)
    # t3 ≥ 4 impossible: empty
    P = polygon_from_parametrisation(t_p, N, np.array([1.0, 1.0, 4.5]), np.full(3, 2.0) + [0, 0, 3])
    assert P.kind == "empty"
    assert np.isnan(P.barycenter).all()
    # t3 = 4 exactly: the single corner λ = (2, 2)
    P = polygon_from_parametrisation(t_p, N, np.array([1.0, 1.0, 4.0]), np.array([2.0, 2.0, 4.0]))
    assert P.kind == "point"
    np.testing.assert_allclose(P.barycenter, [2.0, 2.0], atol=1e-9)
    # t3 = 3: the segment λ1 + λ2 = 3 between (1, 2) and (2, 1)
    P = polygon_from_parametrisation(t_p, N, np.array([1.0, 1.0, 3.0]), np.array([2.0, 2.0, 3.0]))
    assert P.kind == "segment"
    np.testing.assert_allclose(P.barycenter, [1.5, 1.5], atol=1e-9)


def test_rank_check_and_shapes(rowc):
    W = _rowc(rowc)
    with pytest.raises(InvalidInputError):
        feasible_polygon(W[:, :7], ROWC_W, 10, 150)  # redundancy 1
    with pytest.raises(InvalidInputError):
        feasible_polygon(W, ROWC_W[:5], 10, 150)
    with pytest.raises(InvalidInputError):
        feasible_polygon(W, ROWC_W, 150, 10)


@given(
    x=st.floats(0.6, 2.4),
    z=st.floats(0.45, 1.8),
    wy=st.floats(-60, 60),
    phi=st.floats(-0.1, 0.1),
)
def test_polygon_corners_feasible_and_bc_inside(rowc, x, z, wy, phi):
    """Property: every corner and the barycenter of a non-empty polygon are feasible."""
    W = wrench_matrix(rowc, [x, 0.35, z, 0.0, 0.0, phi])
    w = np.array([0.0, wy, -137.34, 0.0, 0.0, 0.0])
    P = feasible_polygon(W, w, 10.0, 150.0)
    if P.is_empty:
        return
    for t in np.vstack([P.tensions, P.barycenter_tensions]):
        assert np.abs(W @ t + w).max() <= 1e-9 * (1 + np.abs(w).max())
        assert t.min() >= 10 - 1e-9
        assert t.max() <= 150 + 1e-9
