"""One geometry, one rotation: the fast and compiled copies against the reference, at the edges.

Geometry from differences (A − p − R b), never from expanded squares: near an exit point and
far from the origin the fast single-pose path, the batch path and the compiled kernel agree
with ``models.kinematics`` and with exact arithmetic.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest

from models.fastpath import kernel
from models.kinematics import (
    MIN_CABLE_LENGTH,
    cable_geometry,
    short_cable_tolerance,
    short_cables,
    wrench_matrix,
)
from models.presets import preset
from models.rotation import euler_xyz_to_matrix, rotation_tuple
from models.stiffness import stability_eigenvalue


def test_rotation_copies_agree() -> None:
    """rotation_tuple (scalar), euler_xyz_to_matrix (vectorised) and the kernel's copy."""
    from solvers.tension.kernel import compiled

    rng = np.random.default_rng(0)
    for phi in rng.uniform(-np.pi, np.pi, (50, 3)):
        R = euler_xyz_to_matrix(phi)
        # math.cos (libm) and np.cos (numpy's SIMD loops) may differ by an ulp on some CPUs
        np.testing.assert_allclose(
            np.array(rotation_tuple(*phi)).reshape(3, 3), R, rtol=0, atol=1e-15
        )
        np.testing.assert_allclose(compiled.rotation(*phi), R, atol=1e-15)


def test_length_tolerance_copies_agree() -> None:
    from solvers.tension.kernel import compiled

    for ext, pos in [(0.0, 0.0), (3.0, 1.0), (1e6, 2e6), (5.0, 1e5)]:
        assert compiled.short_cable_tolerance(ext, pos) == short_cable_tolerance(ext, pos)
    assert short_cable_tolerance(0.0, 0.0) == MIN_CABLE_LENGTH


def _exact_lengths(A: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """|A − p − b| with exact rational differences (identity rotation)."""
    out = []
    for Ai, bi in zip(A, b):
        d = [
            Fraction(float(a)) - Fraction(float(q)) - Fraction(float(c))
            for a, q, c in zip(Ai, p, bi)
        ]
        out.append(float(sum(x * x for x in d)) ** 0.5)
    return np.array(out)


@pytest.mark.parametrize("offset", [0.0, 1e3, 1e5, 1e6])
def test_far_from_origin_lengths_match_exact_arithmetic(offset: float) -> None:
    rowc = preset("rowc")
    far = replace(rowc, exit_points=rowc.exit_points + offset)
    X = np.r_[np.array([1.5, 0.35, 0.59]) + offset, 0.0, 0.0, 0.0]
    exact = _exact_lengths(far.exit_points, far.anchor_points, X[:3])
    W1, l1 = kernel(far).single(X)
    Wb, lb = kernel(far).batch(np.array([X, X]))
    ref = cable_geometry(far, X).lengths
    for lengths in (l1, lb[0], ref):
        np.testing.assert_allclose(lengths, exact, rtol=0, atol=1e-15 * max(offset, 1.0) * 8)
    np.testing.assert_allclose(
        W1,
        wrench_matrix(rowc, X - np.r_[np.full(3, offset), 0, 0, 0]),
        atol=1e-15 * max(offset, 1.0) * 8,
    )


@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-9, 1e-7, 1e-5])
def test_near_an_exit_point(gap: float) -> None:
    """An anchor at gap from its exit point: the length is the gap (not the rounding noise of
    an expanded square), W is finite or the pose is flagged, never silently wrong."""
    rowc = preset("rowc")
    p = rowc.exit_points[2] - rowc.anchor_points[2] + np.array([0.0, gap, 0.0])
    X = np.r_[p, 0.0, 0.0, 0.0]
    W, ln = kernel(rowc).single(X)
    assert ln[2] == pytest.approx(gap, rel=1e-6, abs=1e-15)
    flagged = short_cables(rowc, X, ln)
    assert flagged == (gap <= short_cable_tolerance(rowc.exit_extent, float(np.abs(p).max())))
    if not flagged:
        assert np.all(np.isfinite(W))
        np.testing.assert_allclose(W[:, 2], wrench_matrix(rowc, X)[:, 2], atol=1e-6)


def test_stability_eigenvalue() -> None:
    K = np.diag([3.0, 2.0, 1.0, 5.0, 4.0, -1.0])
    assert stability_eigenvalue(K) == pytest.approx(-1.0)
    assert stability_eigenvalue(K, dof=3) == pytest.approx(1.0)
    skew_part = np.zeros((6, 6))
    skew_part[0, 1], skew_part[1, 0] = 10.0, -10.0
    assert stability_eigenvalue(np.eye(6) + skew_part) == pytest.approx(1.0)
    assert np.isnan(stability_eigenvalue(np.full((6, 6), np.inf)))
