"""Forward kinematics with sagging cables: the pose from measured unstrained lengths.

With straight rigid cables the lengths fix the pose by geometry alone
(:mod:`models.forward_kinematics`). A sagging cable of given unstrained length L_i reaches any
chord within a range, and pulls its anchor with the end force of its catenary
(:func:`models.catenary.cable_catenaries_from_lengths`); the pose is where those forces
balance the platform:

    r(X) = Σ_i [F_B,i(X, L_i) ; (R b_i) × F_B,i(X, L_i)] + w(X) = 0     (rows of the robot),

w(X) the wrench to balance (gravity of the platform and an optional external wrench, [N, N·m]).
That is as many equations as solved coordinates (x, y, z, and the three rotations of a spatial
robot), for any number of cables. It is solved by Levenberg–Marquardt in twist coordinates as
the straight forward kinematics (a step δX = [δp, δθ] applied with
:func:`models.rotation.perturb_pose`), the Jacobian ∂r/∂X (dof, dof) [N/m, N, N·m/rad] by
forward differences (the negative platform stiffness of the sagging cables), the start the
straight forward kinematics of the lengths (or a given pose).

Outcome (never an exception for physics; bad shapes or NaN raise InvalidInputError): the
statuses of :class:`models.forward_kinematics.FkStatus`: CONVERGED (steps vanished and
‖r‖∞ ≤ ``residual_tolerance`` × max(1 N, ‖w‖∞)), INCONSISTENT (the minimum leaves a larger
residual: the lengths cannot hold the platform there, a cable too short for any pose in
reach), MAX_ITERATIONS, DIVERGED (the iterate left the robot's region, or no catenary spans
some cable at every trial step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.catenary import _check_sagging, cable_catenaries_from_lengths
from models.errors import InvalidInputError
from models.forward_kinematics import FkStatus, forward_kinematics
from models.kinematics import GeometricModel, as_robot_poses
from models.robot import Robot
from models.rotation import perturb_pose
from models.statics import wrench_to_balance

Array = npt.NDArray[np.float64]

#: forward-difference step of the Jacobian [m, rad]
FD_STEP = 1e-7


@dataclass(frozen=True, eq=False)
class SagForwardKinematics:
    """pose (6,) [m, rad]; status; residual ‖r‖∞ [N, N·m] and residuals (dof,) the platform's
    unbalanced wrench (rows of the robot); iterations; step the norm of the last accepted
    twist step [m, rad]; anchor_tensions and exit_tensions (m,) [N] of the catenaries at the
    pose (NaN when none); sag_ratio (m,) [-]; message."""

    pose: Array
    status: FkStatus
    residual: float
    residuals: Array
    iterations: int
    step: float
    anchor_tensions: Array
    exit_tensions: Array
    sag_ratio: Array
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status is FkStatus.CONVERGED


def forward_kinematics_sag(
    robot: Robot,
    unstrained_lengths: npt.ArrayLike,
    initial_pose: npt.ArrayLike | None = None,
    *,
    model: GeometricModel | None = None,
    external_wrench: npt.ArrayLike | None = None,
    residual_tolerance: float = 1e-8,
    step_tolerance: float = 1e-12,
    max_iterations: int = 200,
) -> SagForwardKinematics:
    """Pose of a sagging robot from its cables' unstrained total lengths (module doc).

    Args:
        robot: a catenary robot (linear mass > 0 on every cable, not planar).
        unstrained_lengths: (m,) [m] what the winches have paid out (catenary + sheave wrap +
            dead length, as :attr:`models.catenary.CableCatenaries.unstrained_lengths`).
        initial_pose: (6,) start [m, rad]; default the straight forward kinematics of the
            lengths (from the home pose).
        model: "I" or "II" (default the robot's own).
        external_wrench: (6,) [N, N·m] on the platform besides its weight.
        residual_tolerance: on ‖r‖∞ relative to max(1 N, ‖w‖∞) [-].
        step_tolerance: stop when the twist step is below this [m, rad].
        max_iterations: bound on the Levenberg–Marquardt steps (1 … 500).
    """

    _check_sagging(robot)
    L = argcheck.vector(unstrained_lengths, robot.m, "unstrained_lengths")
    if np.any(L <= 0):
        raise InvalidInputError("unstrained lengths must be > 0", field="unstrained_lengths")
    geo = argcheck.geometric_model(robot.own_model if model is None else model)
    if (
        isinstance(max_iterations, bool)
        or not isinstance(max_iterations, int)
        or not 1 <= max_iterations <= 500
    ):
        raise InvalidInputError("expected an integer in [1, 500]", field="max_iterations")
    ext = (
        None if external_wrench is None else argcheck.vector(external_wrench, 6, "external_wrench")
    )
    if initial_pose is None:
        straight = forward_kinematics(
            robot, np.maximum(L - robot.dead_lengths, 1e-9), model=geo, residual_tolerance=math.inf
        )
        X = np.array(
            straight.pose if np.all(np.isfinite(straight.pose)) else robot.home_pose, dtype=float
        )
    else:
        X = np.array(as_robot_poses(robot, initial_pose, "initial_pose"), dtype=float)
        if X.shape != (6,):
            raise InvalidInputError("expected a single pose (6,)", field="initial_pose")
    rows = robot.wrench_rows
    n = rows.size
    size = float(np.max(robot.frame_box[1] - robot.frame_box[0])) or 1.0
    centre = robot.frame_box.mean(axis=0)

    def residual(pose: Array) -> tuple[Array, float] | None:
        """(r (dof,), scale max(1, ‖w‖∞)) at a pose, None where no catenary spans a cable."""
        try:
            cc = cable_catenaries_from_lengths(robot, pose, L, geo)
        except InvalidInputError:
            return None
        if not cc.converged:
            return None
        f = cc.anchor_forces
        b = cc.anchors
        w = wrench_to_balance(robot, pose, ext)
        total = np.concatenate([f.sum(axis=0), np.cross(b, f).sum(axis=0)]) + w
        r = np.asarray(robot.rows_of(total), dtype=float)
        return (
            (r, max(1.0, float(np.abs(robot.rows_of(w)).max()))) if np.all(np.isfinite(r)) else None
        )

    def jacobian(pose: Array, r: Array) -> Array | None:
        J = np.empty((n, n))
        for k, row in enumerate(rows):
            d = np.zeros(6)
            d[row] = FD_STEP
            out = residual(perturb_pose(pose, d))
            if out is None:
                return None
            J[:, k] = (out[0] - r) / FD_STEP
        return J

    first = residual(X)
    if first is None:
        return _answer(
            robot,
            X,
            FkStatus.DIVERGED,
            math.inf,
            np.full(n, np.nan),
            0,
            0.0,
            L,
            geo,
            "no catenary spans some cable at the start pose",
        )
    r, scale = first
    cost = float(r @ r)
    lam = 1e-9
    step_norm = math.inf
    status = FkStatus.MAX_ITERATIONS
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        J = jacobian(X, r)
        if J is None:
            status = FkStatus.DIVERGED
            break
        JtJ = J.T @ J
        g = J.T @ r
        accepted = False
        for _ in range(30):
            A = JtJ + lam * (np.diag(np.diag(JtJ)) + 1e-12 * np.eye(n))
            try:
                delta = np.zeros(6)
                delta[rows] = -np.linalg.solve(A, g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            X_new = perturb_pose(X, delta)
            out = residual(X_new) if np.all(np.isfinite(X_new)) else None
            if out is not None and (
                float(out[0] @ out[0]) <= cost or float(np.linalg.norm(delta)) < step_tolerance
            ):
                accepted = True
                break
            lam *= 10.0
        if not accepted or out is None:
            status = FkStatus.DIVERGED
            break
        X, (r, scale) = X_new, out
        cost = float(r @ r)
        lam = max(lam / 10.0, 1e-15)
        step_norm = float(np.linalg.norm(delta))
        if np.linalg.norm(X[:3] - centre) > 100.0 * size:
            status = FkStatus.DIVERGED
            break
        if step_norm < step_tolerance:
            status = FkStatus.CONVERGED
            break
    res = float(np.abs(r).max())
    if status is FkStatus.CONVERGED and res > residual_tolerance * scale:
        status = FkStatus.INCONSISTENT
    if status is FkStatus.MAX_ITERATIONS and res <= residual_tolerance * scale and step_norm < 1e-9:
        status = FkStatus.CONVERGED
    message = {
        FkStatus.CONVERGED: "",
        FkStatus.INCONSISTENT: f"the cables of these lengths cannot hold the platform: the "
        f"best pose leaves {res:.3g} N unbalanced",
        FkStatus.MAX_ITERATIONS: f"no convergence in {max_iterations} iterations "
        f"(unbalanced {res:.3g} N)",
        FkStatus.DIVERGED: "the iterate left the robot's region or no catenary spans a cable "
        "at any trial step",
    }[status]
    return _answer(robot, X, status, res, r, it, step_norm, L, geo, message)


def _answer(
    robot: Robot,
    X: Array,
    status: FkStatus,
    res: float,
    r: Array,
    it: int,
    step: float,
    L: Array,
    geo: GeometricModel,
    message: str,
) -> SagForwardKinematics:
    nan = np.full(robot.m, np.nan)
    tb, ta, sr = nan, nan, nan
    try:
        cc = cable_catenaries_from_lengths(robot, X, L, geo)
        if cc.converged:
            c = cc.catenary
            tb, ta, sr = c.tension_anchor, c.tension_exit, c.sag_ratio
    except InvalidInputError:
        pass
    return SagForwardKinematics(
        _frozen(X),
        status,
        res,
        _frozen(r),
        it,
        step,
        _frozen(tb),
        _frozen(ta),
        _frozen(sr),
        message,
    )


def _frozen(a: Array) -> Array:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


__all__ = ["FD_STEP", "SagForwardKinematics", "forward_kinematics_sag"]
