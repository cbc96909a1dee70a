"""Forward kinematics (direct geometric model) by non-linear least squares (thesis §2.5).

Find the pose X* minimising Σ (l_i(X) − l_i,meas)² (Eq. 2.30–2.31; design §8: the norm, not its
square, is the length). The solver is Levenberg–Marquardt in twist coordinates: the residual
Jacobian is dl/dX = −Wᵀ (Eq. 2.16–2.17, for model I and II alike), a step δX = [δp, δθ] (δθ the
rotation vector in F_b) is applied with :func:`models.rotation.perturb_pose`, so the Euler
angles never enter the linear algebra. Warm-start from the last pose of a control cycle.

Elasticity (optional, Eq. 2.27): when the cable tensions t are known, the measured lengths are
taken as the lengths at the pre-tension state t_0 (what encoders report after calibration) and
the geometric length is l = l_meas + (t − t_0)·(l + l_dead)/(E S).

Outcome (never an exception for physics; bad shapes or NaN raise InvalidInputError):
    CONVERGED         steps vanished and every residual ≤ residual_tolerance
    INCONSISTENT      the least-squares minimum leaves residuals > residual_tolerance: the lengths
                      do not close the loop (too short, too long, wrong robot)
    MAX_ITERATIONS    iteration budget exhausted first
    DIVERGED          the iterate left the region of the robot (> 100 frame sizes), or became
                      non-finite, or the damping could not find a descent step
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from models import argcheck
from models.errors import InvalidInputError
from models.fastpath import kernel
from models.kinematics import GeometricModel, as_poses, as_robot_poses
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix, perturb_pose

Array = npt.NDArray[np.float64]


class FkStatus(StrEnum):
    CONVERGED = "converged"
    INCONSISTENT = "inconsistent"
    MAX_ITERATIONS = "max_iterations"
    DIVERGED = "diverged"


@dataclass(frozen=True, eq=False)
class ForwardKinematicsResult:
    """pose (6,) [m, rad]; residuals (m,) l(X) − l_target [m]; residual = max |residuals| [m];
    iterations; step = norm of the last accepted twist step [m, rad]."""

    pose: Array
    status: FkStatus
    residual: float
    residuals: Array
    iterations: int
    step: float
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status is FkStatus.CONVERGED


def twist_between(pose_from: npt.ArrayLike, pose_to: npt.ArrayLike) -> Array:
    """Finite twist δX = [p_to − p_from, log(R_to R_fromᵀ)] (6,) [m, rad], δθ in F_b.

    Inverse of :func:`models.rotation.perturb_pose`: perturb_pose(a, twist_between(a, b)) == b.
    """
    a = as_poses(pose_from, "pose_from")
    b = as_poses(pose_to, "pose_to")
    Ra = euler_xyz_to_matrix(a[..., 3:])
    Rb = euler_xyz_to_matrix(b[..., 3:])
    rel = Rb @ np.swapaxes(Ra, -1, -2)
    rotvec = Rotation.from_matrix(rel.reshape(-1, 3, 3)).as_rotvec().reshape(rel.shape[:-2] + (3,))
    return np.concatenate([b[..., :3] - a[..., :3], rotvec], axis=-1)


def _check_lengths(robot: Robot, lengths: npt.ArrayLike, name: str) -> Array:
    return argcheck.vector(lengths, robot.m, name)


def forward_kinematics(
    robot: Robot,
    lengths: npt.ArrayLike,
    initial_pose: npt.ArrayLike | None = None,
    *,
    model: GeometricModel = "I",
    tensions: npt.ArrayLike | None = None,
    residual_tolerance: float = 1e-6,
    step_tolerance: float = 1e-13,
    max_iterations: int = 100,
) -> ForwardKinematicsResult:
    """Pose from measured cable lengths by Levenberg–Marquardt (twist updates, J = −Wᵀ).

    Args:
        lengths: (m,) measured lengths exit point → anchor incl. pulley wrap (model II) [m].
        initial_pose: (6,) warm start [m, rad]; default the robot's home pose.
        model: "I" (point exits) or "II" (swivel pulleys).
        tensions: (m,) measured tensions [N] to correct for elastic elongation (see module doc).
        residual_tolerance: max |l(X) − l_target| accepted as a solution [m].
        step_tolerance: stop when the twist step is below this [m, rad].
    """
    l_meas = _check_lengths(robot, lengths, "lengths")
    start = robot.home_pose if initial_pose is None else initial_pose
    X = np.array(as_robot_poses(robot, start, "initial_pose"), dtype=float)
    if X.shape != (6,):
        raise InvalidInputError("expected a single pose (6,)", field="initial_pose")
    rows = robot.wrench_rows  # the coordinates solved for: x, y, z (point mass); x, y, θ (planar)
    n = rows.size
    if tensions is None:
        c = np.zeros(robot.m)
    else:
        t = _check_lengths(robot, tensions, "tensions")
        c = (t - robot.pretension) / (robot.young_modulus * robot.cross_section)
    scale = 1.0 - c  # r = (1 − c) l(X) − l_meas − c l_dead
    offset = l_meas + c * robot.dead_lengths
    violation = loop_closure_violation(robot, l_meas, model)
    if violation:
        return ForwardKinematicsResult(
            pose=_frozen(X),
            status=FkStatus.INCONSISTENT,
            residual=math.inf,
            residuals=_frozen(np.full(robot.m, np.nan)),
            iterations=0,
            step=0.0,
            message=violation,
        )
    size = float(np.max(robot.frame_box[1] - robot.frame_box[0])) or 1.0
    centre = robot.frame_box.mean(axis=0)

    fast = kernel(robot, model)  # same values as models.kinematics, ~10x faster per pose

    def evaluate(pose: Array) -> tuple[Array, Array]:
        W, lengths = fast.single(pose)
        r = scale * lengths - offset
        J = -(scale[:, None] * W[rows].T)  # (m, dof)
        return r, J

    r, J = evaluate(X)
    cost = float(r @ r)
    lam = 1e-6
    step_norm = math.inf
    status = FkStatus.MAX_ITERATIONS
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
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
            if not np.all(np.isfinite(X_new)):
                lam *= 10.0
                continue
            r_new, J_new = evaluate(X_new)
            cost_new = float(r_new @ r_new)
            if cost_new <= cost or float(np.linalg.norm(delta)) < step_tolerance:
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            status = FkStatus.DIVERGED
            break
        X, r, J, cost = X_new, r_new, J_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        step_norm = float(np.linalg.norm(delta))
        if np.linalg.norm(X[:3] - centre) > 100.0 * size:
            status = FkStatus.DIVERGED
            break
        tiny = 1e-15 * (1.0 + float(l_meas.max()))
        if step_norm < step_tolerance or float(np.abs(r).max()) < tiny:
            status = FkStatus.CONVERGED
            break
    residual = float(np.abs(r).max())
    if status is FkStatus.CONVERGED and residual > residual_tolerance:
        status = FkStatus.INCONSISTENT
    if status is FkStatus.MAX_ITERATIONS and residual <= residual_tolerance and step_norm < 1e-9:
        status = FkStatus.CONVERGED
    message = {
        FkStatus.CONVERGED: "",
        FkStatus.INCONSISTENT: f"least-squares minimum leaves a residual of {residual:.3g} m "
        f"(> {residual_tolerance:.3g} m): the lengths do not close the loop",
        FkStatus.MAX_ITERATIONS: f"no convergence in {max_iterations} iterations "
        f"(residual {residual:.3g} m)",
        FkStatus.DIVERGED: "the iterate left the robot's region or no descent step was found",
    }[status]
    return ForwardKinematicsResult(
        pose=_frozen(X),
        status=status,
        residual=residual,
        residuals=_frozen(r),
        iterations=it,
        step=step_norm,
        message=message,
    )


def loop_closure_violation(robot: Robot, lengths: Array, model: GeometricModel = "I") -> str:
    """A necessary condition on measured lengths, checked before iterating ('' when it holds).

    For every pair of cables the triangle inequality bounds |l_i − l_j| from above by
    |A_i − A_j| + |b_i − b_j| and l_i + l_j from below by |A_i − A_j| − |b_i − b_j|; with
    pulleys (model II) each length may differ from |A_i B_i| by at most (2 + 2π) r_p,i.
    Non-positive lengths violate it too.
    """
    if np.any(lengths <= 0):
        k = int(np.flatnonzero(lengths <= 0)[0])
        return f"length of cable {k + 1} is not positive ({lengths[k]:.6g} m)"
    A, b = robot.exit_points, robot.anchor_points
    dA = np.linalg.norm(A[:, None] - A[None], axis=-1)
    db = np.linalg.norm(b[:, None] - b[None], axis=-1)
    slack = (2.0 + 2.0 * np.pi) * robot.pulley_radius if model == "II" else np.zeros(robot.m)
    pair_slack = slack[:, None] + slack[None] + 1e-9
    too_close = lengths[:, None] + lengths[None] + pair_slack < dA - db
    too_apart = np.abs(lengths[:, None] - lengths[None]) > dA + db + pair_slack
    for bad, what in (
        (too_close, "too short to reach each other"),
        (too_apart, "too different for the frame and platform geometry"),
    ):
        if np.any(bad):
            i, j = np.argwhere(bad)[0]
            return (
                f"cables {i + 1} and {j + 1} cannot close the loop: lengths "
                f"{lengths[i]:.6g} m and {lengths[j]:.6g} m are {what}"
            )
    return ""


def _frozen(a: Array) -> Array:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


__all__ = [
    "FkStatus",
    "ForwardKinematicsResult",
    "forward_kinematics",
    "loop_closure_violation",
    "twist_between",
]
