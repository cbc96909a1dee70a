"""Synchronised 6-DoF jerk-limited point-to-point motion (ruckig, position interface).

ruckig plans on the pose coordinates X = [x, y, z, φx, φy, φz]. The current state is given as
pose, twist [ṗ, ω] and acceleration [p̈, ω̇] (ω in F_b); it is mapped to Euler rates with
φ̇ = E(φ)⁻¹ ω and φ̈ = E⁻¹ (ω̇ − Ė φ̇) (see ``_euler``). Angular limits bound the Euler rates.
All six coordinates finish together (``Synchronization.Time``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from ruckig import ControlInterface, Synchronization

from models import argcheck
from models.errors import InvalidInputError
from models.kinematics import check_planar_state, on_plane
from models.robot import Robot
from solvers.trajectory import _ruckig
from solvers.trajectory._euler import body_to_euler_rates
from solvers.trajectory.types import (
    Array,
    Limits,
    MotionState,
    PiecewiseJerk,
    Trajectory,
    TrajectoryStatus,
)


def as_vector(value: npt.ArrayLike, name: str, size: int = 6) -> Array:
    """Finite float vector of the given size, else InvalidInputError(field=name)."""
    return argcheck.vector(value, size, name)


def as_state(state: MotionState | npt.ArrayLike, name: str = "current") -> MotionState:
    """A MotionState from a MotionState or a bare pose (6,) (at rest); validated."""
    if isinstance(state, MotionState):
        return MotionState(
            as_vector(state.pose, f"{name}.pose"),
            as_vector(state.twist, f"{name}.twist"),
            as_vector(state.acceleration, f"{name}.acceleration"),
        )
    return MotionState(as_vector(state, f"{name}.pose"))


def check_in_frame(robot: Robot, position: Array, name: str, tol: float = 1e-9) -> None:
    """Positions (3,) or (N, 3) must lie inside robot.frame_box on every axis where the box has
    an extent (a point-mass or planar robot's box may be flat in z: not checked there)."""
    box = robot.frame_box
    axes = box[1] > box[0]
    pts = np.atleast_2d(position)
    bad = np.any(((pts < box[0] - tol) | (pts > box[1] + tol))[:, axes], axis=1)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InvalidInputError(
            f"position {pts[k].tolist()} is outside the robot frame box "
            f"[{box[0].tolist()}, {box[1].tolist()}]",
            field=name,
        )


def as_limits(limits: Limits | dict[str, npt.ArrayLike]) -> Limits:
    if isinstance(limits, Limits):
        return Limits.of(limits.max_velocity, limits.max_acceleration, limits.max_jerk)
    if isinstance(limits, dict):
        try:
            return Limits.of(limits["max_velocity"], limits["max_acceleration"], limits["max_jerk"])
        except KeyError as exc:
            raise InvalidInputError(f"missing {exc.args[0]}", field="limits") from exc
    raise InvalidInputError(
        "expected Limits or a dict of max_velocity/acceleration/jerk", field="limits"
    )


def plan_point_to_point(
    robot: Robot,
    current: MotionState | npt.ArrayLike,
    target: npt.ArrayLike,
    limits: Limits | dict[str, npt.ArrayLike],
    *,
    minimum_duration: float | None = None,
) -> Trajectory:
    """Time-optimal synchronised jerk-limited motion from ``current`` to rest at ``target``.

    Args:
        robot: the robot (its frame_box bounds target positions).
        current: MotionState (pose, twist [ṗ, ω], acceleration [p̈, ω̇]) or a pose (6,) at rest.
        target: target pose (6,) [m, rad], reached at rest.
        limits: per-coordinate Limits (angular entries on Euler rates).
        minimum_duration: optional lower bound on the duration [s] (ruckig minimum_duration).
    Returns: Trajectory(kind="point_to_point") with a TrajectoryStatus; the profile moves X.
    Raises: InvalidInputError (field) for NaN, wrong shapes, limits ≤ 0, target outside the frame.
    """
    state = as_state(current)
    goal = as_vector(target, "target")
    lim = as_limits(limits)
    check_in_frame(robot, goal[:3], "target")
    check_planar_state(robot, state.pose, state.twist, state.acceleration, "current")
    on_plane(robot, goal, "target")  # a planar robot moves in x, y, θ only
    if minimum_duration is not None and not (
        np.isfinite(minimum_duration) and minimum_duration >= 0
    ):
        raise InvalidInputError("must be finite and >= 0", field="minimum_duration")
    Xd, Xdd = body_to_euler_rates(state.pose, state.twist, state.acceleration)
    inp = _ruckig.make_input(
        state.pose,
        Xd,
        Xdd,
        lim.max_velocity,
        lim.max_acceleration,
        lim.max_jerk,
        target_position=goal,
        interface=ControlInterface.Position,
        synchronization=Synchronization.Time,
        minimum_duration=minimum_duration,
    )
    status, profile, duration = _ruckig.calculate(inp)
    if profile is None:
        return failed_trajectory(status, "point_to_point", state.pose, lim)
    return Trajectory(status, "point_to_point", duration, profile, lim)


def failed_trajectory(
    status: TrajectoryStatus, kind: str, pose: Array, limits: Limits | None, message: str = ""
) -> Trajectory:
    """A zero-length Trajectory that holds ``pose`` (for failed plans: status says why)."""
    z = np.zeros((pose.size, 1))
    prof = PiecewiseJerk(np.zeros((pose.size, 1)), pose.reshape(-1, 1).copy(), z, z, z)
    return Trajectory(status, kind, 0.0, prof, limits, message=message or f"ruckig: {status.value}")
