"""The kernel's analytic ∂W/∂X for swivel pulleys (model II, ``compiled.pulley_derivatives``)
against a complex-step reference (exact to rounding) and against central differences of the
compiled W (h = 1e-6, the step of ``models.stiffness``), whose own error it removes."""

from __future__ import annotations

import numpy as np
import pytest

from models.robot import Robot
from models.rotation import rotation_vector_to_matrix
from solvers.tension.kernel import compiled

# rerun under a generic compile target by the test command (scripts/test.sh)
pytestmark = pytest.mark.portable


def _columns_complex(
    x: complex,
    y: complex,
    z: complex,
    P: np.ndarray,
    A: np.ndarray,
    axis: np.ndarray,
    radius: np.ndarray,
) -> np.ndarray:
    """W (6, m) by the model II formulas of ``pulley_columns`` in complex arithmetic (every
    step analytic, so Im W(X + iε e_j) / ε is ∂W/∂X_j to rounding)."""
    m = A.shape[0]
    W = np.zeros((6, m), dtype=complex)
    for i in range(m):
        d = np.array([x, y, z]) + P[i] - A[i]
        w, r = axis[i], radius[i]
        dw = d @ w
        q = d - dw * w
        h = np.sqrt(q @ q)
        if r <= 0.0:
            u = -d / np.sqrt(d @ d)
        else:
            du = h - r
            D2 = du * du + dw * dw
            free = np.sqrt(D2 - r * r)
            cphi = (du * r - dw * free) / D2
            sphi = (dw * r + du * free) / D2
            c1 = (r * cphi - du) / (h * free)
            c2 = (r * sphi - dw) / free - c1 * dw
            u = c1 * d + c2 * w
        W[:3, i] = u
        W[3:, i] = np.cross(P[i], u)
    return W


def _robot_arrays(robot: Robot, no_pulley: bool) -> tuple[np.ndarray, ...]:
    A = np.array(robot.exit_points, dtype=float)
    Bp = np.array(robot.anchor_points, dtype=float)
    axis = np.array(robot.pulley_axis, dtype=float)
    radius = np.array(robot.pulley_radius, dtype=float)
    if no_pulley:
        radius[2] = 0.0
    return A, Bp, axis, radius


def _poses(robot: Robot, n: int) -> np.ndarray:
    rng = np.random.default_rng(21)
    home = np.asarray(robot.home_pose, dtype=float)
    span = 0.25 * (robot.frame_box[1] - robot.frame_box[0])
    return home + np.concatenate(
        [rng.uniform(-1, 1, (n, 3)) * span, rng.uniform(-0.2, 0.2, (n, 3))], axis=1
    )


@pytest.mark.parametrize("no_pulley", [False, True], ids=["pulleys", "one without pulley"])
def test_analytic_derivative_equals_the_complex_step(romp: Robot, no_pulley: bool) -> None:
    A, Bp, axis, radius = _robot_arrays(romp, no_pulley)
    m = romp.m
    eps = 1e-30
    for pose in _poses(romp, 12):
        x, y, z = pose[:3]
        P = np.empty((m, 3))
        compiled.rotate_anchors(compiled.rotation(*pose[3:]), Bp, P)
        flat = np.empty(36 * m)
        compiled.pulley_derivatives(x, y, z, P, A, axis, radius, flat)
        D = flat.reshape(6, 6, m)
        for j in range(6):
            if j < 3:  # p + iε e_j
                e = np.zeros(3, dtype=complex)
                e[j] = 1j * eps
                Wc = _columns_complex(x + e[0], y + e[1], z + e[2], P, A, axis, radius)
            else:  # R → exp(iε [e_j]x) R: R b_i → R b_i + iε e_j × R b_i (to order ε²)
                Pc = P + 1j * eps * np.cross(np.eye(3)[j - 3], P)
                Wc = _columns_complex(x, y, z, Pc, A, axis, radius)
            ref = Wc.imag / eps
            assert np.max(np.abs(D[j] - ref)) <= 1e-13 * np.max(np.abs(ref)), (pose, j)


def test_central_differences_differ_by_their_own_error(romp: Robot) -> None:
    """The central differences of the compiled W (the kernel's former ∂W/∂X) differ from the
    analytic derivative by ~1e-10 (their rounding, ε/h, and truncation, h²), and shrink with
    Richardson extrapolation of two steps towards it — the analytic values are the limit."""
    A, Bp, axis, radius = _robot_arrays(romp, False)
    m = romp.m
    ext = compiled.exit_extent(A)

    def W_at(x: float, y: float, z: float, R: np.ndarray) -> np.ndarray:
        P = np.empty((m, 3))
        compiled.rotate_anchors(R, Bp, P)
        W = np.empty((6, m))
        assert compiled.pulley_columns(x, y, z, P, A, axis, radius, ext, W, np.empty(m), False)
        return W

    def central(pose: np.ndarray, j: int, h: float) -> np.ndarray:
        R = compiled.rotation(*pose[3:])
        x, y, z = pose[:3]
        if j < 3:
            e = np.eye(3)[j] * h
            return (
                W_at(x + e[0], y + e[1], z + e[2], R) - W_at(x - e[0], y - e[1], z - e[2], R)
            ) / (2 * h)
        ax = np.eye(3)[j - 3] * h
        Wp = W_at(x, y, z, rotation_vector_to_matrix(ax) @ R)
        Wm = W_at(x, y, z, rotation_vector_to_matrix(-ax) @ R)
        return (Wp - Wm) / (2 * h)

    worst_fd = worst_rich = 0.0
    for pose in _poses(romp, 6):
        P = np.empty((m, 3))
        compiled.rotate_anchors(compiled.rotation(*pose[3:]), Bp, P)
        flat = np.empty(36 * m)
        compiled.pulley_derivatives(pose[0], pose[1], pose[2], P, A, axis, radius, flat)
        D = flat.reshape(6, 6, m)
        for j in range(6):
            scale = np.max(np.abs(D[j]))
            fd = central(pose, j, 1e-6)
            rich = (4 * central(pose, j, 1e-3) - central(pose, j, 2e-3)) / 3  # O(h⁴)
            worst_fd = max(worst_fd, float(np.max(np.abs(fd - D[j]))) / scale)
            worst_rich = max(worst_rich, float(np.max(np.abs(rich - D[j]))) / scale)
    assert worst_fd < 1e-8  # the former values: within the differences' own error
    assert worst_rich < 1e-9  # a high-order reference agrees with the analytic derivative
