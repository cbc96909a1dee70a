"""Elastic cables and the platform stiffness matrix (thesis §2.4, §2.6; design §5).

Cable i is straight, massless and linear elastic: t_i = k_i Δl_i + t_0,i with
k_i = E_i S_i / l_total,i and l_total,i = l_i (exit point to anchor, incl. pulley wrap) + dead
length winch → A_i (Eq. 2.27–2.28).

Stiffness convention: for a small twist δX = [δp, δθ] (δθ rotation vector in F_b) of a platform
in equilibrium W t + w = 0, the external wrench increment that holds it there is δw = K δX with

    K = −d(W t)/dX = K_p + K_a,   K_p = W K_l Wᵀ (cable elasticity),   K_a = −(dW/dX) t (geometry),

and the displacement under a small wrench δw is δX = K⁻¹ δw. K_a is not symmetric in general
(the moment rows use the base-frame rotation vector). For model I, per cable with u = l/‖l‖,
P = I − u uᵀ, b = R b_i (Erratum: d u/d p = −P/l, Eq. 2.54):

    K_a,i = t_i [[ P/l,        −P [b]ₓ / l            ],
                 [ [b]ₓ P / l,  −[u]ₓ[b]ₓ − [b]ₓ P [b]ₓ / l ]]

For model II (swivel pulleys) dW/dX is taken by central differences of W (6 twist directions).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from models.dynamics import gravity_stiffness
from models.errors import InvalidInputError
from models.kinematics import (
    GeometricModel,
    as_robot_poses,
    cable_geometry,
    wrench_from_geometry,
)
from models.robot import Robot
from models.rotation import perturb_pose, skew

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Stiffness:
    """Platform stiffness at a pose: K = K_p + K_a + K_g, each (6, 6) [N/m, N, N·m/rad]."""

    K: Array
    K_p: Array
    K_a: Array
    K_g: Array  # gravity stiffness (6, 6), zero when the CoM is at P
    cable_stiffness: Array  # (m,) k_i [N/m]
    #: the twist components the cables hold (``robot.wrench_rows``): K's block on them is the
    #: stiffness of a point mass (translations) or a planar robot (x, y, θ)
    rows: npt.NDArray[np.intp] = field(default_factory=lambda: np.arange(6))

    @property
    def block(self) -> Array:
        """K restricted to ``rows`` (dof, dof): the whole K for a spatial robot, the
        translational 3×3 block for a point mass, rows/columns (x, y, θz) for a planar one."""
        return self.K[np.ix_(self.rows, self.rows)]

    def displacement(self, wrench: npt.ArrayLike) -> Array:
        """δX (6,) = K⁻¹ δw on ``rows`` (zero elsewhere: the structure holds those) for a
        small external wrench increment δw (6,) [N, N·m]."""
        w = np.asarray(wrench, dtype=float)
        out = np.zeros(6)
        out[self.rows] = np.linalg.solve(self.block, w[self.rows])
        return out


def stability_eigenvalue(K: npt.ArrayLike, dof: int | npt.ArrayLike = 6) -> float:
    """Smallest eigenvalue of the symmetric part (K + Kᵀ)/2 of K's block [N/m, N·m/rad].

    ``dof``: an int n takes the block K[:n, :n] (6: all; 3: translations, a point mass), an
    index array the rows/columns it names (``robot.wrench_rows``, e.g. (0, 1, 5) for a planar
    robot). The platform is elastically stable when it is > 0 (every small twist meets a
    restoring wrench). NaN for non-finite K.
    """
    rows = np.arange(dof) if isinstance(dof, int) else np.asarray(dof, dtype=np.intp)
    Kd = np.asarray(K, dtype=float)[..., rows[:, None], rows]
    if not np.all(np.isfinite(Kd)):
        return float("nan")
    return float(np.linalg.eigvalsh(0.5 * (Kd + np.swapaxes(Kd, -1, -2)))[..., 0].min())


def total_lengths(robot: Robot, lengths: npt.ArrayLike) -> Array:
    """Total elastic cable lengths l_total = l + dead length (..., m) [m]."""
    return np.asarray(lengths, dtype=float) + robot.dead_lengths


def cable_stiffness(robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I") -> Array:
    """Axial cable stiffness k_i = E S / l_total (..., m) [N/m]."""
    geom = cable_geometry(robot, pose, model)
    return robot.stiffness_coefficients / total_lengths(robot, geom.lengths)


def stiffness_matrix(
    robot: Robot,
    pose: npt.ArrayLike,
    tensions: npt.ArrayLike,
    model: GeometricModel = "I",
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> Stiffness:
    """K = K_p + K_a (+ K_g) (6, 6) at one pose (6,) for cable tensions (m,) [N]; a point
    mass or planar robot uses the block ``Stiffness.block`` on its ``wrench_rows``.

    gravity: add the gravity stiffness K_g = −d w_g/dX (non-zero only when the CoM is off P;
    models.dynamics.gravity_stiffness), with the platform's mass/com unless overridden.
    """
    X = as_robot_poses(robot, pose)
    if X.ndim != 1:
        raise InvalidInputError(f"expected a single pose (6,), got {X.shape}", field="pose")
    t = np.asarray(tensions, dtype=float)
    if t.shape != (robot.m,) or not np.all(np.isfinite(t)):
        raise InvalidInputError(
            f"expected {robot.m} finite tensions, got shape {t.shape}", "tensions"
        )
    geom = cable_geometry(robot, X, model)
    W = wrench_from_geometry(geom)
    k = robot.stiffness_coefficients / total_lengths(robot, geom.lengths)
    K_p = (W * k) @ W.T
    if model == "I" or not robot.has_pulleys:
        K_a = _geometric_stiffness_point(geom.unit_vectors, geom.anchors, geom.free_lengths, t)
    else:
        K_a = _geometric_stiffness_fd(robot, X, t, model)
    K = K_p + K_a
    K_g = np.zeros((6, 6))
    if gravity and robot.motion != "point_mass":
        K_g = gravity_stiffness(robot, X, mass, com)
        K = K + K_g
    return Stiffness(
        K=K, K_p=K_p, K_a=K_a, K_g=K_g, cable_stiffness=k, rows=np.array(robot.wrench_rows)
    )


def _geometric_stiffness_point(u: Array, b: Array, l: Array, t: Array) -> Array:
    """Sum of K_a,i over cables for point exit points (module docstring formula)."""
    P = np.eye(3) - u[:, :, None] * u[:, None, :]  # (m, 3, 3)
    B = skew(b)  # (m, 3, 3)
    U = skew(u)
    c = (t / l)[:, None, None]
    top_left = (c * P).sum(axis=0)
    top_right = -(c * (P @ B)).sum(axis=0)
    bottom_left = (c * (B @ P)).sum(axis=0)
    bottom_right = -(t[:, None, None] * (U @ B)).sum(axis=0) - (c * (B @ P @ B)).sum(axis=0)
    return np.block([[top_left, top_right], [bottom_left, bottom_right]])


def _geometric_stiffness_fd(
    robot: Robot, X: Array, t: Array, model: GeometricModel, h: float = 1e-6
) -> Array:
    K_a = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        Wp = wrench_from_geometry(cable_geometry(robot, perturb_pose(X, e), model))
        Wm = wrench_from_geometry(cable_geometry(robot, perturb_pose(X, -e), model))
        K_a[:, j] = -((Wp - Wm) @ t) / (2.0 * h)
    return K_a
