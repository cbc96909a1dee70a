"""Shared helpers for the models/ tests: robot variants, balanced tensions, finite differences."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from models.kinematics import cable_geometry, wrench_matrix
from models.presets import preset
from models.robot import Robot, _frozen
from models.rotation import perturb_pose
from models.statics import gravity_wrench


def rowc_with_pulleys(radius: float = 0.01) -> Robot:
    """ROWC with small swivel pulleys (the real ones, 20 mm, are neglected in the preset).

    Upper exit points get the cable arriving from below (axis +z), lower ones from above (−z).
    """
    r = preset("rowc")
    axis = np.where(r.exit_points[:, 2:3] > 1.5, [[0.0, 0.0, 1.0]], [[0.0, 0.0, -1.0]])
    return replace(
        r,
        name="rowc-pulleys",
        pulley_radius=_frozen(np.full(r.m, radius)),
        pulley_axis=_frozen(axis),
    )


def with_dead_lengths(robot: Robot, dead: float) -> Robot:
    return replace(robot, dead_lengths=_frozen(np.full(robot.m, dead)))


def robot_by_name(name: str) -> Robot:
    if name == "rowc-pulleys":
        return rowc_with_pulleys()
    if name == "romp-dead":
        return with_dead_lengths(preset("romp"), 2.0)
    return preset(name)


ROBOTS = ("romp", "rowc", "rowc-pulleys")


def balanced_tensions(
    robot: Robot, pose: np.ndarray, model: str = "I", external: np.ndarray | None = None
) -> np.ndarray:
    """Tensions with W t = −(w_g + w_e): least-norm plus a null-space push to mid-range."""
    W = wrench_matrix(robot, pose, model)  # type: ignore[arg-type]
    w = gravity_wrench(robot, pose) + (np.zeros(6) if external is None else external)
    Wp = np.linalg.pinv(W)
    mid = 0.5 * (robot.t_min + robot.t_max)
    t = Wp @ (-w) + (np.eye(robot.m) - Wp @ W) @ mid
    assert np.all(t > 0), t
    return t


def fd_twist(f, pose: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite difference of f(pose) (..., k) along the 6 twist directions -> (k, 6)."""
    cols = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        cols.append(
            (np.asarray(f(perturb_pose(pose, e))) - np.asarray(f(perturb_pose(pose, -e)))) / (2 * h)
        )
    return np.stack(cols, axis=-1)


def lengths_of(robot: Robot, model: str):
    return lambda X: cable_geometry(robot, X, model).lengths  # type: ignore[arg-type]
