"""Public entry point: :func:`distribute` (one pose) and :func:`distribute_batch` (many poses).

The wrench balanced is w with W t = −w (design §3). If ``wrench`` is not given it is built as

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

The safety contract (design §9): every answer is tensions within bounds with an honest residual
or a status with ``action == "emergency_stop"`` — infeasible (§4.3.3, §5.4), singular (W rank
deficient, or a cable of ~zero length so W is undefined: checked before any linear algebra),
out_of_bounds, unstable (stiffness methods, sym(K) not positive definite), solver_error —
never an exception for physics. The status comes from the one rule in
:mod:`solvers.tension.verdict`; every linear-algebra call goes through
:mod:`solvers.tension.linalg` (finite input only). Bad inputs raise
models.errors.InvalidInputError; a method that does not apply (polygon methods at redundancy 0
or above :data:`solvers.tension.polytope.MAX_REDUNDANCY`) raises models.errors.UnsupportedError
naming the reason. Redundancy 2 uses the feasible polygon (and the kernel); redundancy 1, 3, 4
the feasible polytope (:mod:`solvers.tension.polytope_method`, details key "polytope").

Point-mass and planar robots (dof 3) are served with their 3-row W (rows ``robot.wrench_rows``:
fx fy fz, resp. fx fy mz): closed forms, QPs, LP and every polygon method, SOTDA on the 3 × 3
stiffness block of those rows; wrenches (and the SOTDA direction) are given as (6,) (a point
mass: zero moment part; a planar robot: fz, mx, my are carried by its plane's support and
dropped) or (3,) in those rows for ``wrench``. A planar robot's poses must lie on its plane
(models.kinematics.on_plane).

``Distribution.details`` keys (present when they apply):
    polygon (Polygon), lambda / bm_lambda / so_lambda (2,), nu, so_form, so_evaluations,
    so_displacement, displacement and bm_displacement [m] (δp_d at the result and at BM for
    the probe δw = ``direction``), corner_gap [m] and on_boundary (sotda_exact), continuity
    {projection_jump, step, deviation, fraction} with target_lambda / target_tensions (rate
    limit active), clamped / passes (closed forms), qp_status / qp_iterations / polished /
    reference / fallback (QP), lp_margin / lp_status (LP), rank (singular pose),
    start / kind / iterations / converged / newton_decrement / fixed_cables (analytic centre,
    smooth slack), penalty / wrench_error / wrench_error_2 / wrench_error_bound /
    wrench_error_threshold (smooth slack; :mod:`solvers.tension.literature`),
    stable / stability_eigenvalue / so_stable (stiffness methods: smallest eigenvalue of the
    symmetric part of K at the result [N/m, N·m/rad], stable when > 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench, gravity_stiffness
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import (
    GeometricModel,
    as_poses,
    cable_geometry,
    on_plane,
    short_cable_tolerance,
    wrench_from_geometry,
)
from models.robot import Robot
from models.statics import controlled_wrench, gravity_wrench, wrench_width
from models.stiffness import cable_stiffness, stability_eigenvalue, stiffness_matrix
from solvers.tension import _kernel as K
from solvers.tension import closed_form as cf
from solvers.tension import kernel_records as R
from solvers.tension import sotda
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import batch, kernel_request, polygon_fast
from solvers.tension.finish import all_fixed, finish
from solvers.tension.hot_path import distribute_lean
from solvers.tension.linalg import NonFiniteError, is_finite, pinv, singular_values, svd
from solvers.tension.literature import (
    DEFAULT_PENALTY,
    LITERATURE_METHODS,
    distribute_literature,
)
from solvers.tension.polygon import (
    RANK_TOL,
    particular_and_basis,
    partition_parametrisation,
    polygon_from_parametrisation,
    polygon_from_partition,
)
from solvers.tension.polytope import check_redundancy
from solvers.tension.polytope_method import on_feasible_set, robot_polytope_method
from solvers.tension.qp import TensionQP, polish
from solvers.tension.reference import lp_margin, qp_reference
from solvers.tension.result import (
    POLYGON_METHODS,
    Distribution,
    Method,
    Polygon,
    Status,
)
from solvers.tension.selection import so_form
from solvers.tension.stiffness_affine import (
    DEFAULT_DIRECTION,
    AffineStiffness,
    affine_stiffness,
    affine_stiffness_general,
    affine_stiffness_point,
    affine_stiffness_rotated,
    probe_in_rows,
    unit_direction,
)
from solvers.tension.verdict import (
    VERDICTS,
    clamp_applicable,
    has_fixed_cable,
    verdict_band,
    verdict_codes,
)

Array = npt.NDArray[np.float64]

#: methods served by the compiled kernel (solvers.tension.fast) when ctx.use_kernel
FAST_METHODS = frozenset({Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE})
#: methods that select by the platform stiffness along a probe direction
SO_METHODS = frozenset({Method.SOTDA_GRID, Method.SOTDA_CORNERS, Method.SOTDA_EXACT,
                        Method.INTERMEDIATE})


def check_nu(meth: Method, nu: Any) -> float:
    """ν as a float; for the intermediate method a real number in [0, 1) (else
    InvalidInputError on field "nu"): the one ν rule of every entry point."""
    if isinstance(nu, bool) or not isinstance(nu, (int, float, np.integer, np.floating)):
        raise InvalidInputError(f"ν must be a number, got {type(nu).__name__}", field="nu")
    value = float(nu)
    if meth is Method.INTERMEDIATE and not 0.0 <= value < 1.0:
        raise InvalidInputError("ν must be in [0, 1)", field="nu")
    return value


def _method(method: Method | str) -> Method:
    try:
        return Method(method)
    except ValueError:
        names = ", ".join(m.value for m in Method)
        raise UnsupportedError(f"unknown method '{method}', expected one of: {names}",
                               field="method") from None


def _bounds(robot: Robot, t_min: Any, t_max: Any) -> tuple[Array, Array]:
    return tension_bounds(robot.t_min if t_min is None else t_min,
                          robot.t_max if t_max is None else t_max, robot.m)


def tension_bounds(t_min: Any, t_max: Any, m: int) -> tuple[Array, Array]:
    """(t_min, t_max) as (m,) arrays [N] from scalars or (m,).

    InvalidInputError unless every bound is finite and 0 < t_min ≤ t_max ≤ MAX_MAGNITUDE: a
    cable's lower bound must be positive to keep it taut (design §3, the bounds of the robot
    definition and of the wire). The error's field names the bound that breaks the rule,
    ``t_min`` / ``t_max`` for a scalar and ``t_min[i]`` for entry i of a per-cable bound.
    """
    lo = _bound_array(t_min, m, "t_min")
    hi = _bound_array(t_max, m, "t_max")
    for arr, raw, name in ((lo, t_min, "t_min"), (hi, t_max, "t_max")):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InvalidInputError("tension bounds must be finite",
                                    field=_bound_field(name, raw, int(bad[0])))
    for bad, name, raw, message in (
            (np.flatnonzero(lo <= 0.0), "t_min", t_min,
             "t_min must be > 0 (a cable's lower bound keeps it taut)"),
            (np.flatnonzero(lo > hi), "t_min", t_min, "need t_min ≤ t_max"),
            (np.flatnonzero(hi > MAX_MAGNITUDE), "t_max", t_max,
             f"bounds beyond {MAX_MAGNITUDE:g} N are not physical")):
        if bad.size:
            raise InvalidInputError(message, field=_bound_field(name, raw, int(bad[0])))
    return lo.astype(float), hi.astype(float)


def _bound_array(value: Any, m: int, name: str) -> Array:
    """A bound (scalar or (m,)) broadcast to (m,), or InvalidInputError on ``name``."""
    try:
        return np.broadcast_to(np.asarray(value, float), (m,))
    except (TypeError, ValueError):
        raise InvalidInputError(f"tension bounds must be scalars or ({m},)",
                                field=name) from None


def _bound_field(name: str, raw: Any, index: int) -> str:
    """``name`` for a scalar bound, ``name[index]`` for an entry of a per-cable one."""
    return name if np.ndim(raw) == 0 else f"{name}[{index}]"


MAX_MAGNITUDE = R.MAX_MAGNITUDE  # [SI] larger inputs (poses, wrenches, twists): unphysical


def _vec(value: Any, n: int, name: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"expected {n} numbers", field=name) from None
    if arr.shape != (n,) or not math.isfinite(sum(arr.tolist())):
        raise InvalidInputError(f"expected {n} finite values, got shape {arr.shape}", field=name)
    if max(map(abs, arr.tolist())) > MAX_MAGNITUDE:
        raise InvalidInputError(f"values beyond ±{MAX_MAGNITUDE:g} are not physical", field=name)
    return arr


def _rows(robot: Robot, w: Array, name: str) -> Array:
    """The wrench in W's rows (``robot.wrench_rows``; models.statics.controlled_wrench)."""
    return controlled_wrench(robot, w, name)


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
    """The wrench w to balance (6,) [N, N·m], or (3,) [N] for a point mass (module doc)."""
    if wrench is not None:
        n = 3 if robot.dof == 3 and np.shape(wrench) == (3,) else 6
        w = _vec(wrench, n, "wrench")
    elif twist is not None or acceleration is not None:
        ext = None if external_wrench is None else _vec(external_wrench, 6, "external_wrench")
        tw = None if twist is None else _vec(twist, 6, "twist")
        ac = None if acceleration is None else _vec(acceleration, 6, "acceleration")
        if robot.dof == 3 and ext is not None:
            _rows(robot, ext, "external_wrench")
        w = -np.asarray(dynamic_wrench(robot, pose, tw, ac, ext), dtype=float)
    else:
        w = ctx.gravity(pose) if robot.dof == 6 else gravity_wrench(robot, pose)
        if external_wrench is not None:
            w = w + _vec(external_wrench, 6, "external_wrench")
    if controller_force is not None:
        f = _rows(robot, _vec(controller_force, 6, "controller_force"), "controller_force")
        w = _rows(robot, w, "external_wrench") - f
    return _rows(robot, w, "external_wrench")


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
    direction: npt.ArrayLike = DEFAULT_DIRECTION,
    model: GeometricModel = "I",
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    reference: npt.ArrayLike | None = None,
    context: DistributionContext | None = None,
    barrier_weights: npt.ArrayLike | None = None,
    stiffness_gain: float = 0.0,
    penalty: float = DEFAULT_PENALTY,
    wrench_error_threshold: float = 0.0,
) -> Distribution:
    """Cable tensions t (m,) [N] with W t = −w and t_min ≤ t ≤ t_max at one pose (6,).

    Args:
        robot, pose: the robot and its pose [x, y, z, φx, φy, φz] [m, rad] (a point-mass
            robot, dof 3, ignores the angles).
        wrench: the total wrench to balance (6,) [N, N·m] ((3,) allowed for a point mass);
            else built from gravity, ``external_wrench``, the dynamic term (``twist``,
            ``acceleration``) and ``controller_force`` (module doc).
        method: a :class:`Method` or its name.
        nu: ν ∈ [0, 1) for ``intermediate``.
        direction: δw_e (6,) for SOTDA [N, N·m], finite and non-zero; the displacement is
            measured along its unit vector d (default: 1 N along y_b, the ROWC water jet).
        model: geometric model "I" (point exit points) or "II" (swivel pulleys).
        t_min, t_max: override the robot's bounds (scalars or (m,)) [N].
        reference: t_ref (m,) for ``qp_reference`` (default: previous tensions, else median).
        context: a :class:`DistributionContext` for this robot (QP set-up, previous
            tensions, rate limit); a fresh one is made if None.
        barrier_weights: ``analytic_centre_weighted`` / ``smooth_slack``: per-cable barrier
            weights (m,) (both barriers) or (2, m) (lower, upper) [-], in [1e-3, 1e3].
        stiffness_gain: γ ≥ 0: lower-barrier weights × (1 + γ k_i / mean k), k_i = E S / l
            the cable stiffness (:mod:`solvers.tension.literature`).
        penalty: ρ (0, 1e16] of ``smooth_slack`` (dimensionless: ρ ‖W t + w‖² / f²).
        wrench_error_threshold: ``smooth_slack``: ‖W t + w‖∞ [N, N·m] up to which a
            ``wrench_error`` answer continues (action "none"); above it "emergency_stop".
    Returns:
        :class:`Distribution`; every physical or numerical failure is a status with
        ``action == "emergency_stop"`` (module doc).
    Raises:
        InvalidInputError: a malformed input (shape, NaN, range, direction).
        UnsupportedError: a method that does not apply to this robot (named reason).
    """
    if context is not None and twist is None and acceleration is None and t_min is None \
            and t_max is None:  # the control cycle: one kernel call (solvers.tension.hot_path)
        lean = distribute_lean(robot, pose, wrench, external_wrench, controller_force, method,
                               nu, direction, model, context)
        if lean is not None:
            return lean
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
    X = on_plane(robot, _vec(pose, 6, "pose"))
    if t_min is None and t_max is None:
        lo, hi = ctx.t_min, ctx.t_max
    else:
        lo, hi = _bounds(robot, t_min, t_max)
    nu = check_nu(meth, nu)
    if meth in POLYGON_METHODS and robot.redundancy != 2:  # polytope methods (r = 1, 3, 4)
        check_redundancy(robot.redundancy, meth.value)
    point_model = model == "I" or not robot.has_pulleys
    w: Array | None = None  # built once: for the kernel request, reused if the kernel declines
    if meth in FAST_METHODS and ctx.use_kernel and robot.dof == 6:
        grav = wrench is None and twist is None and acceleration is None
        if grav:  # w = external − controller + gravity, in the kernel (as ctx.gravity)
            request = kernel_request(
                X, None if external_wrench is None else _vec(external_wrench, 6,
                                                             "external_wrench"),
                None if controller_force is None else _vec(controller_force, 6,
                                                           "controller_force"))
        else:
            w = build_wrench(robot, X, ctx, wrench=wrench, twist=twist,
                             external_wrench=external_wrench, acceleration=acceleration,
                             controller_force=controller_force)
            request = kernel_request(X, w)
        fast = polygon_fast(robot, ctx, meth, request, lo, hi, nu, direction, point_model,
                            grav)
        if fast is not None:
            return fast
    if w is None:
        w = build_wrench(robot, X, ctx, wrench=wrench, external_wrench=external_wrench,
                         twist=twist, acceleration=acceleration,
                         controller_force=controller_force)
    probe_d = probe_in_rows(direction, robot.wrench_rows) if meth in SO_METHODS else None
    W, l = ctx.wrench_and_lengths(X, "I" if point_model else "II")
    W = robot.rows_of(W, axis=-2)
    problem = geometry_problem(robot, X, W, l)
    if problem:
        return finish(robot, ctx, meth, W, w, lo.copy(), lo, hi, status=Status.SINGULAR,
                      details={"rank": None}, message=problem)
    try:
        if meth in POLYGON_METHODS:
            return _polygon_method(robot, X, ctx, meth, W, w, lo, hi, nu, probe_d, model,
                                   point_model, l)
        rank = _rank(W)
        if rank < W.shape[0]:
            return _singular(robot, ctx, meth, W, w, lo, hi, rank)
        if meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED):
            return _closed_method(robot, ctx, meth, W, w, lo, hi)
        if meth is Method.LP_FEASIBILITY:
            return _lp_method(robot, ctx, W, w, lo, hi)
        if meth in LITERATURE_METHODS:
            k = None
            if stiffness_gain:
                k = ctx.cable_stiffness(l) if point_model else np.asarray(
                    cable_stiffness(robot, X, model), dtype=float)
            return distribute_literature(
                robot, ctx, meth, W, w, lo, hi, weights=barrier_weights,
                stiffness_gain=stiffness_gain, cable_stiffness=k, penalty=penalty,
                wrench_error_threshold=wrench_error_threshold)
        return _qp_method(robot, ctx, meth, W, w, lo, hi, reference, point_model, l, X, model)
    except NonFiniteError as err:  # a guard fired: the pose is numerically singular
        return finish(robot, ctx, meth, W, w, lo.copy(), lo, hi, status=Status.SINGULAR,
                      message=f"singular pose: {err}")
    except np.linalg.LinAlgError as err:
        return finish(robot, ctx, meth, W, w, lo.copy(), lo, hi, status=Status.SOLVER_ERROR,
                      message=f"linear algebra failed: {err}")


