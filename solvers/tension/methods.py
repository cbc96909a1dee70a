"""The reference path of each method family, on a W (n, m) and w already built at a pose:
the polygon methods (:func:`polygon_method`: the feasible polygon at redundancy 2, else the
polytope), the closed forms (:func:`closed_method`), the LP (:func:`lp_method`) and the QPs
(:func:`qp_method`, :func:`qp_distribution`), with the geometry checks that come first
(:func:`geometry_problem`, :func:`rank_of`, :func:`singular_answer`).

:func:`solvers.tension.distribute` dispatches here when the compiled kernel does not answer
(``kernel.plan.kernel_plan``); the raw problems (:mod:`solvers.tension.problem`) use the
closed forms, the LP and the QPs with ``robot`` / ``ctx`` None.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from models.dynamics import gravity_stiffness
from models.kinematics import GeometricModel, short_cable_tolerance
from models.robot import Robot
from models.stiffness import cable_stiffness, stability_eigenvalue, stiffness_matrix
from solvers.tension import closed_form
from solvers.tension.continuity import DistributionContext
from solvers.tension.finish import all_fixed, finish
from solvers.tension.inputs import vector
from solvers.tension.linalg import is_finite, numerical_rank, singular_values, svd
from solvers.tension.polygon import (
    particular_and_basis,
    partition_parametrisation,
    polygon_from_parametrisation,
    polygon_from_partition,
)
from solvers.tension.polytope_method import on_feasible_set, robot_polytope_method
from solvers.tension.qp import TensionQP, polish
from solvers.tension.reference import lp_margin, qp_reference
from solvers.tension.result import Distribution, DistributionDetails, Method, Polygon, Status
from solvers.tension.selection import so_form
from solvers.tension.stiffness_affine import (
    DEFAULT_DIRECTION,
    AffineStiffness,
    affine_stiffness,
    affine_stiffness_general,
    affine_stiffness_rotated,
    unit_direction,
)
from solvers.tension.verdict import stability_verdict, stable_eigenvalue, verdict_band

Array = npt.NDArray[np.float64]


def geometry_problem(robot: Robot, X: Array, W: Array, lengths: Array) -> str:
    """Why W is unusable at pose X (a cable of ~zero length, non-finite W), or ""."""
    tol = short_cable_tolerance(robot.exit_extent, max(abs(X[0]), abs(X[1]), abs(X[2])))
    if not lengths.min() > tol:  # also for NaN
        short = [i + 1 for i, v in enumerate(lengths.tolist()) if not v > tol]
        return (
            f"singular pose: cable(s) {short} shorter than {tol:.3g} m (an anchor on its "
            "exit point): their direction is undefined"
        )
    if not is_finite(W):
        return "singular pose: the wrench matrix is not finite (an anchor on a pulley)"
    return ""


def rank_of(W: Array) -> int:
    """Numerical rank of W (n, m) (``linalg.numerical_rank``)."""
    return int(numerical_rank(singular_values(W)))


def singular_answer(
    robot: Robot,
    ctx: DistributionContext,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    rank: int,
) -> Distribution:
    """SINGULAR: W has rank < n at this pose (the least-squares tensions for reference)."""
    t = closed_form.pseudo_inverse(W, w)
    return finish(
        robot,
        ctx,
        meth,
        W,
        w,
        t,
        lo,
        hi,
        status=Status.SINGULAR,
        details={"rank": rank},
        message=f"wrench matrix rank {rank} < {W.shape[0]}: singular pose",
    )


# --------------------------------------------------------------------------------------------
def fast_polygon(W: Array, w: Array, lo: Array, hi: Array) -> tuple[Polygon | None, int]:
    """Polygon from an SVD parametrisation; (None, rank) if rank(W) < m − 2."""
    U, s, Vt = svd(W)
    m = W.shape[1]
    rank = int(numerical_rank(s))
    if rank != m - 2:
        return None, rank
    t_p = -(Vt[:rank].T @ ((U[:, :rank].T @ w) / s[:rank]))
    N = Vt[rank:].T
    return polygon_from_parametrisation(t_p, N, lo, hi), rank


def polygon_method(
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
    point_model: bool,
    l: Array,
) -> Distribution:
    """Polygon methods on the reference path; probe_d = (δw, d) for the SOTDA methods.
    Redundancy ≠ 2: the feasible polytope (:mod:`solvers.tension.polytope_method`)."""
    if robot.redundancy != 2:
        t_p, N, rank = particular_and_basis(W, w)
        if rank < W.shape[0]:
            return singular_answer(robot, ctx, meth, W, w, lo, hi, rank)
        return robot_polytope_method(robot, X, ctx, meth, W, w, lo, hi, nu, probe_d, model, t_p, N)
    poly: Polygon | None = None
    fp = ctx.free_pair()
    if fp is not None:
        par = partition_parametrisation(W, w, fp[0], fp[1])
        if par is not None:
            poly = polygon_from_partition(par[0], par[1], lo, hi, fp[0])
    if poly is None:
        poly, rank = fast_polygon(W, w, lo, hi)
    if poly is None:
        return singular_answer(robot, ctx, meth, W, w, lo, hi, rank)
    stiff: AffineStiffness | None = None
    if meth is not Method.BARYCENTER and not poly.is_empty:
        probe, d = probe_d if probe_d is not None else unit_direction(DEFAULT_DIRECTION)
        if robot.dof != 6:  # point mass: the 3 × 3 translational block (stiffness_affine)
            gen = affine_stiffness_general(
                robot, X, poly.particular, poly.null_basis, probe, d, model
            )
            stiff = AffineStiffness(gen.K0, gen.Ks[0], gen.Ks[1], probe, d)
        elif point_model:
            k = ctx.cable_stiffness(l)
            R, b = ctx.anchors(X)
            stiff = affine_stiffness_rotated(
                ctx.platform_blocks,
                R,
                W,
                W[:3].T,
                b,
                l,
                k,
                poly.particular,
                poly.null_basis,
                probe,
                d,
            )
            if ctx.com_offset:  # K_g (models.stiffness, gravity=True)
                stiff = AffineStiffness(
                    stiff.K0 + gravity_stiffness(robot, X), stiff.K1, stiff.K2, probe, d
                )
        else:
            stiff = affine_stiffness(robot, X, poly.particular, poly.null_basis, probe, d, model)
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


def _margin_or_none(margin: float) -> float | None:
    return margin if math.isfinite(margin) else None


def feasible_set_margin(W: Array, w: Array, lo: Array, hi: Array) -> float:
    """How feasible {t | W t = −w, lo ≤ t ≤ hi} is, in the LP-margin sense of the verdict:
    −inf (empty), the LP margin s* [N] (clarabel), NaN (non-empty, margin not computed: a
    non-empty polygon at redundancy 2)."""
    if W.shape[1] - W.shape[0] == 2:
        poly, _ = fast_polygon(W, w, lo, hi)
        if poly is not None:
            return -math.inf if poly.is_empty else math.nan
    return lp_margin(W, w, lo, hi).margin


def closed_method(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
) -> Distribution:
    details: DistributionDetails = {}
    if meth is Method.PSEUDO_INVERSE:
        t = closed_form.pseudo_inverse(W, w)
    else:
        res = (
            closed_form.closed_form(W, w, lo, hi)
            if meth is Method.CLOSED_FORM
            else closed_form.closed_form_improved(W, w, lo, hi)
        )
        t = res.tensions
        details = {"clamped": res.clamped, "passes": res.passes}
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details)
    if d.status is Status.OUT_OF_BOUNDS:
        margin = feasible_set_margin(W, w, lo, hi)
        details["lp_margin"] = _margin_or_none(margin)
        d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, lp_margin=margin)
        msg = (
            "no tensions within the bounds balance this wrench"
            if d.status is Status.INFEASIBLE
            else f"{meth.value} leaves the bounds although "
            "a feasible distribution exists: use a polygon or QP method"
        )
        return finish(
            robot, ctx, meth, W, w, t, lo, hi, status=d.status, details=details, message=msg
        )
    return d


def lp_method(
    robot: Robot | None, ctx: DistributionContext | None, W: Array, w: Array, lo: Array, hi: Array
) -> Distribution:
    res = lp_margin(W, w, lo, hi)
    details: DistributionDetails = {
        "lp_margin": _margin_or_none(res.margin),
        "lp_status": res.status,
    }
    meth = Method.LP_FEASIBILITY
    if math.isnan(res.margin):
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            closed_form.pseudo_inverse(W, w),
            lo,
            hi,
            status=Status.SOLVER_ERROR,
            details=details,
            message="LP solver failed",
        )
    t = res.tensions if is_finite(res.tensions) else closed_form.pseudo_inverse(W, w)
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, lp_margin=res.margin)
    if d.status is Status.INFEASIBLE:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            t,
            lo,
            hi,
            status=d.status,
            details=details,
            message="LP: no tensions within the bounds",
        )
    return d


def qp_method(
    robot: Robot,
    ctx: DistributionContext,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    reference: Any,
    point_model: bool,
    l: Array,
    X: Array,
    model: GeometricModel,
) -> Distribution:
    m = W.shape[1]
    h = np.ones(m)
    r = np.zeros(m)
    details: DistributionDetails = {}
    k: Array | None = None
    if meth is Method.QP_REFERENCE:
        if reference is not None:
            r = vector(reference, m, "reference")
            details["reference"] = "given"
        elif ctx.previous is not None:
            r = ctx.previous
            details["reference"] = "previous"
        else:
            r = 0.5 * (lo + hi)
            details["reference"] = "median"
    elif meth is Method.QP_STIFFNESS:
        if point_model:
            k = ctx.cable_stiffness(l)
        else:
            k = np.asarray(cable_stiffness(robot, X, model), dtype=float)
        h = float(np.mean(k)) / k  # elastic energy Σ t²/(2k), normalised
    qp = ctx.qp(m, W.shape[0])
    assert isinstance(qp, TensionQP)
    d = qp_distribution(robot, ctx, meth, W, w, lo, hi, h, r, qp, details)
    return with_stability(robot, ctx, meth, d, X, model) if d.feasible else d


def qp_distribution(
    robot: Robot | None,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    h: Array,
    r: Array,
    qp: TensionQP,
    details: dict[str, Any],
) -> Distribution:
    """min ½ Σ h_i (t_i − r_i)² on W t = −w within the bounds: proxsuite (``qp``), the LP
    verdict when it does not deliver, then the clarabel reference; every cable fixed: t_min.
    ``robot`` / ``ctx`` None for a raw problem (:mod:`solvers.tension.problem`)."""
    band = verdict_band(float(np.max(hi)))
    if float(np.max(hi - lo)) <= band:  # every cable fixed: the only candidate is t = t_min
        t = lo.copy()
        return all_fixed(robot, ctx, meth, W, w, t, lo, hi, details)
    res = qp.solve(W, w, lo, hi, h, r)
    details.update(qp_status=res.status, qp_iterations=res.iterations, polished=res.polished)
    if res.solved and res.polished:
        d = finish(robot, ctx, meth, W, w, res.tensions, lo, hi, details=details)
        if d.feasible:
            return d
    margin = feasible_set_margin(W, w, lo, hi)
    details["lp_margin"] = _margin_or_none(margin)
    # not applicable from here on: the diagnostic is the minimum-norm balance W⁺ w (bounds
    # ignored), a pure function of the request — proxsuite's last iterate on an infeasible
    # problem is not (it can differ between processes in the last digits)
    t = closed_form.pseudo_inverse(W, w)
    if margin < -band:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            t,
            lo,
            hi,
            status=Status.INFEASIBLE,
            details=details,
            message="no tensions within the bounds balance this wrench",
        )
    # feasible but the QP did not deliver: fall back to the reference solver
    t2, st = qp_reference(W, w, lo, hi, h, r)
    details["fallback"] = f"clarabel: {st}"
    if t2 is not None:
        tp = polish(W, w, lo, hi, h, r, t2)
        d = finish(
            robot,
            ctx,
            meth,
            W,
            w,
            tp if tp is not None else t2,
            lo,
            hi,
            details=details,
            lp_margin=margin,
        )
        if d.feasible:
            return d
    return finish(
        robot,
        ctx,
        meth,
        W,
        w,
        t,
        lo,
        hi,
        status=Status.SOLVER_ERROR,
        details=details,
        message="QP did not converge on a feasible problem",
    )


def with_stability(
    robot: Robot,
    ctx: DistributionContext,
    meth: Method,
    d: Distribution,
    X: Array,
    model: GeometricModel,
) -> Distribution:
    """qp_stiffness: report the elastic stability at the result (UNSTABLE if not stable)."""
    if meth is not Method.QP_STIFFNESS:
        return d
    S = stiffness_matrix(robot, X, d.tensions, model)
    eig = stability_eigenvalue(S.K, robot.wrench_rows)
    stable = stable_eigenvalue(eig)
    d.details["stable"] = stable
    d.details["stability_eigenvalue"] = eig
    status, message = stability_verdict(True, stable)
    if status is None:
        return d
    if ctx.previous is d.tensions:  # finish kept it: an unstable choice is not a reference
        ctx.previous = None
    return Distribution(
        d.tensions,
        d.motor_torques,
        status,
        "emergency_stop",
        d.residual,
        d.scaled_residual,
        d.margin_min,
        d.margin_max,
        d.wrench,
        d.method,
        d.details,
        message,
    )


__all__ = [
    "closed_method",
    "fast_polygon",
    "feasible_set_margin",
    "geometry_problem",
    "lp_method",
    "polygon_method",
    "qp_distribution",
    "qp_method",
    "rank_of",
    "singular_answer",
    "with_stability",
]
