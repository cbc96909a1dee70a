"""Distributions at many poses: :func:`distribute_batch` and its result
:class:`BatchDistribution`.

The per-pose selection is the one of :func:`solvers.tension.distribute`: the kernel methods go
to the compiled kernel in one call over all poses when the gate gives it the call
(``kernel.plan.kernel_plan``: barycenter, sotda_corners, intermediate at redundancy 2, model
I or II), with the poses where the kernel falls back redone by ``distribute`` on the
reference path; the closed forms (pseudo_inverse, closed_form) of a spatial robot are
vectorised (W, SVD, verdict over the poses); every other method / robot is a loop over
``distribute`` with one context. So ``distribute_batch`` and ``distribute`` give the same
answer at a pose, infeasible ones included (the same informative tensions).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.kinematics import (
    GeometricModel,
    as_poses,
    cable_geometry,
    on_plane,
    short_cable_tolerance,
    wrench_from_geometry,
)
from models.robot import Robot
from models.statics import gravity_wrench, wrench_width
from solvers.tension.continuity import DistributionContext
from solvers.tension.dispatch import distribute
from solvers.tension.inputs import (
    MAX_MAGNITUDE,
    SO_METHODS,
    check_nu,
    parse_method,
    robot_bounds,
    vector,
)
from solvers.tension.kernel import compiled, records
from solvers.tension.kernel.data import kernel_array
from solvers.tension.kernel.plan import KernelPlan, kernel_plan
from solvers.tension.linalg import is_finite, numerical_rank, pinv, singular_values
from solvers.tension.polytope import check_redundancy
from solvers.tension.result import POLYGON_METHODS, Method, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION, probe_in_rows
from solvers.tension.verdict import VERDICTS, clamp_applicable, has_fixed_cable, verdict_codes

Array = npt.NDArray[np.float64]

#: the methods vectorised over the poses outside the kernel (spatial robots)
VECTORISED = frozenset({Method.PSEUDO_INVERSE, Method.CLOSED_FORM})


@dataclass(frozen=True, eq=False)
class BatchDistribution:
    """Distributions at N poses: tensions (N, m) [N], status (N,) of Status values,
    residual (N,) ‖W t + w‖∞, margin (N,) min distance to a bound [N].

    The reply rule of :class:`Distribution` per row: a row is applicable (within its bounds
    exactly) only when its status is feasible or degenerate; :attr:`command_tensions` is
    ``tensions`` with every other row NaN (what a caller may send to drives)."""

    tensions: Array
    status: npt.NDArray[np.object_]
    residual: Array
    margin: Array
    method: Method

    @property
    def applicable(self) -> npt.NDArray[np.bool_]:
        """(N,) True where the row's action is "none" (feasible / degenerate)."""
        return np.array(
            [s in (Status.FEASIBLE, Status.DEGENERATE) for s in self.status], dtype=bool
        )

    @property
    def command_tensions(self) -> Array:
        """(N, m) [N]: the applicable rows' tensions, NaN in every other row."""
        return np.where(self.applicable[:, None], self.tensions, np.nan)