def geometry_problem(robot: Robot, X: Array, W: Array, lengths: Array) -> str:
    """Why W is unusable at pose X (a cable of ~zero length, non-finite W), or ""."""
    tol = short_cable_tolerance(robot.exit_extent, max(abs(X[0]), abs(X[1]), abs(X[2])))
    if not lengths.min() > tol:  # also for NaN
        short = [i + 1 for i, v in enumerate(lengths.tolist()) if not v > tol]
        return (f"singular pose: cable(s) {short} shorter than {tol:.3g} m (an anchor on its "
                "exit point): their direction is undefined")
    if not is_finite(W):
        return "singular pose: the wrench matrix is not finite (an anchor on a pulley)"
    return ""


def _rank(W: Array) -> int:
    """Numerical rank of W (n, m) (relative singular-value threshold RANK_TOL)."""
    s = singular_values(W)
    return int(np.sum(s > RANK_TOL * s[0])) if s.size and s[0] > 0 else 0


def _singular(robot: Robot, ctx: DistributionContext, meth: Method, W: Array, w: Array,
              lo: Array, hi: Array, rank: int) -> Distribution:
    """SINGULAR: W has rank < n at this pose (the least-squares tensions for reference)."""
    t = cf.pseudo_inverse(W, w)
    return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.SINGULAR,
                  details={"rank": rank},
                  message=f"wrench matrix rank {rank} < {W.shape[0]}: singular pose")


