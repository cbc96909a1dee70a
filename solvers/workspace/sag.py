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

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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
from solvers.tension.sag import SagDistribution, check_method, distribute_sag
from solvers.workspace.api import MapStatus, OrientationMode, WorkspaceMap
from solvers.workspace.executor import CancelToken
from solvers.workspace.grid import WorkspaceSpec
from solvers.workspace.orientation import OrientationKind, OrientationMap, TiltSet

Array = npt.NDArray[np.float64]

#: poses per call (one fixed point each)
MAX_SAG_POSES = 10_000
#: poses of a synchronous map with sagging cables (points × orientations): a few ms each
#: (2–4 ms at ROMP's and camera4's home poses, up to ~30 ms near camera4's corners), so
#: within the synchronous time budget; larger maps are jobs (at most MAX_SAG_POSES)
MAX_SAG_SYNC_POSES = 400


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


def _margin(robot: Robot, s: SagDistribution) -> float:
    """The answer's smallest distance to a bound at either end of any cable [N] (NaN without
    an applicable answer)."""
    if s.distribution.action != "none" or s.cables is None:
        return float("nan")
    c = s.cables.catenary
    ends = np.concatenate([c.tension_anchor, c.tension_exit])
    lo, hi = np.tile(robot.t_min, 2), np.tile(robot.t_max, 2)
    return float(min((ends - lo).min(), (hi - ends).min()))


def sag_map(
    robot: Robot,
    spec: WorkspaceSpec,
    *,
    orientations: npt.ArrayLike | None = None,
    orientation_mode: OrientationMode = "all",
    orientation_levels: npt.ArrayLike | None = None,
    method: Method | str = "barycenter",
    model: GeometricModel | None = None,
    external_wrench: npt.ArrayLike | None = None,
    max_poses: int = MAX_SAG_POSES,
    progress: Callable[[float], None] | None = None,
    cancel: CancelToken | None = None,
) -> WorkspaceMap:
    """The wrench-feasible map of a :class:`WorkspaceSpec` with sagging cables, as the
    straight model's :class:`WorkspaceMap` (same fields, so the same answers and plots):
    one sagging statics per pose (points × orientations, at most ``max_poses``: else
    InvalidInputError naming ``region``), feasible where it settles on an applicable answer.

    margin (N,) [N]: the method's answer's smallest distance to a bound at either end of a
    cable (barycenter by default: positive when the feasible set has an interior; the
    straight map's margin is the largest uniform slack, which it bounds from below), the
    worst over the orientations ("all") or the best ("any"); NaN where infeasible or not
    evaluated. orientation_levels (K,): as compute_map (``max_level``, for the tilt maps).
    ``cancel`` is polled and ``progress`` called between points; a cancelled map has status
    cancelled and its points after the last evaluated one not evaluated.
    """
    t0 = time.perf_counter()
    geo: GeometricModel = robot.own_model if model is None else model
    meth = parse_method(method)
    check_method(meth)
    n = spec.n
    orient = None if orientations is None else np.atleast_2d(np.asarray(orientations, float))
    if orient is not None and (orient.ndim != 2 or orient.shape[1] != 3):
        raise InvalidInputError("expected (K, 3) XYZ Euler angles", field="orientations")
    k = 1 if orient is None else orient.shape[0]
    if n * k > max_poses:
        raise InvalidInputError(
            f"{n} points × {k} orientations = {n * k} poses > {max_poses}: with catenary "
            "cables each pose is a sagging statics (ms)",
            field="region",
        )
    levels = None if orientation_levels is None else np.asarray(orientation_levels, np.intp)
    base = spec.poses if spec.poses is not None else np.hstack([spec.points, np.zeros((n, 3))])
    per = np.zeros((k, n), dtype=bool)
    per_margin = np.full((k, n), np.nan)
    evaluated = np.zeros(n, dtype=bool)
    completed = True
    for i in range(n):
        if cancel is not None and cancel.is_set():
            completed = False
            break
        for j in range(k):
            X = base[i].copy()
            if orient is not None:
                X[3:] = orient[j]
            s = distribute_sag(robot, X, method=meth, model=geo, external_wrench=external_wrench)
            per_margin[j, i] = _margin(robot, s)
            per[j, i] = bool(np.isfinite(per_margin[j, i]))
        evaluated[i] = True
        if progress is not None:
            progress((i + 1) / n)
    if orientation_mode == "all":
        feasible = per.all(axis=0) & evaluated
        margin = np.where(feasible, np.nanmin(np.where(per, per_margin, np.inf), 0), np.nan)
    else:
        feasible = per.any(axis=0) & evaluated
        margin = np.where(feasible, np.nanmax(np.where(per, per_margin, -np.inf), 0), np.nan)
    max_level = None
    if levels is not None:
        max_level = np.full(n, -1, dtype=np.intp)
        for lv in np.unique(levels):
            ok = per[levels <= lv].all(axis=0) & evaluated
            max_level = np.where(ok & (max_level == lv - 1), lv, max_level)
    count = int(np.count_nonzero(feasible))
    n_eval = int(np.count_nonzero(evaluated))
    return WorkspaceMap(
        feasible=feasible,
        margin=margin,
        points=spec.points,
        orientations=orient,
        per_orientation=per if orient is not None else None,
        per_orientation_margin=per_margin if orient is not None else None,
        orientation_levels=levels,
        max_level=max_level,
        evaluated=evaluated,
        feasible_fraction=float(count / n_eval) if n_eval else float("nan"),
        feasible_volume=float(spec.cell_volume * count) if spec.kind == "grid" else float("nan"),
        feasible_area=float(spec.cell_area * count) if spec.kind == "slice" else float("nan"),
        tolerance=0.0,
        status=MapStatus.COMPLETE if completed else MapStatus.CANCELLED,
        model=geo,
        spec=spec,
        robot_name=robot.name,
        removed_cable=None,
        wrench_closure=False,
        orientation_mode=orientation_mode,
        lp_fallbacks=0,
        elapsed=time.perf_counter() - t0,
    )


def sag_orientation_map(
    robot: Robot,
    spec: WorkspaceSpec,
    tilts: TiltSet,
    kind: OrientationKind = "total",
    **options: Any,
) -> OrientationMap:
    """The orientation workspace of ``tilts`` over a spec's positions with sagging cables
    (:func:`sag_map` with every orientation of the set, "all"), as the straight
    :class:`OrientationMap`: ``max_tilt`` the deepest ring whose cone is feasible."""
    wmap = sag_map(
        robot,
        spec,
        orientations=tilts.orientations,
        orientation_mode="all",
        orientation_levels=tilts.levels,
        **options,
    )
    assert wmap.max_level is not None
    reached = wmap.max_level >= 0
    max_tilt = np.where(reached, tilts.angles[np.maximum(wmap.max_level, 0)], np.nan)
    return OrientationMap(kind, wmap, tilts, max_tilt)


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


__all__ = [
    "MAX_SAG_POSES",
    "MAX_SAG_SYNC_POSES",
    "SagVerdict",
    "SagWorkspace",
    "sag_map",
    "sag_negligible",
    "sag_orientation_map",
    "sag_workspace",
]
