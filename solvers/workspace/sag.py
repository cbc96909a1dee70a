"""Wrench-feasible workspace with sagging cables (the catenary cable model).

A pose is feasible with sag when the sagging statics (:func:`solvers.tension.sag.
distribute_sag`) finds anchor tensions τ with W(τ) τ + w = 0 and both ends of every cable
within [t_min, t_max]: its fixed point settles on an applicable answer. Unlike the straight
model's maps (:func:`solvers.workspace.compute_map`, vectorised over poses), this costs one
fixed point — some m distributions — per pose, so it is meant for slices and point lists of a
few hundred poses; the margins come from the method's answer (barycenter by default: the
centre of the feasible set, so a positive margin means the set has an interior).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.catenary import _check_sagging
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import Robot
from models.statics import wrench_to_balance
from solvers.tension.inputs import parse_method
from solvers.tension.problem import StiffnessModel, solve_problem
from solvers.tension.result import Method, Status
from solvers.tension.sag import check_method, distribute_sag
from solvers.workspace.grid import WorkspaceSpec

Array = npt.NDArray[np.float64]

#: poses per call (one fixed point each)
MAX_SAG_POSES = 10_000


@dataclass(frozen=True, eq=False)
class SagWorkspace:
    """Feasibility of N poses with sagging cables.

    poses (N, 6) [m, rad]; feasible (N,) bool; statuses (N,) of the distributions;
    margins (N,) [N] min distance of the answer's tensions (both ends) to a bound, NaN where
    not feasible; max_sag_ratio (N,) [-] and max_angle (N,) [rad] the largest sag ratio and
    chord–tangent angle over the cables (NaN where not feasible); iterations (N,).
    """

    poses: Array
    feasible: npt.NDArray[np.bool_]
    statuses: tuple[Status, ...]
    margins: Array
    max_sag_ratio: Array
    max_angle: Array
    iterations: npt.NDArray[np.int_]

    @property
    def fraction(self) -> float:
        """Share of the poses that are feasible [-]."""
        return float(np.mean(self.feasible)) if self.feasible.size else 0.0


def sag_workspace(
    robot: Robot,
    points: WorkspaceSpec | npt.ArrayLike,
    *,
    method: Method | str = "barycenter",
    model: GeometricModel | None = None,
    external_wrench: npt.ArrayLike | None = None,
) -> SagWorkspace:
    """Feasibility with sag at points (N, 3) (zero orientation) or poses (N, 6), or a
    :class:`WorkspaceSpec`'s points (module doc)."""
    X = _poses(points)
    n = X.shape[0]
    feasible = np.zeros(n, dtype=bool)
    margins, sag, angle = (np.full(n, np.nan) for _ in range(3))
    its = np.zeros(n, dtype=np.int_)
    statuses: list[Status] = []
    for k in range(n):
        s = distribute_sag(robot, X[k], method=method, model=model, external_wrench=external_wrench)
        d = s.distribution
        statuses.append(d.status)
        its[k] = s.iterations
        if d.action == "none" and s.cables is not None:
            c = s.cables.catenary
            feasible[k] = True
            ends = np.concatenate([c.tension_anchor, c.tension_exit])
            lo, hi = np.tile(robot.t_min, 2), np.tile(robot.t_max, 2)
            margins[k] = float(min((ends - lo).min(), (hi - ends).min()))
            sag[k] = float(c.sag_ratio.max())
            angle[k] = float(c.chord_tangent_angle.max())
    return SagWorkspace(X, feasible, tuple(statuses), margins, sag, angle, its)


def _poses(points: WorkspaceSpec | npt.ArrayLike) -> Array:
    """Poses (N, 6) from points (N, 3) (zero orientation), poses (N, 6) or a spec's points."""
    raw = points.points if isinstance(points, WorkspaceSpec) else points
    try:
        P = np.atleast_2d(np.asarray(raw, dtype=float))
    except (TypeError, ValueError):
        raise InvalidInputError(
            "expected (N, 3) points or (N, 6) poses of numbers", field="points"
        ) from None
    if P.ndim != 2 or P.shape[1] not in (3, 6):
        raise InvalidInputError(
            f"expected (N, 3) points or (N, 6) poses, got {P.shape}", field="points"
        )
    if not np.all(np.isfinite(P)):
        raise InvalidInputError("must be finite (no NaN or inf)", field="points")
    if P.shape[0] > MAX_SAG_POSES:
        raise InvalidInputError(
            f"at most {MAX_SAG_POSES} poses with catenary cables", field="points"
        )
    return np.hstack([P, np.zeros((P.shape[0], 3))]) if P.shape[1] == 3 else P