# --------------------------------------------------------------------------------------------
def fast_polygon(W: Array, w: Array, lo: Array, hi: Array) -> tuple[Polygon | None, int]:
    """Polygon from an SVD parametrisation; (None, rank) if rank(W) < m − 2."""
    U, s, Vt = svd(W)
    m = W.shape[1]
    rank = int(np.sum(s > RANK_TOL * s[0])) if s[0] > 0 else 0
    if rank != m - 2:
        return None, rank
    t_p = -(Vt[:rank].T @ ((U[:, :rank].T @ w) / s[:rank]))
    N = Vt[rank:].T
    return polygon_from_parametrisation(t_p, N, lo, hi), rank


def _polygon_method(
    robot: Robot, X: Array, ctx: DistributionContext, meth: Method, W: Array, w: Array,
    lo: Array, hi: Array, nu: float, probe_d: tuple[Array, Array] | None, model: GeometricModel,
    point_model: bool, l: Array,
) -> Distribution:
    """Polygon methods on the reference path; probe_d = (δw, d) for the SOTDA methods.
    Redundancy ≠ 2: the feasible polytope (:mod:`solvers.tension.polytope_method`)."""
    if robot.redundancy != 2:
        t_p, N, rank = particular_and_basis(W, w)
        if rank < W.shape[0]:
            return _singular(robot, ctx, meth, W, w, lo, hi, rank)
        return robot_polytope_method(robot, X, ctx, meth, W, w, lo, hi, nu, probe_d, model,
                                     t_p, N)
    poly: Polygon | None = None
    fp = ctx.free_pair()
    if fp is not None:
        par = partition_parametrisation(W, w, fp[0], fp[1])
        if par is not None:
            poly = polygon_from_partition(par[0], par[1], lo, hi, fp[0])
    if poly is None:
        poly, rank = fast_polygon(W, w, lo, hi)
    if poly is None:
        return _singular(robot, ctx, meth, W, w, lo, hi, rank)
    stiff: AffineStiffness | None = None
    if meth is not Method.BARYCENTER and not poly.is_empty:
        probe, d = probe_d if probe_d is not None else unit_direction(DEFAULT_DIRECTION)
        if robot.dof != 6:  # point mass: the 3 × 3 translational block (stiffness_affine)
            gen = affine_stiffness_general(robot, X, poly.particular, poly.null_basis, probe, d,
                                           model)
            stiff = AffineStiffness(gen.K0, gen.Ks[0], gen.Ks[1], probe, d)
        elif point_model:
            k = ctx.cable_stiffness(l)
            R, b = ctx.anchors(X)
            stiff = affine_stiffness_rotated(ctx.platform_blocks, R, W, W[:3].T, b, l, k,
                                             poly.particular, poly.null_basis, probe, d)
            if ctx.com_offset:  # K_g (models.stiffness, gravity=True)
                stiff = AffineStiffness(stiff.K0 + gravity_stiffness(robot, X), stiff.K1,
                                        stiff.K2, probe, d)
        else:
            stiff = affine_stiffness(robot, X, poly.particular, poly.null_basis, probe, d, model)
    return on_feasible_set(robot, ctx, meth, W, w, lo, hi, nu, poly, stiff,
                           so_form(meth, ctx.so_form), ctx.grid_resolution)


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


