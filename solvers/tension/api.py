"""Public entry point: :func:`distribute` (one pose) and :func:`distribute_batch` (many poses).

The wrench balanced is w with W t = −w (SPEC §3). If ``wrench`` is not given it is built as

    w = w_g + w_e − (𝕀_p v̇ + C v) − f_c

i.e. gravity (models.statics), the external wrench, the dynamic term when a twist or an
acceleration is given (models.dynamics.dynamic_wrench, Eq. 2.18) and the controller force f_c,
which the cables must add to the platform wrench (TC2, Fig. 4.7: the distribution is applied
to the feed-forward *and* the controller output, so W t = f_d + f_c).

barycenter, sotda_corners and intermediate (corner form) at redundancy 2 run in a compiled
numba kernel (:mod:`solvers.tension.fast`, same method and results as the Python reference
path, which stays available with ``DistributionContext(robot, use_kernel=False)`` and is used
automatically when the kernel's 6×6 partition is ill-conditioned). Call
:func:`solvers.tension.warmup` at start-up: the first call otherwise compiles (or loads) it.

Infeasibility is a status with ``action == "emergency_stop"`` (§4.3.3, §5.4), never an
exception; bad inputs raise models.errors.InvalidInputError, polygon methods at redundancy ≠ 2
raise models.errors.UnsupportedError.

``Distribution.details`` keys (present when they apply):
    polygon (Polygon), lambda / bm_lambda / so_lambda (2,), nu, so_form, so_evaluations,
    so_displacement, displacement and bm_displacement [m] (δp_d at the result and at BM for
    the probe δw = ``direction``), corner_gap [m] and on_boundary (sotda_exact), continuity
    {projection_jump, step, deviation, fraction} with target_lambda / target_tensions (rate
    limit active), clamped / passes (closed forms), qp_status / qp_iterations / polished /
    reference / fallback (QP), lp_margin / lp_status (LP), rank (singular pose).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.robot import Robot
from solvers.tension import closed_form as cf
from solvers.tension import sotda
from solvers.tension.continuity import DistributionContext, apply_continuity
from solvers.tension.polygon import (
    RANK_TOL,
    partition_parametrisation,
    polygon_from_parametrisation,
    polygon_from_partition,
)
from solvers.tension.result import (
    POLYGON_METHODS,
    Action,
    Distribution,
    Method,
    Polygon,
    Status,
)
from solvers.tension.stiffness_affine import (
    AffineStiffness,
    affine_stiffness,
    affine_stiffness_point,
    affine_stiffness_rotated,
    unit_direction,
)

Array = npt.NDArray[np.float64]

#: relative tolerance for "within bounds" [-] (times max(1, max t_max)) and the band where
#: a feasibility verdict may go either way (LP margin |s*| below it).
BOUND_TOL = 1e-9
VERDICT_BAND = 1e-6
#: methods served by the compiled kernel (solvers.tension.fast) when ctx.use_kernel
FAST_METHODS = frozenset({Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE})


def _method(method: Method | str) -> Method:
    try:
        return Method(method)
    except ValueError:
        names = ", ".join(m.value for m in Method)
        raise UnsupportedError(f"unknown method '{method}', expected one of: {names}",
                               field="method") from None


def _bounds(robot: Robot, t_min: Any, t_max: Any) -> tuple[Array, Array]:
    m = robot.m
    try:
        lo = np.broadcast_to(np.asarray(robot.t_min if t_min is None else t_min, float), (m,))
        hi = np.broadcast_to(np.asarray(robot.t_max if t_max is None else t_max, float), (m,))
    except ValueError:
        raise InvalidInputError(f"tension bounds must be scalars or ({m},)",
                                field="t_min") from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise InvalidInputError("tension bounds must be finite", field="t_max")
    if np.any(lo < 0) or np.any(lo > hi):
        raise InvalidInputError("need 0 ≤ t_min ≤ t_max", field="t_min")
    return lo.astype(float), hi.astype(float)


MAX_MAGNITUDE = 1e9  # [SI] larger inputs (poses, wrenches, twists) are rejected as unphysical


def _vec(value: Any, n: int, name: str) -> Array:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not math.isfinite(sum(arr.tolist())):
        raise InvalidInputError(f"expected {n} finite values, got shape {arr.shape}", field=name)
    if max(map(abs, arr.tolist())) > MAX_MAGNITUDE:
        raise InvalidInputError(f"values beyond ±{MAX_MAGNITUDE:g} are not physical", field=name)
    return arr


def build_wrench(
    robot: Robot,
    pose: Array,
    ctx: DistributionContext,
    *,
    wrench: Any = None,
    external_wrench: Any = None,
    twist: Any = None,
    acceleration: Any = None,
    controller_force: Any = None,
) -> Array:
    """The wrench w to balance (6,) [N, N·m] (see module doc)."""
    if wrench is not None:
        w = _vec(wrench, 6, "wrench")
    elif twist is not None or acceleration is not None:
        from models.dynamics import dynamic_wrench

        ext = None if external_wrench is None else _vec(external_wrench, 6, "external_wrench")
        tw = None if twist is None else _vec(twist, 6, "twist")
        ac = None if acceleration is None else _vec(acceleration, 6, "acceleration")
        w = -np.asarray(dynamic_wrench(robot, pose, tw, ac, ext), dtype=float)
    else:
        w = ctx.gravity(pose)
        if external_wrench is not None:
            w = w + _vec(external_wrench, 6, "external_wrench")
    if controller_force is not None:
        w = w - _vec(controller_force, 6, "controller_force")
    return w


def distribute(
    robot: Robot,
    pose: npt.ArrayLike,
    *,
    wrench: npt.ArrayLike | None = None,
    external_wrench: npt.ArrayLike | None = None,
    twist: npt.ArrayLike | None = None,
    acceleration: npt.ArrayLike | None = None,
    controller_force: npt.ArrayLike | None = None,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    direction: npt.ArrayLike = (0, 1, 0, 0, 0, 0),
    model: str = "I",
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    reference: npt.ArrayLike | None = None,
    context: DistributionContext | None = None,
) -> Distribution:
    """Cable tensions t (m,) [N] with W t = −w and t_min ≤ t ≤ t_max at one pose (6,).

    Args:
        robot, pose: the robot and its pose [x, y, z, φx, φy, φz] [m, rad].
        wrench: the total wrench to balance (6,) [N, N·m]; else built from gravity,
            ``external_wrench``, the dynamic term (``twist``, ``acceleration``) and
            ``controller_force`` (module doc).
        method: a :class:`Method` or its name.
        nu: ν ∈ [0, 1) for ``intermediate``.
        direction: δw_e (6,) for SOTDA [N, N·m]; the displacement is measured along its unit
            vector d (default: 1 N along y_b, the ROWC water jet).
        model: geometric model "I" (point exit points) or "II" (swivel pulleys).
        t_min, t_max: override the robot's bounds (scalars or (m,)) [N].
        reference: t_ref (m,) for ``qp_reference`` (default: previous tensions, else median).
        context: a :class:`DistributionContext` for this robot (QP warm start, previous
            tensions, rate limit); a fresh one is made if None.
    Returns:
        :class:`Distribution`.
    """
    meth = _method(method)
    if model not in ("I", "II"):
        raise InvalidInputError(f"unknown geometric model '{model}', expected 'I' or 'II'",
                                field="model")
    if context is None:
        ctx = DistributionContext(robot)
    else:
        if context.robot is not robot:
            raise InvalidInputError("context was built for another robot", field="context")
        ctx = context
    X = _vec(pose, 6, "pose")
    if robot.dof != 6:
        raise UnsupportedError("tension distribution is implemented for 6-DoF platforms",
                               field="robot.dof")
    if t_min is None and t_max is None:
        lo, hi = ctx.t_min, ctx.t_max
    else:
        lo, hi = _bounds(robot, t_min, t_max)
    if meth is Method.INTERMEDIATE and not 0.0 <= nu < 1.0:
        raise InvalidInputError("ν must be in [0, 1)", field="nu")
    if meth in POLYGON_METHODS and robot.redundancy != 2:
        raise UnsupportedError(
            f"method '{meth.value}' needs a feasible polygon (redundancy 2); this robot has "
            f"redundancy {robot.redundancy}: use qp_min_norm, qp_reference, qp_stiffness or "
            "lp_feasibility", field="method")
    point_model = model == "I" or not robot.has_pulleys
    if meth in FAST_METHODS and ctx.use_kernel:
        from solvers.tension.fast import polygon_fast

        grav = wrench is None and twist is None and acceleration is None
        if grav:  # gravity added in the kernel (same expression as ctx.gravity)
            w_in = np.zeros(6) if external_wrench is None else \
                _vec(external_wrench, 6, "external_wrench").copy()
            if controller_force is not None:
                w_in = w_in - _vec(controller_force, 6, "controller_force")
        else:
            w_in = build_wrench(robot, X, ctx, wrench=wrench, twist=twist,
                                external_wrench=external_wrench, acceleration=acceleration,
                                controller_force=controller_force)
        fast = polygon_fast(robot, X, ctx, meth, w_in, lo, hi, nu, direction, point_model,
                            grav)
        if fast is not None:
            return fast
    w = build_wrench(robot, X, ctx, wrench=wrench, external_wrench=external_wrench, twist=twist,
                     acceleration=acceleration, controller_force=controller_force)
    W, l = ctx.wrench_and_lengths(X, "I" if point_model else "II")
    if meth in POLYGON_METHODS:
        return _polygon_method(robot, X, ctx, meth, W, w, lo, hi, nu, direction, model,
                               point_model, l)
    if meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED):
        return _closed_method(robot, ctx, meth, W, w, lo, hi)
    if meth is Method.LP_FEASIBILITY:
        return _lp_method(robot, ctx, W, w, lo, hi)
    return _qp_method(robot, ctx, meth, W, w, lo, hi, reference, point_model, l, X, model)


# --------------------------------------------------------------------------------------------
def finish(
    robot: Robot,
    ctx: DistributionContext | None,
    meth: Method,
    W: Array,
    w: Array,
    t: Array,
    lo: Array,
    hi: Array,
    *,
    status: Status | None = None,
    details: dict[str, Any] | None = None,
    message: str = "",
) -> Distribution:
    """Assemble a Distribution; status from the bounds unless given."""
    from models.drives import tension_to_torque

    rl = (W @ t + w).tolist()
    tl, lol, hil = t.tolist(), lo.tolist(), hi.tolist()
    residual = max(map(abs, rl))
    scale = 1.0 + max(map(abs, w.tolist())) + float(np.abs(W).sum(axis=1).max()) * max(
        map(abs, tl))
    mmin = min([a - c for a, c in zip(tl, lol)])
    mmax = min([c - a for a, c in zip(tl, hil)])
    tol = BOUND_TOL * max(1.0, max(hil))
    if status is None:
        ok = mmin >= -tol and mmax >= -tol and residual <= 1e-8 * scale
        status = Status.FEASIBLE if ok else Status.OUT_OF_BOUNDS
    action: Action = (
        "none" if status in (Status.FEASIBLE, Status.DEGENERATE) else "emergency_stop"
    )
    if ctx is not None and action == "none":
        ctx.previous = t
    return Distribution(
        tensions=t,
        motor_torques=np.asarray(tension_to_torque(robot, t), dtype=float),
        status=status,
        action=action,
        residual=residual,
        scaled_residual=residual / scale,
        margin_min=mmin,
        margin_max=mmax,
        wrench=w,
        method=meth,
        details=details or {},
        message=message,
    )


def fast_polygon(W: Array, w: Array, lo: Array, hi: Array) -> tuple[Polygon | None, int]:
    """Polygon from an SVD parametrisation; (None, rank) if rank(W) < m − 2."""
    U, s, Vt = np.linalg.svd(W)
    m = W.shape[1]
    rank = int(np.sum(s > RANK_TOL * s[0]))
    if rank != m - 2:
        return None, rank
    t_p = -(Vt[:rank].T @ ((U[:, :rank].T @ w) / s[:rank]))
    N = Vt[rank:].T
    return polygon_from_parametrisation(t_p, N, lo, hi), rank


def _polygon_method(
    robot: Robot, X: Array, ctx: DistributionContext, meth: Method, W: Array, w: Array,
    lo: Array, hi: Array, nu: float, direction: Any, model: str, point_model: bool,
    l: Array,
) -> Distribution:
    poly: Polygon | None = None
    fp = ctx.free_pair()
    if fp is not None:
        par = partition_parametrisation(W, w, fp[0], fp[1])
        if par is not None:
            poly = polygon_from_partition(par[0], par[1], lo, hi, fp[0])
    if poly is None:
        poly, rank = fast_polygon(W, w, lo, hi)
    if poly is None:
        t = cf.pseudo_inverse(W, w)
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.SINGULAR,
                      details={"rank": rank},
                      message=f"wrench matrix rank {rank} < {W.shape[0]}: singular pose")
    if poly.is_empty:
        return finish(robot, ctx, meth, W, w, poly.particular, lo, hi, status=Status.INFEASIBLE,
                      details={"polygon": poly},
                      message="feasible polygon is empty: no tensions balance this wrench")
    details: dict[str, Any] = {"polygon": poly, "bm_lambda": poly.barycenter}
    lam = poly.barycenter
    stiff: AffineStiffness | None = None
    if meth is not Method.BARYCENTER:
        probe, d = unit_direction(direction)
        if point_model:
            k = ctx.cable_stiffness(l)
            R, b = ctx.anchors(X)
            stiff = affine_stiffness_rotated(ctx.platform_blocks, R, W, W[:3].T, b, l, k,
                                             poly.particular, poly.null_basis, probe, d)
            if ctx.com_offset:  # K_g (models.stiffness, gravity=True)
                from models.dynamics import gravity_stiffness

                stiff = AffineStiffness(stiff.K0 + gravity_stiffness(robot, X), stiff.K1,
                                        stiff.K2, probe, d)
        else:
            stiff = affine_stiffness(robot, X, poly.particular, poly.null_basis, probe, d, model)
        if meth is Method.SOTDA_GRID or (meth is Method.INTERMEDIATE and ctx.so_form == "grid"):
            so = sotda.grid(poly, stiff, ctx.grid_resolution)
        elif meth is Method.SOTDA_EXACT or (
            meth is Method.INTERMEDIATE and ctx.so_form == "exact"
        ):
            so = sotda.exact(poly, stiff)
        else:
            so = sotda.corners(poly, stiff)
        details.update(so_lambda=so.lam, so_displacement=so.displacement,
                       so_evaluations=so.evaluations, so_form=so.form)
        if "corner_gap" in so.info:  # exact form: how far the real-time corner answer is
            details["corner_gap"] = so.info["corner_gap"]
            details["on_boundary"] = so.info["on_boundary"]
        lam = sotda.intermediate(poly.barycenter, so.lam, nu) if meth is Method.INTERMEDIATE \
            else so.lam
        details["nu"] = nu if meth is Method.INTERMEDIATE else 1.0
    lam, _ = apply_continuity(poly, lam, ctx, details)
    if stiff is not None:
        bm_value = so.info.get("bm_value")
        details["bm_displacement"] = float(bm_value) if isinstance(bm_value, float) else \
            stiff.displacement_one(poly.barycenter)
        details["displacement"] = so.displacement if lam is so.lam else \
            stiff.displacement_one(lam)
    details["lambda"] = lam
    t = poly.tensions_at(lam)
    status = Status.DEGENERATE if poly.kind != "polygon" else None
    return finish(robot, ctx, meth, W, w, t, lo, hi, status=status, details=details)


def _verdict(W: Array, w: Array, lo: Array, hi: Array) -> tuple[bool, float | None]:
    """Is the feasible set non-empty? Polygon at redundancy 2, LP (clarabel) otherwise."""
    m = W.shape[1]
    if m - W.shape[0] == 2:
        poly, _ = fast_polygon(W, w, lo, hi)
        if poly is not None:
            return not poly.is_empty, None
    from solvers.tension.reference import lp_margin

    res = lp_margin(W, w, lo, hi)
    return bool(res.margin >= 0.0), res.margin


def _closed_method(
    robot: Robot, ctx: DistributionContext, meth: Method, W: Array, w: Array, lo: Array,
    hi: Array,
) -> Distribution:
    details: dict[str, Any] = {}
    if meth is Method.PSEUDO_INVERSE:
        t = cf.pseudo_inverse(W, w)
    else:
        res = cf.closed_form(W, w, lo, hi) if meth is Method.CLOSED_FORM else \
            cf.closed_form_improved(W, w, lo, hi)
        t = res.tensions
        details = {"clamped": res.clamped, "passes": res.passes}
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details)
    if d.status is Status.OUT_OF_BOUNDS:
        feasible, margin = _verdict(W, w, lo, hi)
        details["lp_margin"] = margin
        if not feasible:
            return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.INFEASIBLE,
                          details=details, message="no tensions within the bounds balance "
                          "this wrench")
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.OUT_OF_BOUNDS,
                      details=details, message=f"{meth.value} leaves the bounds although a "
                      "feasible distribution exists: use a polygon or QP method")
    return d


def _lp_method(
    robot: Robot, ctx: DistributionContext, W: Array, w: Array, lo: Array, hi: Array
) -> Distribution:
    from solvers.tension.reference import lp_margin

    res = lp_margin(W, w, lo, hi)
    details = {"lp_margin": res.margin, "lp_status": res.status}
    meth = Method.LP_FEASIBILITY
    if not np.isfinite(res.margin) and np.isnan(res.margin):
        return finish(robot, ctx, meth, W, w, cf.pseudo_inverse(W, w), lo, hi,
                      status=Status.SOLVER_ERROR, details=details, message="LP solver failed")
    if res.margin < 0.0 or not np.all(np.isfinite(res.tensions)):
        t = res.tensions if np.all(np.isfinite(res.tensions)) else cf.pseudo_inverse(W, w)
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.INFEASIBLE,
                      details=details, message="LP: no tensions within the bounds")
    band = VERDICT_BAND * max(1.0, float(np.max(hi)))
    d = finish(robot, ctx, meth, W, w, res.tensions, lo, hi, details=details)
    if d.status is Status.FEASIBLE and res.margin <= band:
        return finish(robot, ctx, meth, W, w, res.tensions, lo, hi, status=Status.DEGENERATE,
                      details=details)
    return d


def _qp_method(
    robot: Robot, ctx: DistributionContext, meth: Method, W: Array, w: Array, lo: Array,
    hi: Array, reference: Any, point_model: bool, l: Array, X: Array, model: str,
) -> Distribution:
    from solvers.tension.qp import TensionQP

    m = W.shape[1]
    h = np.ones(m)
    r = np.zeros(m)
    details: dict[str, Any] = {}
    if meth is Method.QP_REFERENCE:
        if reference is not None:
            r = _vec(reference, m, "reference")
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
            from models.stiffness import cable_stiffness

            k = np.asarray(cable_stiffness(robot, X, model), dtype=float)  # type: ignore[arg-type]
        h = float(np.mean(k)) / k  # elastic energy Σ t²/(2k), normalised
    qp = ctx.qp(m, W.shape[0])
    assert isinstance(qp, TensionQP)
    res = qp.solve(W, w, lo, hi, h, r)
    details.update(qp_status=res.status, qp_iterations=res.iterations, polished=res.polished)
    if res.solved and res.polished:
        d = finish(robot, ctx, meth, W, w, res.tensions, lo, hi, details=details)
        if d.status is Status.FEASIBLE:
            return d
    feasible, margin = _verdict(W, w, lo, hi)
    details["lp_margin"] = margin
    t = res.tensions if np.all(np.isfinite(res.tensions)) else cf.pseudo_inverse(W, w)
    if not feasible:
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.INFEASIBLE,
                      details=details, message="no tensions within the bounds balance this "
                      "wrench")
    # feasible but the QP did not deliver: fall back to the reference solver
    from solvers.tension.reference import qp_reference

    t2, st = qp_reference(W, w, lo, hi, h, r)
    details["fallback"] = f"clarabel: {st}"
    if t2 is not None:
        from solvers.tension.qp import polish

        tp = polish(W, w, lo, hi, h, r, t2)
        d = finish(robot, ctx, meth, W, w, tp if tp is not None else t2, lo, hi, details=details)
        if d.status is Status.FEASIBLE:
            return d
    band = VERDICT_BAND * max(1.0, float(np.max(hi)))
    if margin is not None and margin <= band:
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.DEGENERATE
                      if np.all(t >= lo - band) and np.all(t <= hi + band) else
                      Status.SOLVER_ERROR, details=details,
                      message="feasible set is (nearly) a single point")
    return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.SOLVER_ERROR,
                  details=details, message="QP did not converge on a feasible problem")


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BatchDistribution:
    """Distributions at N poses: tensions (N, m) [N], status (N,) of Status values,
    residual (N,) ‖W t + w‖∞, margin (N,) min distance to a bound [N]."""

    tensions: Array
    status: npt.NDArray[np.object_]
    residual: Array
    margin: Array
    method: Method


def distribute_batch(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    wrenches: npt.ArrayLike | None = None,
    external_wrench: npt.ArrayLike | None = None,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    direction: npt.ArrayLike = (0, 1, 0, 0, 0, 0),
    model: str = "I",
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    parallel: bool = False,
    use_kernel: bool = True,
) -> BatchDistribution:
    """Distributions at N poses (N, 6); ``wrenches`` (N, 6) or (6,) is the wrench to balance.

    Vectorised W, wrench and SVD over the poses, then the per-pose polygon selection, for
    barycenter, pseudo_inverse, closed_form (any model) and sotda_corners / intermediate
    (model I or robots without pulleys). Every other method / model combination is served by
    a loop over :func:`distribute` with one :class:`DistributionContext` (same results).

    barycenter, sotda_corners and intermediate with model I (or no pulleys) run in the
    compiled kernel (``use_kernel``, default) in one call over all poses; ``parallel=True``
    spreads the poses over threads (numba prange; each pose is independent, so the results
    are the same). Poses where the kernel's 6×6 partition is ill-conditioned are redone by
    :func:`distribute` (reference path).
    """
    from models.kinematics import cable_geometry, wrench_from_geometry
    from models.statics import gravity_wrench

    meth = _method(method)
    if meth in POLYGON_METHODS and robot.redundancy != 2:
        raise UnsupportedError(f"method '{meth.value}' needs redundancy 2", field="method")
    X = np.asarray(poses, dtype=float).reshape(-1, 6)
    lo, hi = _bounds(robot, t_min, t_max)
    vectorised = meth in (Method.BARYCENTER, Method.PSEUDO_INVERSE, Method.CLOSED_FORM) or (
        meth in (Method.SOTDA_CORNERS, Method.INTERMEDIATE)
        and (model == "I" or not robot.has_pulleys))
    if not vectorised:
        ctx = DistributionContext(robot)
        ws_in = None if wrenches is None else np.broadcast_to(
            np.asarray(wrenches, dtype=float), (X.shape[0], 6))
        ds = [distribute(robot, X[i], wrench=None if ws_in is None else ws_in[i],
                         external_wrench=external_wrench, method=meth, nu=nu,
                         direction=direction, model=model, t_min=lo, t_max=hi, context=ctx)
              for i in range(X.shape[0])]
        st = np.empty(len(ds), dtype=object)
        st[:] = [d.status for d in ds]
        return BatchDistribution(
            np.array([d.tensions for d in ds]).reshape(-1, robot.m), st,
            np.array([d.residual for d in ds]), np.array([d.margin for d in ds]), meth)
    if wrenches is not None:
        ws = np.broadcast_to(np.asarray(wrenches, dtype=float), (X.shape[0], 6))
    else:
        ws = gravity_wrench(robot, X)
        if external_wrench is not None:
            ws = ws + np.asarray(external_wrench, dtype=float)
    if use_kernel and meth in FAST_METHODS and (model == "I" or not robot.has_pulleys):
        kb = _kernel_batch(robot, X, ws, meth, lo, hi, nu, direction, parallel)
        if kb is not None:
            return kb
    geom = cable_geometry(robot, X, model)  # type: ignore[arg-type]
    Ws = wrench_from_geometry(geom)
    n_pose, m = X.shape[0], robot.m
    T = np.full((n_pose, m), np.nan)
    status = np.empty(n_pose, dtype=object)
    if meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM):
        P = np.linalg.pinv(Ws)
        if meth is Method.PSEUDO_INVERSE:
            T = -np.einsum("nij,nj->ni", P, ws)
        else:
            tm = 0.5 * (lo + hi)
            T = tm - np.einsum("nij,nj->ni", P, np.einsum("nij,j->ni", Ws, tm) + ws)
        ok = np.all((lo - 1e-9 <= T) & (hi + 1e-9 >= T), axis=1)
        status[:] = [Status.FEASIBLE if o else Status.OUT_OF_BOUNDS for o in ok]
    else:
        U, s, Vt = np.linalg.svd(Ws)
        rank = np.sum(s > RANK_TOL * s[:, :1], axis=1)
        coef = np.einsum("nji,nj->ni", U[:, :, :6], ws) / s[:, :6]
        TP = -np.einsum("nji,nj->ni", Vt[:, :6, :], coef)
        probe, d = unit_direction(direction)
        need_k = meth is not Method.BARYCENTER
        for i in range(n_pose):
            if rank[i] != m - 2:
                status[i] = Status.SINGULAR
                continue
            N = Vt[i, 6:].T
            poly = polygon_from_parametrisation(TP[i], N, lo, hi)
            if poly.is_empty:
                status[i] = Status.INFEASIBLE
                T[i] = TP[i]
                continue
            lam = poly.barycenter
            if need_k:
                k = robot.stiffness_coefficients / (geom.lengths[i] + robot.dead_lengths)
                stf = affine_stiffness_point(geom.unit_vectors[i], geom.anchors[i],
                                            geom.free_lengths[i], k, TP[i], N, probe, d)
                if np.any(np.asarray(robot.platform.com) != 0.0):
                    from models.dynamics import gravity_stiffness

                    stf = AffineStiffness(stf.K0 + gravity_stiffness(robot, X[i]), stf.K1,
                                          stf.K2, probe, d)
                so = sotda.corners(poly, stf).lam
                lam = so if meth is Method.SOTDA_CORNERS else sotda.intermediate(lam, so, nu)
            T[i] = poly.tensions_at(lam)
            status[i] = Status.FEASIBLE if poly.kind == "polygon" else Status.DEGENERATE
    res = np.abs(np.einsum("nij,nj->ni", Ws, np.nan_to_num(T)) + ws).max(axis=1)
    margin = np.minimum((T - lo).min(axis=1), (hi - T).min(axis=1))
    return BatchDistribution(T, status, res, margin, meth)


def _kernel_batch(
    robot: Robot, X: Array, ws: Array, meth: Method, lo: Array, hi: Array, nu: float,
    direction: Any, parallel: bool,
) -> BatchDistribution | None:
    from solvers.tension import _kernel as K
    from solvers.tension.fast import batch

    out = batch(robot, X, ws, meth, lo, hi, nu, direction, parallel)
    if out is None:
        return None
    T, codes, kinds, res, margin = out
    # 0 feasible (polygon), 1 degenerate (point / segment), 2 infeasible (empty), 3 redo
    table = np.empty(4, dtype=object)
    table[:] = [Status.FEASIBLE, Status.DEGENERATE, Status.INFEASIBLE, None]
    sel = np.where(codes == K.OK, np.where(kinds == 3, 0, 1),
                   np.where(codes == K.EMPTY, 2, 3))
    status = table[sel]
    redo = np.flatnonzero(codes == K.FALLBACK)
    if redo.size:
        ctx = DistributionContext(robot, use_kernel=False)
        for i in redo.tolist():
            dd = distribute(robot, X[i], wrench=ws[i], method=meth, nu=nu, direction=direction,
                            t_min=lo, t_max=hi, context=ctx)
            T[i], status[i], res[i], margin[i] = dd.tensions, dd.status, dd.residual, dd.margin
    return BatchDistribution(T, status, res, margin, meth)


__all__ = ["BatchDistribution", "build_wrench", "distribute", "distribute_batch", "finish"]