def distribute_batch(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    wrenches: npt.ArrayLike | None = None,
    external_wrench: npt.ArrayLike | None = None,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    direction: npt.ArrayLike = DEFAULT_DIRECTION,
    model: GeometricModel = "I",
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    parallel: bool = False,
    use_kernel: bool = True,
) -> BatchDistribution:
    """Distributions at N poses (N, 6); ``wrenches`` (N, 6) or (6,) is the wrench to balance.

    Each pose gets the answer of :func:`distribute` (module doc): the kernel methods in one
    compiled call over all poses (``use_kernel``, default; ``parallel=True`` spreads the poses
    over threads with numba prange: each pose is independent, so the results are the same),
    poses where the kernel's 6×6 partition is ill-conditioned redone by ``distribute`` on the
    reference path; pseudo_inverse and closed_form vectorised (closed-form answers out of
    bounds redone by ``distribute``, which asks the LP whether any t is feasible); every other
    method / model combination (and every point-mass robot) a loop over ``distribute`` with
    one :class:`DistributionContext`. Statuses follow the same verdict rule
    (:mod:`solvers.tension.verdict`); poses with a cable of ~zero length or a rank-deficient
    W are SINGULAR (never an SVD of a non-finite W).
    """
    meth = parse_method(method)
    argcheck.geometric_model(model)
    per_pose = meth in POLYGON_METHODS and robot.redundancy != 2  # polytope: distribute
    if per_pose:
        check_redundancy(robot.redundancy, meth.value)
    nu = check_nu(meth, nu)
    if meth in SO_METHODS:
        probe_in_rows(direction, robot.wrench_rows)
    X = on_plane(
        robot,
        as_poses(np.asarray(poses, dtype=float).reshape(-1, 6), "poses"),
        "poses",
        per_entry=True,
    )
    if X.size and float(np.abs(X).max()) > MAX_MAGNITUDE:
        raise InvalidInputError(f"values beyond ±{MAX_MAGNITUDE:g} are not physical", field="poses")
    lo, hi = robot_bounds(robot, t_min, t_max)
    n_pose, m = X.shape[0], robot.m
    ws_in: Array | None = None
    if wrenches is not None:
        try:
            ws_in = np.broadcast_to(
                np.asarray(wrenches, dtype=float), (n_pose, wrench_width(robot, wrenches))
            )
        except (TypeError, ValueError):
            raise InvalidInputError("expected (6,) or (N, 6)", field="wrenches") from None
        if not is_finite(ws_in) or (ws_in.size and np.abs(ws_in).max() > MAX_MAGNITUDE):
            raise InvalidInputError("must be finite and physical", field="wrenches")
    ext = None if external_wrench is None else vector(external_wrench, 6, "external_wrench")
    ctx = DistributionContext(robot, use_kernel=use_kernel)
    plan = None if per_pose else kernel_plan(robot, meth, ctx, model)
    if plan is None and (per_pose or robot.dof != 6 or meth not in VECTORISED):
        ds = [
            distribute(
                robot,
                X[i],
                wrench=None if ws_in is None else ws_in[i],
                external_wrench=ext,
                method=meth,
                nu=nu,
                direction=direction,
                model=model,
                t_min=lo,
                t_max=hi,
                context=ctx,
            )
            for i in range(n_pose)
        ]
        st = np.empty(len(ds), dtype=object)
        st[:] = [d.status for d in ds]
        return BatchDistribution(
            np.array([d.tensions for d in ds]).reshape(-1, m),
            st,
            np.array([d.residual for d in ds]),
            np.array([d.margin for d in ds]),
            meth,
        )
    if ws_in is not None:
        ws = ws_in
    else:
        ws = gravity_wrench(robot, X)
        if ext is not None:
            ws = ws + ext
    if plan is not None:
        return _kernel_batch(robot, ctx, plan, X, ws, lo, hi, nu, direction, model, parallel)
    return _closed_batch(robot, meth, X, ws, lo, hi, model)


def _closed_batch(
    robot: Robot, meth: Method, X: Array, ws: Array, lo: Array, hi: Array, model: GeometricModel
) -> BatchDistribution:
    """pseudo_inverse / closed_form vectorised over the poses X (N, 6), wrenches ws (N, 6)."""
    n_pose = X.shape[0]
    geom = cable_geometry(robot, X, model)
    Ws = wrench_from_geometry(geom)
    tol = np.array(
        [
            short_cable_tolerance(robot.exit_extent, float(v))
            for v in np.abs(X[:, :3]).max(axis=1).tolist()
        ]
    )
    bad = ~np.all(geom.lengths > tol[:, None], axis=1) | ~np.all(np.isfinite(Ws), axis=(1, 2))
    Ws = np.where(bad[:, None, None], 0.0, Ws)  # never an SVD of a non-finite W
    rank = numerical_rank(singular_values(Ws))
    rank[bad] = 0
    P = pinv(Ws)
    if meth is Method.PSEUDO_INVERSE:
        T = -np.einsum("nij,nj->ni", P, ws)
    else:
        tm = 0.5 * (lo + hi)
        T = tm - np.einsum("nij,nj->ni", P, np.einsum("nij,j->ni", Ws, tm) + ws)
    T = np.where(np.isfinite(T), T, lo)  # singular poses: t_min (never applied)
    res = np.abs(np.einsum("nij,nj->ni", Ws, T) + ws).max(axis=1)
    scale = (
        1.0 + np.abs(ws).max(axis=1) + np.abs(Ws).sum(axis=2).max(axis=1) * np.abs(T).max(axis=1)
    )
    mmin, mmax = (T - lo).min(axis=1), (hi - T).min(axis=1)
    codes = verdict_codes(
        res, scale, mmin, mmax, float(np.max(hi)), np.full(n_pose, has_fixed_cable(lo, hi))
    )
    verdicts = np.empty(len(VERDICTS), dtype=object)
    verdicts[:] = list(VERDICTS)
    status = verdicts[codes]
    status[rank < robot.dof] = Status.SINGULAR
    applicable = np.array(
        [s is Status.FEASIBLE or s is Status.DEGENERATE for s in status], dtype=bool
    )
    if applicable.any():  # within tol of the bounds: clamped, as finish does (verdict doc)
        T = np.where(applicable[:, None], clamp_applicable(T, lo, hi), T)
        res = np.abs(np.einsum("nij,nj->ni", Ws, T) + ws).max(axis=1)
        mmin, mmax = (T - lo).min(axis=1), (hi - T).min(axis=1)
    redo = (
        np.flatnonzero(status == Status.OUT_OF_BOUNDS)
        if meth is Method.CLOSED_FORM
        else np.zeros(0, dtype=np.int64)
    )
    margin = np.minimum(mmin, mmax)
    if redo.size:  # the LP decides infeasible vs out of bounds, as in distribute
        ctx = DistributionContext(robot)
        for i in redo.tolist():
            dd = distribute(
                robot, X[i], wrench=ws[i], method=meth, t_min=lo, t_max=hi, model=model, context=ctx
            )
            T[i], status[i], res[i], margin[i] = dd.tensions, dd.status, dd.residual, dd.margin
    return BatchDistribution(T, status, res, margin, meth)


