"""Forward kinematics as a CasADi nonlinear least-squares problem (thesis §2.5, design §5).

Given measured cable lengths l_meas (m,) find the pose X minimising ‖r(X)‖² with

    r(X) = l(X) − Δl_el(X, t) − l_meas,   Δl_el = (l(X) + l_dead)(t − t_0) / (E S),

l(X) the IGM I or II (exit point to anchor, incl. pulley wrap) and the elastic elongation only
when ``elastic=True`` (then l_meas is the unstretched length seen by the encoders, t the measured
tensions). The sign follows the cable law of :mod:`models.stiffness` (t = E S Δl / l_total + t_0):
a stretched cable is longer than what the winch paid out.

Solver: Gauss–Newton with a tiny Levenberg damping. The residual, its exact Jacobian (CasADi AD)
and ``steps_per_call`` unrolled GN steps are one CasADi Function built once per robot, model and
elasticity; ``solve`` calls it until the step is below ``tol_step`` — one call (three steps)
for a warm start.

Warm start and recovery: only a CONVERGED pose becomes the next warm start. When a solve from
the warm start (or the given guess) does not converge, it is restarted from robust guesses (the
robot's home pose, then the frame centre at zero orientation) and the best result is returned;
after a failed solve the warm start is the home pose, so one bad set of lengths never poisons
the following cycles. Euler angles of the result are wrapped to (−π, π].

Divergence: an iterate that is not finite, or whose position is farther than
``DIVERGED_FACTOR`` × the exit-point extent from the base origin, ends the solve as FAILED, and
a FAILED result carries no pose (``pose is None``; ``null`` on the wire): a diverged iterate
(≈ 1e150 m) is not an answer.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.estimation.casadi_models import geometry_sym

Array = npt.NDArray[np.float64]

DIVERGED_FACTOR = 100.0  # × robot.exit_extent: an iterate this far away has diverged


class FKStatus(enum.Enum):
    """Outcome of a forward-kinematics solve."""

    CONVERGED = "converged"  # step below tol_step and residual below tol_residual
    INCONSISTENT = "inconsistent"  # converged (stationary) but the lengths do not close the loop
    MAX_ITERATIONS = "max_iterations"  # no convergence within max_iterations
    FAILED = "failed"  # diverged (non-finite or far outside the robot) iterate: no pose


@dataclass(frozen=True, eq=False)
class FKResult:
    """pose (6,) [m, rad], None when FAILED; status; residual ‖r‖_∞ [m] (inf when FAILED);
    residuals (m,) [m]; iterations (GN steps)."""

    pose: Array | None
    status: FKStatus
    residual: float
    residuals: Array
    iterations: int


@lru_cache(maxsize=64)
def _fk_functions(
    robot: Robot, model: GeometricModel, elastic: bool, steps: int
) -> tuple[ca.Function, ca.Function]:
    """(step function, residual function) for the robot; both map v = [X, l_meas, t]."""
    m = robot.m
    X = ca.SX.sym("X", 6)
    lm = ca.SX.sym("l", m)
    t = ca.SX.sym("t", m)

    def residual(pose: ca.SX) -> ca.SX:
        lengths, _, _ = geometry_sym(robot, pose, model)
        if elastic:
            compliance = ca.DM((1.0 / robot.stiffness_coefficients).tolist())
            elong = (
                (lengths + ca.DM(robot.dead_lengths.tolist()))
                * (t - ca.DM(robot.pretension.tolist()))
                * compliance
            )
            return lengths - elong - lm
        return lengths - lm

    r = residual(X)
    J = ca.jacobian(r, X)
    res_fun = ca.Function("fk_residual", [X, lm, t], [r, J])
    Xk = X
    last = ca.SX(0)
    for _ in range(steps):
        rk, Jk = res_fun(Xk, lm, t)
        JtJ = Jk.T @ Jk
        mu = 1e-12 * ca.trace(JtJ)
        dX = ca.solve(JtJ + mu * ca.SX.eye(6), Jk.T @ rk)
        Xk = Xk - dX
        last = ca.norm_inf(dX)
    rk, _ = res_fun(Xk, lm, t)
    # the last unrolled step's size: with quadratic convergence the error left is ~ its square
    step = ca.Function("fk_step", [X, lm, t], [Xk, rk, last])
    return step, res_fun


class ForwardKinematics:
    """Warm-started FK solver for the controller loop (build once per robot, call per cycle).

    Args:
        robot: the robot.
        model: "I" or "II".
        elastic: include the elastic elongation (needs tensions at solve time).
        tol_step: convergence threshold on the GN step ‖ΔX‖_∞ [m, rad].
        tol_residual: residual ‖r‖_∞ [m] above which a stationary point is INCONSISTENT.
        max_iterations: maximum GN steps.
        steps_per_call: GN steps unrolled in one CasADi call.
    The last solution is kept as the next warm start (``solve(guess=None)``); not thread-safe.
    """

    def __init__(
        self,
        robot: Robot,
        model: GeometricModel = "I",
        elastic: bool = False,
        *,
        tol_step: float = 1e-9,
        tol_residual: float = 1e-6,
        max_iterations: int = 50,
        steps_per_call: int = 3,
    ) -> None:
        self.robot = robot
        self.model = argcheck.geometric_model(model)
        self.elastic = bool(elastic)
        self.tol_step = tol_step
        self.tol_residual = tol_residual
        self.max_iterations = max_iterations
        self.steps_per_call = steps_per_call
        self._step, self._residual = _fk_functions(robot, self.model, self.elastic, steps_per_call)
        self._last = np.asarray(robot.home_pose, dtype=float).copy()
        self._zero_t = np.asarray(robot.pretension, dtype=float).copy()

    @property
    def last_pose(self) -> Array:
        """Warm start used when solve() gets no guess (6,)."""
        return self._last.copy()

    def reset(self, pose: npt.ArrayLike | None = None) -> None:
        """Set the warm start (default: the robot's home pose)."""
        self._last = np.asarray(self.robot.home_pose if pose is None else pose, dtype=float).copy()

    def solve(
        self,
        lengths: npt.ArrayLike,
        guess: npt.ArrayLike | None = None,
        tensions: npt.ArrayLike | None = None,
    ) -> FKResult:
        """Pose from measured lengths (m,) [m]; guess (6,) (default: last solution);
        tensions (m,) [N] required when ``elastic``."""
        m = self.robot.m
        lm = np.asarray(lengths, dtype=float)
        if lm.shape != (m,) or not np.all(np.isfinite(lm)):
            raise InvalidInputError(f"expected finite shape ({m},)", "lengths")
        if self.elastic:
            if tensions is None:
                raise InvalidInputError("required for elastic forward kinematics", "tensions")
            t = np.asarray(tensions, dtype=float)
            if t.shape != (m,) or not np.all(np.isfinite(t)):
                raise InvalidInputError(f"expected finite shape ({m},)", "tensions")
        else:
            t = self._zero_t
        X = self._last if guess is None else np.asarray(guess, dtype=float)
        if X.shape != (6,) or not np.all(np.isfinite(X)):
            raise InvalidInputError("expected finite shape (6,)", "guess")
        best = self._run(X, lm, t)
        iterations = best.iterations
        if best.status is not FKStatus.CONVERGED:
            for seed in self._robust_guesses():
                if np.array_equal(seed, X):
                    continue
                res = self._run(seed, lm, t)
                iterations += res.iterations
                if (
                    res.status is FKStatus.CONVERGED
                    or res.residual < best.residual
                    or (best.status is FKStatus.FAILED and res.status is not FKStatus.FAILED)
                ):
                    best = res
                if best.status is FKStatus.CONVERGED:
                    break
        if best.status is FKStatus.CONVERGED and best.pose is not None:
            self._last = best.pose.copy()
        else:  # never warm-start from a failed solve: restart from the home pose next time
            self._last = np.asarray(self.robot.home_pose, dtype=float).copy()
        return FKResult(
            pose=None if best.status is FKStatus.FAILED else best.pose,
            status=best.status,
            residual=best.residual,
            residuals=best.residuals,
            iterations=iterations,
        )

    def _robust_guesses(self) -> list[Array]:
        """Restart points after a failed solve: home pose, frame centre (zero orientation)."""
        home = np.asarray(self.robot.home_pose, dtype=float)
        box = np.asarray(self.robot.frame_box, dtype=float)
        centre = np.r_[box.mean(axis=0), 0.0, 0.0, 0.0]
        return [home.copy(), centre] if np.all(box[1] > box[0]) else [home.copy()]

    def _run(self, X: Array, lm: Array, t: Array) -> FKResult:
        """Gauss–Newton from X until the step is below tol_step (status, wrapped angles)."""
        m = self.robot.m
        X = np.asarray(X, dtype=float).copy()
        X[3:] = _wrap(X[3:])
        iterations = 0
        status = FKStatus.MAX_ITERATIONS
        r = np.full(m, np.nan)
        far = DIVERGED_FACTOR * max(1.0, float(self.robot.exit_extent))
        while iterations < self.max_iterations:
            out = self._step(X, lm, t)
            iterations += self.steps_per_call
            Xn: Array = np.asarray(out[0], dtype=float).ravel()
            dx = out[2]
            if not np.all(np.isfinite(Xn)) or float(np.abs(Xn[:3]).max()) > far:
                status = FKStatus.FAILED
                break
            X, r = Xn, np.asarray(out[1], dtype=float).ravel()
            if float(dx) < self.tol_step:
                status = FKStatus.CONVERGED
                break
        residual = float(np.abs(r).max()) if np.all(np.isfinite(r)) else float("inf")
        if status is FKStatus.FAILED:
            residual = float("inf")
        if status is FKStatus.CONVERGED and residual > self.tol_residual:
            status = FKStatus.INCONSISTENT
        X = X.copy()
        X[3:] = _wrap(X[3:])
        return FKResult(
            pose=X, status=status, residual=residual, residuals=r, iterations=iterations
        )


def _wrap(angles: Array) -> Array:
    """Angles [rad] wrapped to (−π, π]."""
    return np.asarray(-((-angles + np.pi) % (2.0 * np.pi) - np.pi), dtype=float)


__all__ = ["FKResult", "FKStatus", "ForwardKinematics"]
