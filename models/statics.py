"""Static wrenches (thesis §2.1, Eq. 2.4, 2.19–2.20).

Static equilibrium: W t + w_e + w_g = 0. Gravity g = [0, 0, −9.81] m/s² in F_b acts at the CoM G,
whose position in F_p is s_p, so w_g = [m g ; (R s_p) × m g] about the platform origin P.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.kinematics import as_poses
from models.robot import GRAVITY, Robot
from models.rotation import euler_xyz_to_matrix

Array = npt.NDArray[np.float64]


def gravity_wrench(
    robot: Robot,
    pose: npt.ArrayLike,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> Array:
    """Gravity wrench w_g (..., 6) [N, N·m] at one pose (6,) or a batch (N, 6).

    mass [kg] and com (3,) in F_p [m] default to the robot's platform. For a 3-DoF (point-mass)
    robot the moment part is zero.
    """
    X = as_poses(pose)
    m = robot.platform.mass if mass is None else float(mass)
    s = robot.platform.com if com is None else np.asarray(com, dtype=float)
    force = np.array([0.0, 0.0, -m * GRAVITY])
    R = euler_xyz_to_matrix(X[..., 3:])
    lever = R @ s  # (..., 3)
    w = np.empty(X.shape[:-1] + (6,))
    w[..., :3] = force
    w[..., 3:] = np.cross(lever, force)
    return w


def wrench_to_balance(
    robot: Robot,
    pose: npt.ArrayLike,
    external_wrench: npt.ArrayLike | None = None,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> Array:
    """w = w_e + w_g (..., 6): the static wrench the cables must balance (W t = −w)."""
    w = gravity_wrench(robot, pose, mass, com)
    if external_wrench is not None:
        w = w + np.asarray(external_wrench, dtype=float)
    return w