def _kernel_batch(
    robot: Robot,
    ctx: DistributionContext,
    plan: KernelPlan,
    X: Array,
    ws: Array,
    lo: Array,
    hi: Array,
    nu: float,
    direction: Any,
    model: GeometricModel,
    parallel: bool,
) -> BatchDistribution:
    """The kernel over the poses X (N, 6) balancing ws (N, 6) (``KernelData.run_batch``), its
    codes mapped to statuses as ``kernel.polygon.kernel_answer`` maps them; FALLBACK poses
    redone by :func:`distribute` on the reference path."""
    kd = ctx.kernel_data
    lo, hi = kernel_array(lo), kernel_array(hi)
    bounds, fixed = kd.bounds(lo, hi)
    probe_d = kd.mode_probe(plan.mode, direction)
    T, headers = kd.run_batch(X, ws, bounds, probe_d, plan.mode, nu, fixed, plan.point, parallel)
    codes = headers[:, records.O_CODE].astype(np.int64)
    verdicts = headers[:, records.O_VERDICT].astype(np.int64)
    res = headers[:, records.O_RESIDUAL]
    margin = np.minimum(headers[:, records.O_MARGIN_MIN], headers[:, records.O_MARGIN_MAX])
    # kernel codes -> statuses; OK poses carry the verdict code (verdict.VERDICTS)
    table = np.empty(len(VERDICTS) + 4, dtype=object)
    table[:] = [*VERDICTS, Status.INFEASIBLE, None, Status.SINGULAR, Status.UNSTABLE]
    n_v = len(VERDICTS)
    sel = np.where(
        codes == compiled.OK,
        verdicts,
        n_v
        + np.where(
            codes == compiled.EMPTY,
            0,
            np.where(codes == compiled.FALLBACK, 1, np.where(codes == compiled.SINGULAR, 2, 3)),
        ),
    )
    status = table[sel]
    res = np.where(codes == compiled.SINGULAR, np.abs(ws).max(axis=1), res)
    margin = np.where(
        codes == compiled.SINGULAR, np.minimum((T - lo).min(axis=1), (hi - T).min(axis=1)), margin
    )
    redo = np.flatnonzero(codes == compiled.FALLBACK)
    if redo.size:
        ref = DistributionContext(robot, use_kernel=False)
        for i in redo.tolist():
            dd = distribute(
                robot,
                X[i],
                wrench=ws[i],
                method=plan.method,
                nu=nu,
                direction=direction,
                model=model,
                t_min=lo,
                t_max=hi,
                context=ref,
            )
            T[i], status[i], res[i], margin[i] = dd.tensions, dd.status, dd.residual, dd.margin
    return BatchDistribution(T, status, res, margin, plan.method)


__all__ = ["VECTORISED", "BatchDistribution", "distribute_batch"]