def _closed_method(
    robot: Robot | None, ctx: DistributionContext | None, meth: Method, W: Array, w: Array,
    lo: Array, hi: Array,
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
        margin = feasible_set_margin(W, w, lo, hi)
        details["lp_margin"] = _margin_or_none(margin)
        d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, lp_margin=margin)
        msg = "no tensions within the bounds balance this wrench" \
            if d.status is Status.INFEASIBLE else f"{meth.value} leaves the bounds although " \
            "a feasible distribution exists: use a polygon or QP method"
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=d.status, details=details,
                      message=msg)
    return d


def _lp_method(
    robot: Robot | None, ctx: DistributionContext | None, W: Array, w: Array, lo: Array, hi: Array
) -> Distribution:
    res = lp_margin(W, w, lo, hi)
    details: dict[str, Any] = {"lp_margin": _margin_or_none(res.margin),
                               "lp_status": res.status}
    meth = Method.LP_FEASIBILITY
    if math.isnan(res.margin):
        return finish(robot, ctx, meth, W, w, cf.pseudo_inverse(W, w), lo, hi,
                      status=Status.SOLVER_ERROR, details=details, message="LP solver failed")
    t = res.tensions if is_finite(res.tensions) else cf.pseudo_inverse(W, w)
    d = finish(robot, ctx, meth, W, w, t, lo, hi, details=details, lp_margin=res.margin)
    if d.status is Status.INFEASIBLE:
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=d.status, details=details,
                      message="LP: no tensions within the bounds")
    return d