@dataclass(frozen=True, eq=False)
class SagVerdict:
    """Is sag negligible on a robot? The straight model against the catenary over N poses.

    poses (N, 6) [m, rad]; tension_error (N,) [-] the largest |τ_straight − τ_catenary| /
    τ_catenary over the cables (anchor tensions of the same method); length_error (N,) [m] the
    largest |L_straight − L_catenary| of the unstrained lengths (straight: the elastic chord
    plus dead length at its tension); both NaN where either model has no applicable answer;
    disagree (N,) bool: one model finds an applicable answer and the other not;
    max_sag_ratio (N,) [-]; worst_tension, worst_length the maxima (NaN when no pose has
    both answers); tension_tolerance [-], length_tolerance [m] as given; negligible: every
    pose within both tolerances and no disagreement; reason: a sentence saying why.
    """

    poses: Array
    tension_error: Array
    length_error: Array
    disagree: npt.NDArray[np.bool_]
    max_sag_ratio: Array
    worst_tension: float
    worst_length: float
    tension_tolerance: float
    length_tolerance: float
    negligible: bool
    reason: str


def sag_negligible(
    robot: Robot,
    points: WorkspaceSpec | npt.ArrayLike,
    *,
    tension_tolerance: float = 0.01,
    length_tolerance: float = 1e-3,
    method: Method | str = "barycenter",
    model: GeometricModel | None = None,
) -> SagVerdict:
    """Compare the straight model with the catenary over points (N, 3) / poses (N, 6) or a
    :class:`WorkspaceSpec` (at most :data:`MAX_SAG_POSES`): the worst tension error relative
    to the catenary's tensions, the worst unstrained-length error [m], and the verdict
    against ``tension_tolerance`` (0 < ε < 1) and ``length_tolerance`` (> 0) [m].

    The robot is a catenary robot (linear mass > 0 on every cable): its straight twin has the
    same geometry, bounds and material, and massless cables.
    """

    _check_sagging(robot)
    meth = parse_method(method)
    check_method(meth)
    if not 0.0 < tension_tolerance < 1.0:
        raise InvalidInputError("expected a number in (0, 1)", field="tension_tolerance")
    if not length_tolerance > 0.0:
        raise InvalidInputError("expected a number > 0 [m]", field="length_tolerance")
    poses = _poses(points)
    geo = robot.own_model if model is None else model
    n = poses.shape[0]
    t_err, l_err, sag = (np.full(n, np.nan) for _ in range(3))
    disagree = np.zeros(n, dtype=bool)
    EA = robot.stiffness_coefficients
    for k in range(n):
        X = poses[k]
        geom = cable_geometry(robot, X, geo)
        W0 = robot.rows_of(wrench_from_geometry(geom), axis=-2)
        w = robot.rows_of(wrench_to_balance(robot, X))
        if meth is Method.QP_STIFFNESS:
            stiff = StiffnessModel(
                probe=np.ones(W0.shape[0]), cable_stiffness=EA / (geom.lengths + robot.dead_lengths)
            )
        else:
            stiff = None
        d0 = solve_problem(W0, w, robot.t_min, robot.t_max, method=meth, stiffness=stiff)
        s = distribute_sag(robot, X, method=meth, model=model)
        sag_ok = s.distribution.action == "none" and s.cables is not None
        if sag_ok and s.cables is not None:
            sag[k] = float(s.cables.catenary.sag_ratio.max())
        disagree[k] = (d0.action == "none") != sag_ok
        if d0.action != "none" or not sag_ok or s.cables is None:
            continue
        t_cat = s.distribution.tensions
        t_err[k] = float(np.max(np.abs(d0.tensions - t_cat) / t_cat))
        L_straight = (geom.lengths + robot.dead_lengths) / (1.0 + d0.tensions / EA)
        l_err[k] = float(np.max(np.abs(L_straight - s.cables.unstrained_lengths)))
    both = np.isfinite(t_err)
    worst_t = float(np.max(t_err[both])) if np.any(both) else float("nan")
    worst_l = float(np.max(l_err[both])) if np.any(both) else float("nan")
    if np.any(disagree):
        k = int(np.argmax(disagree))
        ok, reason = (
            False,
            (
                f"{int(disagree.sum())} of {n} poses are feasible in one model "
                f"only (first: pose {k}, {poses[k, :3].tolist()} m)"
            ),
        )
    elif not np.any(both):
        ok, reason = False, "no pose has an applicable answer in both models"
    elif worst_t > tension_tolerance or worst_l > length_tolerance:
        ok, reason = (
            False,
            (
                f"the straight model errs by up to {worst_t:.3g} in tension "
                f"(tolerance {tension_tolerance:g}) and {worst_l:.3g} m in length "
                f"(tolerance {length_tolerance:g} m)"
            ),
        )
    else:
        ok, reason = (
            True,
            (
                f"the straight model is within {worst_t:.3g} in tension and "
                f"{worst_l:.3g} m in length over {int(both.sum())} poses"
            ),
        )
    return SagVerdict(
        poses,
        t_err,
        l_err,
        disagree,
        sag,
        worst_t,
        worst_l,
        tension_tolerance,
        length_tolerance,
        ok,
        reason,
    )


__all__ = ["MAX_SAG_POSES", "SagVerdict", "SagWorkspace", "sag_negligible", "sag_workspace"]
