"""Elasto-static equilibrium with linear elastic cables (thesis §2.4.2, §2.6; design §5).

Cable model (straight, massless, linear elastic, slack-aware)::

    t_i(X) = k_i · max(0, l_i(X) + l_dead,i − L_i)

with l_i(X) the geometric length exit point → anchor (model I, or model II incl. pulley wrap),
l_dead,i the dead length winch → A_i, k_i [N/m] and L_i [m] constants of the cable state.
Two ways to fix (k, L):

* :func:`cables_at` — the thesis' Eq. 2.27 linearised at a reference pose X₀ carrying
  tensions t₀: k_i = E S / l_total,i(X₀) with l_total = l + l_dead, and L_i such that
  t(X₀) = t₀. This is the model whose exact derivative the stiffness matrix of
  ``models.stiffness`` describes (K = W K_l Wᵀ − (dW/dX) t), so it is the ground truth for K.
* :func:`cables_from_unstrained` — Hooke's law on the unstrained total lengths L_i (what a winch
  pays out): k_i = E S / L_i. It differs from the linearised model by the strain t/(E S)
  (≈ 0.2–0.4 % on ROMP and ROWC).

:func:`equilibrium` solves F(X) = W(X) t(X) + w_e + w_g(X) = 0 for the pose by damped Newton in
twist coordinates δX = [δp, δθ] (δθ rotation vector in F_b). The Newton matrix is a central
finite difference of F, so the ground truth depends only on the geometric model (lengths and W),
not on the stiffness formulas it is used to check. Infeasible physics (no equilibrium, a cable
going slack) is a status or a flag, never an exception.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError, UnsupportedError
from models.forward_kinematics import twist_between
from models.kinematics import GeometricModel, as_poses, cable_geometry, wrench_from_geometry
from models.robot import Robot
from models.rotation import perturb_pose
from models.statics import gravity_wrench

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ElasticCables:
    """Per-cable linear springs: t_i = k_i max(0, l_i(X) + l_dead,i − L_i).

    stiffness (m,) k_i [N/m]; rest_lengths (m,) L_i, total (incl. dead length) [m];
    model: geometric model used for l_i(X).
    """

    stiffness: Array
    rest_lengths: Array
    model: GeometricModel = "I"

    def total_lengths(self, robot: Robot, pose: npt.ArrayLike) -> Array:
        """l_i(X) + l_dead,i (..., m) [m]."""
        return cable_geometry(robot, pose, self.model).lengths + robot.dead_lengths

    def tensions(self, robot: Robot, pose: npt.ArrayLike) -> Array:
        """t(X) (..., m) [N], zero for slack cables."""
        return self.stiffness * np.maximum(self.total_lengths(robot, pose) - self.rest_lengths, 0.0)


def _per_cable(robot: Robot, value: npt.ArrayLike, name: str) -> Array:
    return argcheck.vector(value, robot.m, name)


def cables_at(
    robot: Robot,
    pose: npt.ArrayLike,
    tensions: npt.ArrayLike | None = None,
    model: GeometricModel = "I",
) -> ElasticCables:
    """Eq. 2.27 linearised at X₀: k = E S / l_total(X₀), L = l_total(X₀) − t₀ / k.

    tensions t₀ (m,) [N] are the tensions at ``pose`` X₀ (6,), ≥ 0; default the robot's
    pre-tensions (calibration state). If they do not balance the load at X₀ the equilibrium
    simply lies elsewhere.
    """
    X0 = as_poses(pose)
    if X0.shape != (6,):
        raise InvalidInputError("expected a single pose (6,)", field="pose")
    t0 = _per_cable(robot, robot.pretension if tensions is None else tensions, "tensions")
    if np.any(t0 < 0):
        raise InvalidInputError("tensions must be >= 0", field="tensions")
    l_total = cable_geometry(robot, X0, model).lengths + robot.dead_lengths
    k = robot.young_modulus * robot.cross_section / l_total
    return ElasticCables(stiffness=k, rest_lengths=l_total - t0 / k, model=model)


def cables_from_unstrained(
    robot: Robot, unstrained_lengths: npt.ArrayLike, model: GeometricModel = "I"
) -> ElasticCables:
    """Hooke's law on the unstrained total lengths L (m,) [m] (incl. dead length): k = E S / L."""
    L = _per_cable(robot, unstrained_lengths, "unstrained_lengths")
    if np.any(L <= 0):
        raise InvalidInputError("must be > 0", field="unstrained_lengths")
    return ElasticCables(
        stiffness=robot.young_modulus * robot.cross_section / L, rest_lengths=L, model=model
    )


class EquilibriumStatus(StrEnum):
    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    DIVERGED = "diverged"


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """pose (6,) [m, rad]; tensions (m,) [N]; residual = ‖W t + w_e + w_g‖_∞ [N, N·m];
    slack (m,) bool: cables with zero tension at the equilibrium; iterations."""

    pose: Array
    tensions: Array
    status: EquilibriumStatus
    residual: float
    slack: npt.NDArray[np.bool_]
    iterations: int

    @property
    def ok(self) -> bool:
        return self.status is EquilibriumStatus.CONVERGED