def _qp_method(
    robot: Robot, ctx: DistributionContext, meth: Method, W: Array, w: Array, lo: Array,
    hi: Array, reference: Any, point_model: bool, l: Array, X: Array, model: GeometricModel,
) -> Distribution:
    m = W.shape[1]
    h = np.ones(m)
    r = np.zeros(m)
    details: dict[str, Any] = {}
    k: Array | None = None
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
            k = np.asarray(cable_stiffness(robot, X, model), dtype=float)
        h = float(np.mean(k)) / k  # elastic energy Σ t²/(2k), normalised
    qp = ctx.qp(m, W.shape[0])
    assert isinstance(qp, TensionQP)
    d = qp_distribution(robot, ctx, meth, W, w, lo, hi, h, r, qp, details)
    return _with_stability(robot, ctx, meth, d, X, model) if d.feasible else d


def qp_distribution(
    robot: Robot | None, ctx: DistributionContext | None, meth: Method, W: Array, w: Array,
    lo: Array, hi: Array, h: Array, r: Array, qp: TensionQP, details: dict[str, Any],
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
    t = cf.pseudo_inverse(W, w)
    if margin < -band:
        return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.INFEASIBLE,
                      details=details, message="no tensions within the bounds balance this "
                      "wrench")
    # feasible but the QP did not deliver: fall back to the reference solver
    t2, st = qp_reference(W, w, lo, hi, h, r)
    details["fallback"] = f"clarabel: {st}"
    if t2 is not None:
        tp = polish(W, w, lo, hi, h, r, t2)
        d = finish(robot, ctx, meth, W, w, tp if tp is not None else t2, lo, hi,
                   details=details, lp_margin=margin)
        if d.feasible:
            return d
    return finish(robot, ctx, meth, W, w, t, lo, hi, status=Status.SOLVER_ERROR,
                  details=details, message="QP did not converge on a feasible problem")


