"""Polygon-family methods (barycenter, SOTDA, ν-intermediate) on a feasible polytope.

:func:`on_feasible_set` turns a feasible set (a :class:`Polygon` at r = 2 or a
:class:`Polytope` at any other redundancy) and an optional affine stiffness model into a
:class:`Distribution` with the one verdict rule (:func:`solvers.tension.finish.finish`): an
empty set is INFEASIBLE, a set without interior (point, segment, flat polytope) DEGENERATE,
an elastically unstable choice UNSTABLE. It serves both the robot path at redundancy ≠ 2
(:func:`robot_polytope_method`, called from ``methods.polygon_method``) and the raw-problem path
(:mod:`solvers.tension.problem`); continuity (rate limit) applies when a context is given.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.tension.continuity import DistributionContext, apply_continuity
from solvers.tension.finish import finish
from solvers.tension.polytope import polytope_from_parametrisation
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.selection import FeasibleSet, Stiffness, select, so_form, stiffness_outcome
from solvers.tension.stiffness_affine import affine_stiffness_general

Array = npt.NDArray[np.float64]


def on_feasible_set(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    nu: float,
    poly: FeasibleSet,
    stiff: Stiffness | None,
    form: str,
    grid_resolution: int,
) -> Distribution:
    """The method's tensions on ``poly`` (module doc); ``stiff`` is needed unless barycenter."""
    key = "polygon" if isinstance(poly, Polygon) else "polytope"
    if poly.is_empty:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            poly.particular,
            lo,
            hi,
            status=Status.INFEASIBLE,
            details={key: poly},
            message=f"feasible {key} is empty: no tensions balance this wrench",
        )
    details: dict[str, Any] = {key: poly}
    lam, so = select(poly, stiff, meth, nu, form, grid_resolution, details)
    if ctx is not None:
        lam, _ = apply_continuity(poly, lam, ctx, details)
    status: Status | None = None
    message = ""
    if stiff is not None and so is not None:
        status, message = stiffness_outcome(poly, stiff, so, lam, details)
    details["lambda"] = lam
    full = "polygon" if isinstance(poly, Polygon) else "full"
    return finish(
        robot,
        ctx,
        meth,
        W,
        w,
        poly.tensions_at(lam),
        lo,
        hi,
        status=status,
        details=details,
        message=message,
        degenerate=poly.kind != full,
    )


def robot_polytope_method(
    robot: Robot,
    X: Array,
    ctx: DistributionContext,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    nu: float,
    probe_d: tuple[Array, Array] | None,
    model: GeometricModel,
    t_p: Array,
    N: Array,
) -> Distribution:
    """A polygon-family method for a robot at redundancy r = N.shape[1] ≠ 2.

    t_p (m,), N (m, r): the parametrisation of W t = −w; probe_d = (δw, d) in the robot's
    rows for the SOTDA methods (``stiffness_affine.probe_in_rows``)."""
    poly = polytope_from_parametrisation(t_p, N, lo, hi)
    stiff = None
    if meth is not Method.BARYCENTER and not poly.is_empty:
        assert probe_d is not None
        stiff = affine_stiffness_general(robot, X, t_p, N, probe_d[0], probe_d[1], model)
    return on_feasible_set(
        robot,
        ctx,
        meth,
        W,
        w,
        lo,
        hi,
        nu,
        poly,
        stiff,
        so_form(meth, ctx.so_form),
        ctx.grid_resolution,
    )


__all__ = ["on_feasible_set", "robot_polytope_method"]
