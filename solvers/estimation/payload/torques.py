"""Cable tensions from motor torques, for estimators without force sensors (§2.7.2, App. B)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.drives import motor_velocities, tension_from_motor_torque, torque_to_tension
from models.errors import InvalidInputError
from models.robot import Robot

Array = npt.NDArray[np.float64]


def tensions_from_torques(
    robot: Robot,
    torques: npt.ArrayLike,
    cable_rates: npt.ArrayLike | None = None,
    *,
    friction: bool = True,
) -> Array:
    """Cable tensions (..., m) [N] from motor torques (..., m) [N·m] (§2.7.2, App. B).

    Motor torque τ > 0 holds tension. With friction Model A and the cable rates l̇ (..., m)
    [m/s] (positive = paying out, q̇ = R l̇ / r_w as in :mod:`models.drives`), the load balance
    t r_w / R = τ + τ_f(q̇) gives t = (τ + τ_f(q̇)) R / r_w ("torques minus friction": the motor
    torque corrected for the friction it overcomes). friction=False gives the raw estimate.
    """
    if not friction:
        return torque_to_tension(robot, torques)
    if cable_rates is None:
        raise InvalidInputError("needed for the friction correction", "cable_rates")
    return tension_from_motor_torque(robot, torques, motor_velocities(robot, cable_rates))