def _with_stability(robot: Robot, ctx: DistributionContext, meth: Method, d: Distribution,
                    X: Array, model: GeometricModel) -> Distribution:
    """qp_stiffness: report the elastic stability at the result (UNSTABLE if not stable)."""
    if meth is not Method.QP_STIFFNESS:
        return d
    S = stiffness_matrix(robot, X, d.tensions, model)
    eig = stability_eigenvalue(S.K, robot.wrench_rows)
    d.details["stable"] = bool(eig > 0.0)
    d.details["stability_eigenvalue"] = eig
    if eig > 0.0:
        return d
    if ctx.previous is d.tensions:  # finish kept it: an unstable choice is not a reference
        ctx.previous = None
    return Distribution(d.tensions, d.motor_torques, Status.UNSTABLE, "emergency_stop",
                        d.residual, d.scaled_residual, d.margin_min, d.margin_max, d.wrench,
                        d.method, d.details, "the minimum-energy tensions leave the platform "
                        "elastically unstable (symmetric part of K not positive definite)")


# --------------------------------------------------------------------------------------------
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
        return np.array([s in (Status.FEASIBLE, Status.DEGENERATE) for s in self.status],
                        dtype=bool)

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

    Vectorised W, wrench and SVD over the poses, then the per-pose polygon selection, for
    barycenter, pseudo_inverse, closed_form (any model) and sotda_corners / intermediate
    (model I or robots without pulleys). Every other method / model combination (and every
    point-mass robot) is served by a loop over :func:`distribute` with one
    :class:`DistributionContext` (same results). Statuses follow the same verdict rule
    (:mod:`solvers.tension.verdict`); poses with a cable of ~zero length or a rank-deficient
    W are SINGULAR (never an SVD of a non-finite W); vectorised closed-form answers out of
    bounds are redone by :func:`distribute` (which asks the LP whether any t is feasible).

    barycenter, sotda_corners and intermediate with model I (or no pulleys) run in the
    compiled kernel (``use_kernel``, default) in one call over all poses; ``parallel=True``
    spreads the poses over threads (numba prange; each pose is independent, so the results
    are the same). Poses where the kernel's 6×6 partition is ill-conditioned are redone by
    :func:`distribute` (reference path).
    """
    meth = _method(method)
    if model not in ("I", "II"):
        raise InvalidInputError(f"unknown geometric model '{model}', expected 'I' or 'II'",
                                field="model")
    per_pose = meth in POLYGON_METHODS and robot.redundancy != 2  # polytope: distribute
    if per_pose:
        check_redundancy(robot.redundancy, meth.value)
    nu = check_nu(meth, nu)
    if meth in SO_METHODS:
        probe_in_rows(direction, robot.wrench_rows)
    X = on_plane(robot, as_poses(np.asarray(poses, dtype=float).reshape(-1, 6), "poses"),
                 "poses", per_entry=True)
    if X.size and float(np.abs(X).max()) > MAX_MAGNITUDE:
        raise InvalidInputError(f"values beyond ±{MAX_MAGNITUDE:g} are not physical",
                                field="poses")
    lo, hi = _bounds(robot, t_min, t_max)
    n_pose, m = X.shape[0], robot.m
    ws_in: Array | None = None
    if wrenches is not None:
        try:
            ws_in = np.broadcast_to(np.asarray(wrenches, dtype=float),
                                    (n_pose, wrench_width(robot, wrenches)))
        except (TypeError, ValueError):
            raise InvalidInputError("expected (6,) or (N, 6)", field="wrenches") from None
        if not is_finite(ws_in) or (ws_in.size and np.abs(ws_in).max() > MAX_MAGNITUDE):
            raise InvalidInputError("must be finite and physical", field="wrenches")
    ext = None if external_wrench is None else _vec(external_wrench, 6, "external_wrench")
    vectorised = robot.dof == 6 and not per_pose and (
        meth in (Method.BARYCENTER, Method.PSEUDO_INVERSE, Method.CLOSED_FORM) or (
            meth in (Method.SOTDA_CORNERS, Method.INTERMEDIATE)
            and (model == "I" or not robot.has_pulleys)))
    if not vectorised:
        ctx = DistributionContext(robot)
        ds = [distribute(robot, X[i], wrench=None if ws_in is None else ws_in[i],
                         external_wrench=ext, method=meth, nu=nu, direction=direction,
                         model=model, t_min=lo, t_max=hi, context=ctx)
              for i in range(n_pose)]
        st = np.empty(len(ds), dtype=object)
        st[:] = [d.status for d in ds]
        return BatchDistribution(
            np.array([d.tensions for d in ds]).reshape(-1, m), st,
            np.array([d.residual for d in ds]), np.array([d.margin for d in ds]), meth)
    if ws_in is not None:
        ws = ws_in
    else:
        ws = gravity_wrench(robot, X)
        if ext is not None:
            ws = ws + ext
    if use_kernel and meth in FAST_METHODS and (model == "I" or not robot.has_pulleys):
        kb = _kernel_batch(robot, X, ws, meth, lo, hi, nu, direction, parallel)
        if kb is not None:
            return kb
    geom = cable_geometry(robot, X, model)
    Ws = wrench_from_geometry(geom)
    tol = np.array([short_cable_tolerance(robot.exit_extent, float(v))
                    for v in np.abs(X[:, :3]).max(axis=1).tolist()])
    bad = ~np.all(geom.lengths > tol[:, None], axis=1) | ~np.all(np.isfinite(Ws), axis=(1, 2))
    Ws = np.where(bad[:, None, None], 0.0, Ws)  # never an SVD of a non-finite W
    T = np.full((n_pose, m), np.nan)
    status = np.empty(n_pose, dtype=object)
    closed = meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM)
    if closed:
        s_all = singular_values(Ws)
    else:
        U, s_all, Vt = svd(Ws)
    rank = np.sum(s_all > RANK_TOL * np.maximum(s_all[:, :1], 1e-300), axis=1)
    rank[bad] = 0
    degenerate = np.zeros(n_pose, dtype=bool)
    known = np.zeros(n_pose, dtype=bool)  # status already decided (polygon empty, unstable)
    if closed:
        P = pinv(Ws)
        if meth is Method.PSEUDO_INVERSE:
            T = -np.einsum("nij,nj->ni", P, ws)
        else:
            tm = 0.5 * (lo + hi)
            T = tm - np.einsum("nij,nj->ni", P, np.einsum("nij,j->ni", Ws, tm) + ws)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            coef = np.einsum("nji,nj->ni", U[:, :, :6], ws) / s_all[:, :6]
        TP = -np.einsum("nji,nj->ni", Vt[:, :6, :], coef)
        probe, d = unit_direction(direction if meth in SO_METHODS else DEFAULT_DIRECTION)
        need_k = meth is not Method.BARYCENTER
        for i in range(n_pose):
            if rank[i] != m - 2:
                continue
            N = Vt[i, 6:].T
            poly = polygon_from_parametrisation(TP[i], N, lo, hi)
            if poly.is_empty:
                status[i] = Status.INFEASIBLE
                known[i] = True
                T[i] = TP[i]
                continue
            lam = poly.barycenter
            if need_k:
                k = robot.stiffness_coefficients / (geom.lengths[i] + robot.dead_lengths)
                stf = affine_stiffness_point(geom.unit_vectors[i], geom.anchors[i],
                                            geom.free_lengths[i], k, TP[i], N, probe, d)
                if np.any(np.asarray(robot.platform.com) != 0.0):
                    stf = AffineStiffness(stf.K0 + gravity_stiffness(robot, X[i]), stf.K1,
                                          stf.K2, probe, d)
                so = sotda.corners(poly, stf)
                lam = so.lam if meth is Method.SOTDA_CORNERS else \
                    sotda.intermediate(lam, so.lam, nu)
                eig = so.stability if meth is Method.SOTDA_CORNERS else \
                    float(stf.stability(lam))
                if not (so.stable and eig > 0.0):
                    status[i] = Status.UNSTABLE
                    known[i] = True
            T[i] = poly.tensions_at(lam)
            degenerate[i] = poly.kind != "polygon"
    T = np.where(np.isfinite(T), T, lo)  # singular poses: t_min (never applied)
    res = np.abs(np.einsum("nij,nj->ni", Ws, T) + ws).max(axis=1)
    scale = 1.0 + np.abs(ws).max(axis=1) + np.abs(Ws).sum(axis=2).max(axis=1) * \
        np.abs(T).max(axis=1)
    mmin, mmax = (T - lo).min(axis=1), (hi - T).min(axis=1)
    codes = verdict_codes(res, scale, mmin, mmax, float(np.max(hi)),
                          degenerate | has_fixed_cable(lo, hi))
    verdicts = np.empty(len(VERDICTS), dtype=object)
    verdicts[:] = list(VERDICTS)
    status = np.where(known, status, verdicts[codes])
    status[rank < robot.dof] = Status.SINGULAR
    status[(rank >= robot.dof) & (rank != m - 2) & (meth not in (
        Method.PSEUDO_INVERSE, Method.CLOSED_FORM))] = Status.SINGULAR
    applicable = np.array([s is Status.FEASIBLE or s is Status.DEGENERATE for s in status],
                          dtype=bool)
    if applicable.any():  # within tol of the bounds: clamped, as finish does (verdict doc)
        T = np.where(applicable[:, None], clamp_applicable(T, lo, hi), T)
        res = np.abs(np.einsum("nij,nj->ni", Ws, T) + ws).max(axis=1)
        mmin, mmax = (T - lo).min(axis=1), (hi - T).min(axis=1)
    redo = np.flatnonzero(status == Status.OUT_OF_BOUNDS) if meth is Method.CLOSED_FORM \
        else np.zeros(0, dtype=np.int64)
    margin = np.minimum(mmin, mmax)
    if redo.size:  # the LP decides infeasible vs out of bounds, as in distribute
        ctx = DistributionContext(robot)
        for i in redo.tolist():
            dd = distribute(robot, X[i], wrench=ws[i], method=meth, t_min=lo, t_max=hi,
                            model=model, context=ctx)
            T[i], status[i], res[i], margin[i] = dd.tensions, dd.status, dd.residual, dd.margin
    return BatchDistribution(T, status, res, margin, meth)


def _kernel_batch(
    robot: Robot, X: Array, ws: Array, meth: Method, lo: Array, hi: Array, nu: float,
    direction: Any, parallel: bool,
) -> BatchDistribution | None:
    out = batch(robot, X, ws, meth, lo, hi, nu,
                direction if meth in SO_METHODS else DEFAULT_DIRECTION, parallel)
    if out is None:
        return None
    T, headers = out  # per pose: the output record's header (kernel_records.O_* slots)
    codes = headers[:, R.O_CODE].astype(np.int64)
    verdicts = headers[:, R.O_VERDICT].astype(np.int64)
    res = headers[:, R.O_RESIDUAL]
    margin = np.minimum(headers[:, R.O_MARGIN_MIN], headers[:, R.O_MARGIN_MAX])
    # kernel codes -> statuses; OK poses carry the verdict code (verdict.VERDICTS)
    table = np.empty(len(VERDICTS) + 4, dtype=object)
    table[:] = [*VERDICTS, Status.INFEASIBLE, None, Status.SINGULAR, Status.UNSTABLE]
    n_v = len(VERDICTS)
    sel = np.where(codes == K.OK, verdicts, n_v + np.where(
        codes == K.EMPTY, 0, np.where(codes == K.FALLBACK, 1, np.where(
            codes == K.SINGULAR, 2, 3))))
    status = table[sel]
    res = np.where(codes == K.SINGULAR, np.abs(ws).max(axis=1), res)
    margin = np.where(codes == K.SINGULAR, np.minimum((T - lo).min(axis=1),
                                                      (hi - T).min(axis=1)), margin)
    redo = np.flatnonzero(codes == K.FALLBACK)
    if redo.size:
        ctx = DistributionContext(robot, use_kernel=False)
        for i in redo.tolist():
            dd = distribute(robot, X[i], wrench=ws[i], method=meth, nu=nu, direction=direction,
                            t_min=lo, t_max=hi, context=ctx)
            T[i], status[i], res[i], margin[i] = dd.tensions, dd.status, dd.residual, dd.margin
    return BatchDistribution(T, status, res, margin, meth)


__all__ = ["FAST_METHODS", "SO_METHODS", "BatchDistribution", "build_wrench", "distribute",
           "distribute_batch", "feasible_set_margin", "finish", "geometry_problem"]
