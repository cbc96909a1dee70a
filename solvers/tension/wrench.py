"""The wrench a distribution balances: w with W t = −w (design §3). If ``wrench`` is not given
it is built as

    w = w_g + w_e − (𝕀_p v̇ + C v) − f_c

i.e. gravity (models.statics), the external wrench, the dynamic term when a twist or an
acceleration is given (models.dynamics.dynamic_wrench, Eq. 2.18) and the controller force f_c,
which the cables must add to the platform wrench (TC2, Fig. 4.7: the distribution is applied
to the feed-forward *and* the controller output, so W t = f_d + f_c). A point-mass or planar
robot's wrench is taken in W's rows (``robot.wrench_rows``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.robot import Robot
from models.statics import controlled_wrench, gravity_wrench
from solvers.tension.continuity import DistributionContext
from solvers.tension.inputs import vector

Array = npt.NDArray[np.float64]


def build_wrench(
    robot: Robot,
    pose: Array,
    ctx: DistributionContext,
    *,
    wrench: Any = None,
    external_wrench: Any = None,
    twist: Any = None,
    acceleration: Any = None,
    controller_force: Any = None,
) -> Array:
    """The wrench w to balance (6,) [N, N·m], or (3,) [N] for a point mass (module doc)."""
    if wrench is not None:
        n = 3 if robot.dof == 3 and np.shape(wrench) == (3,) else 6
        w = vector(wrench, n, "wrench")
    elif twist is not None or acceleration is not None:
        ext = None if external_wrench is None else vector(external_wrench, 6, "external_wrench")
        tw = None if twist is None else vector(twist, 6, "twist")
        ac = None if acceleration is None else vector(acceleration, 6, "acceleration")
        if robot.dof == 3 and ext is not None:
            controlled_wrench(robot, ext, "external_wrench")
        w = -np.asarray(dynamic_wrench(robot, pose, tw, ac, ext), dtype=float)
    else:
        w = ctx.gravity(pose) if robot.dof == 6 else gravity_wrench(robot, pose)
        if external_wrench is not None:
            w = w + vector(external_wrench, 6, "external_wrench")
    if controller_force is not None:
        f = controlled_wrench(
            robot, vector(controller_force, 6, "controller_force"), "controller_force"
        )
        w = controlled_wrench(robot, w, "external_wrench") - f
    return controlled_wrench(robot, w, "external_wrench")


__all__ = ["build_wrench"]