def equilibrium_residual(
    robot: Robot,
    cables: ElasticCables,
    pose: npt.ArrayLike,
    external: Array,
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> tuple[Array, Array]:
    """F(X) = W(X) t(X) + w_e + w_g(X) (6,) [N, N·m] and t(X) (m,) [N]."""
    geom = cable_geometry(robot, pose, cables.model)
    t = cables.stiffness * np.maximum(geom.lengths + robot.dead_lengths - cables.rest_lengths, 0.0)
    F = wrench_from_geometry(geom) @ t + external
    if gravity:
        F = F + gravity_wrench(robot, pose, mass, com)
    return F, t


def equilibrium(
    robot: Robot,
    cables: ElasticCables,
    external: npt.ArrayLike | None = None,
    initial_pose: npt.ArrayLike | None = None,
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    tolerance: float = 1e-9,
    max_iterations: int = 50,
    fd_step: float = 1e-6,
) -> Equilibrium:
    """Pose where the elastic cables balance w_e (and gravity): W(X) t(X) + w_e + w_g(X) = 0.

    Args:
        cables: spring model, see :func:`cables_at` / :func:`cables_from_unstrained`.
        external: w_e (6,) [N, N·m] applied at P, fixed in F_b (None = 0).
        initial_pose: (6,) start [m, rad]; default the robot's home pose.
        gravity: include w_g of the platform (mass, com override the platform's).
        tolerance: on ‖F‖_∞ [N, N·m].
        fd_step: twist step of the central-difference Newton matrix [m, rad].
    """
    if robot.dof != 6:
        raise UnsupportedError("the elasto-static solver needs a rigid platform (dof 6)", "robot")
    w_e = np.zeros(6) if external is None else np.asarray(external, dtype=float)
    if w_e.shape != (6,) or not np.all(np.isfinite(w_e)):
        raise InvalidInputError("expected a finite wrench (6,)", field="external")
    X = np.array(
        as_poses(robot.home_pose if initial_pose is None else initial_pose, "initial_pose"),
        dtype=float,
    )
    if X.shape != (6,):
        raise InvalidInputError("expected a single pose (6,)", field="initial_pose")

    def F_of(pose: Array) -> tuple[Array, Array]:
        return equilibrium_residual(robot, cables, pose, w_e, gravity=gravity, mass=mass, com=com)

    F, t = F_of(X)
    size = float(np.max(robot.frame_box[1] - robot.frame_box[0])) or 1.0
    status = EquilibriumStatus.MAX_ITERATIONS
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        if float(np.abs(F).max()) <= tolerance:
            status = EquilibriumStatus.CONVERGED
            it -= 1
            break
        J = np.empty((6, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = fd_step
            J[:, j] = (F_of(perturb_pose(X, e))[0] - F_of(perturb_pose(X, -e))[0]) / (2 * fd_step)
        try:
            delta = np.linalg.lstsq(J, -F, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            status = EquilibriumStatus.DIVERGED
            break
        # Backtracking on ‖F‖ (damped Newton).
        norm0 = float(np.linalg.norm(F))
        alpha = 1.0
        while alpha > 1e-6:
            X_new = perturb_pose(X, alpha * delta)
            F_new, t_new = F_of(X_new)
            if np.all(np.isfinite(F_new)) and float(np.linalg.norm(F_new)) < norm0:
                break
            alpha *= 0.5
        else:
            # No descent: either at the rounding floor or no equilibrium near here.
            if float(np.abs(F).max()) <= 1e3 * tolerance:
                status = EquilibriumStatus.CONVERGED
            else:
                status = EquilibriumStatus.DIVERGED
            break
        X, F, t = X_new, F_new, t_new
        if np.linalg.norm(X[:3] - robot.frame_box.mean(axis=0)) > 10.0 * size:
            status = EquilibriumStatus.DIVERGED
            break
    else:
        if float(np.abs(F).max()) <= tolerance:
            status = EquilibriumStatus.CONVERGED
    pose = np.array(X)
    pose.setflags(write=False)
    return Equilibrium(
        pose=pose,
        tensions=t,
        status=status,
        residual=float(np.abs(F).max()),
        slack=t <= 0.0,
        iterations=it,
    )


def displacement(
    robot: Robot,
    cables: ElasticCables,
    base_pose: npt.ArrayLike,
    delta_wrench: npt.ArrayLike,
    external: npt.ArrayLike | None = None,
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
    symmetric: bool = True,
) -> Array:
    """Twist δX (6,) [m, rad] of the equilibrium when the external wrench grows by δw.

    With ``symmetric`` the equilibria for w_e ± δw are solved and δX = (X₊ ⊖ X₋)/2, which
    cancels the second-order term; the small-load ground truth for K⁻¹ δw.
    NaN when an equilibrium did not converge.
    """
    w0 = np.zeros(6) if external is None else np.asarray(external, dtype=float)
    dw = np.asarray(delta_wrench, dtype=float)
    kw = {"gravity": gravity, "mass": mass, "com": com}
    plus = equilibrium(robot, cables, w0 + dw, base_pose, **kw)  # type: ignore[arg-type]
    if not plus.ok:
        return np.full(6, np.nan)
    if not symmetric:
        return twist_between(base_pose, plus.pose)
    minus = equilibrium(robot, cables, w0 - dw, base_pose, **kw)  # type: ignore[arg-type]
    if not minus.ok:
        return np.full(6, np.nan)
    return 0.5 * twist_between(minus.pose, plus.pose)


__all__ = [
    "ElasticCables",
    "Equilibrium",
    "EquilibriumStatus",
    "cables_at",
    "cables_from_unstrained",
    "displacement",
    "equilibrium",
    "equilibrium_residual",
]
