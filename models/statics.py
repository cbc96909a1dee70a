"""Static wrenches (thesis §2.1, Eq. 2.4, 2.19–2.20).

Static equilibrium: W t + w_e + w_g = 0. Gravity g = ``robot.gravity`` in F_b ([0, 0, −9.81] m/s²
except for a planar robot that sets another) acts at the CoM G, whose position in F_p is s_p, so
w_g = [m g ; (R s_p) × m g] about the platform origin P.

Wrenches are 6-vectors everywhere; :func:`controlled_wrench` takes the rows the cables balance
(``robot.wrench_rows``): all six for a spatial robot, the force for a point mass (a moment
cannot act on a point: non-zero → InvalidInputError), fx, fy, mz for a planar robot (fz, mx, my
are carried by the plane's support and dropped).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import as_poses
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix

Array = npt.NDArray[np.float64]


def gravity_wrench(
    robot: Robot,
    pose: npt.ArrayLike,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> Array:
    """Gravity wrench w_g (..., 6) [N, N·m] at one pose (6,) or a batch (N, 6).

    mass [kg] and com (3,) in F_p [m] default to the robot's platform; gravity is
    ``robot.gravity`` (along −z_b, 9.81 m/s², unless a planar robot sets another).
    """
    X = as_poses(pose)
    m = robot.platform.mass if mass is None else float(mass)
    s = robot.platform.com if com is None else np.asarray(com, dtype=float)
    force = m * np.asarray(robot.gravity, dtype=float)
    R = euler_xyz_to_matrix(X[..., 3:])
    lever = R @ s  # (..., 3)
    w = np.empty(X.shape[:-1] + (6,))
    w[..., :3] = force
    w[..., 3:] = np.cross(lever, force)
    return w


def controlled_wrench(robot: Robot, wrench: npt.ArrayLike, name: str = "wrench") -> Array:
    """The rows of a wrench (..., 6) [N, N·m] the cables balance, (..., dof) (module doc).

    A wrench already of shape (..., dof) with dof < 6 is taken as given in those rows. A point
    mass refuses a non-zero moment part (InvalidInputError(field=name)); a planar robot drops
    fz, mx, my (its plane's support carries them).
    """
    w = np.asarray(wrench, dtype=float)
    if robot.dof == 6 or w.shape[-1:] == (robot.dof,):
        return w
    if robot.motion == "point_mass" and np.any(w[..., 3:] != 0.0):
        raise InvalidInputError(
            "a point-mass robot (dof 3) cannot balance a moment: the moment part must be zero",
            field=name,
        )
    return robot.rows_of(w)


def wrench_width(robot: Robot, wrenches: npt.ArrayLike) -> int:
    """The last-axis size of a batch of wrenches for this robot: dof when a 3-DoF robot's
    wrenches are given in its controlled rows ((..., 3)), else 6."""
    shape = np.shape(wrenches)
    return robot.dof if robot.dof < 6 and shape[-1:] == (robot.dof,) else 6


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
