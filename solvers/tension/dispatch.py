"""Public entry point for one pose: :func:`distribute` checks the inputs
(:mod:`solvers.tension.inputs`), builds the wrench (:mod:`solvers.tension.wrench`; W t = −w,
design §3) and dispatches to the compiled kernel or to the reference path of the method
(:mod:`solvers.tension.methods`). Many poses: :func:`solvers.tension.batch.distribute_batch`.

barycenter, sotda_corners and intermediate (corner form) at redundancy 2 run in a compiled
numba kernel (:mod:`solvers.tension.kernel`, same method and results as the Python reference
path, which stays available with ``DistributionContext(robot, use_kernel=False)`` and is used
automatically when the kernel's 6×6 partition is ill-conditioned); the one gate deciding it is
:func:`solvers.tension.kernel.plan.kernel_plan`. With a context and no twist, acceleration or
bounds, the call goes first to the lean entry (:func:`solvers.tension.kernel.lean.
distribute_lean`); the kernel runs once per call, whichever path finishes it. Call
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

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, on_plane
from models.robot import Robot
from models.stiffness import cable_stiffness
from solvers.tension.continuity import DistributionContext
from solvers.tension.finish import finish
from solvers.tension.inputs import (
    SO_METHODS,
    check_nu,
    parse_method,
    robot_bounds,
    vector,
)
from solvers.tension.kernel import centry, compiled
from solvers.tension.kernel.data import kernel_request
from solvers.tension.kernel.lean import KernelOutcome, lean_entry
from solvers.tension.kernel.plan import KernelPlan, kernel_plan
from solvers.tension.kernel.polygon import polygon_fast
from solvers.tension.linalg import NonFiniteError
from solvers.tension.literature import (
    DEFAULT_PENALTY,
    LITERATURE_METHODS,
    distribute_literature,
)
from solvers.tension.methods import (
    closed_method,
    geometry_problem,
    lp_method,
    polygon_method,
    qp_method,
    rank_of,
    singular_answer,
)
from solvers.tension.polytope import check_redundancy
from solvers.tension.result import POLYGON_METHODS, Distribution, Method, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION, probe_in_rows
from solvers.tension.wrench import build_wrench

Array = npt.NDArray[np.float64]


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
    outcome: KernelOutcome | None = None
    if (
        context is not None
        and twist is None
        and acceleration is None
        and t_min is None
        and t_max is None
    ):  # the control cycle: the lean entry (kernel.lean)
        lean = lean_entry(
            robot,
            pose,
            wrench,
            external_wrench,
            controller_force,
            method,
            nu,
            direction,
            model,
            context,
        )
        if isinstance(lean, Distribution):
            return lean
        outcome = lean
    return _full_path(
        robot,
        pose,
        wrench,
        external_wrench,
        twist,
        acceleration,
        controller_force,
        method,
        nu,
        direction,
        model,
        t_min,
        t_max,
        reference,
        context,
        barrier_weights,
        stiffness_gain,
        penalty,
        wrench_error_threshold,
        outcome,
    )


def _finish_outcome(
    robot: Robot,
    pose: npt.ArrayLike,
    outcome: KernelOutcome,
    *,
    wrench: npt.ArrayLike | None = None,
    external_wrench: npt.ArrayLike | None = None,
    controller_force: npt.ArrayLike | None = None,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    direction: npt.ArrayLike = DEFAULT_DIRECTION,
    model: GeometricModel = "I",
    context: DistributionContext | None = None,
) -> Distribution:
    """:func:`distribute`'s full path from the outcome of a kernel run that the C front door
    (``kernel.centry.front_door``) made for a call of these keywords (the others at their
    defaults)."""
    return _full_path(
        robot,
        pose,
        wrench,
        external_wrench,
        None,
        None,
        controller_force,
        method,
        nu,
        direction,
        model,
        context=context,
        outcome=outcome,
    )


if not TYPE_CHECKING:  # the C front door where it is built: the same answers, less CPython
    distribute = centry.front_door(distribute, _finish_outcome, Distribution)


def distribute_outcome(
    robot: Robot,
    pose: npt.ArrayLike,
    external_wrench: npt.ArrayLike | None,
    controller_force: npt.ArrayLike | None,
    plan: KernelPlan,
    nu: float,
    direction: npt.ArrayLike,
    model: GeometricModel,
    context: DistributionContext,
    outcome: KernelOutcome,
) -> Distribution:
    """``distribute(robot, pose, external_wrench=..., controller_force=..., method=plan.method,
    ...)`` finished from a kernel run's ``outcome`` (the kernel does not run again): the
    stream's solver on a FALLBACK."""
    return _full_path(
        robot,
        pose,
        None,
        external_wrench,
        None,
        None,
        controller_force,
        plan.method,
        nu,
        direction,
        model,
        None,
        None,
        None,
        context,
        None,
        0.0,
        DEFAULT_PENALTY,
        0.0,
        outcome,
    )


def _full_path(
    robot: Robot,
    pose: npt.ArrayLike,
    wrench: npt.ArrayLike | None,
    external_wrench: npt.ArrayLike | None,
    twist: npt.ArrayLike | None,
    acceleration: npt.ArrayLike | None,
    controller_force: npt.ArrayLike | None,
    method: Method | str,
    nu: float,
    direction: npt.ArrayLike,
    model: GeometricModel,
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    reference: npt.ArrayLike | None = None,
    context: DistributionContext | None = None,
    barrier_weights: npt.ArrayLike | None = None,
    stiffness_gain: float = 0.0,
    penalty: float = DEFAULT_PENALTY,
    wrench_error_threshold: float = 0.0,
    outcome: KernelOutcome | None = None,
) -> Distribution:
    """:func:`distribute` after its lean entry: every input checked, the kernel run unless
    ``outcome`` holds the lean entry's run (then a FALLBACK goes to the reference path)."""
    meth = parse_method(method)
    argcheck.geometric_model(model)
    if context is None:
        ctx = DistributionContext(robot)
    else:
        if context.robot is not robot:
            raise InvalidInputError("context was built for another robot", field="context")
        ctx = context
    X = on_plane(robot, vector(pose, 6, "pose"))
    if t_min is None and t_max is None:
        lo, hi = ctx.t_min, ctx.t_max
    else:
        lo, hi = robot_bounds(robot, t_min, t_max)
    nu = check_nu(meth, nu)
    if meth in POLYGON_METHODS and robot.redundancy != 2:  # polytope methods (r = 1, 3, 4)
        check_redundancy(robot.redundancy, meth.value)
    point_model = model == "I" or not robot.has_pulleys
    w: Array | None = None  # built once: for the kernel request, reused if the kernel declines
    plan = kernel_plan(robot, meth, ctx, model)
    # a FALLBACK of the lean entry's kernel run: the reference path decides, no second run
    if plan is not None and (outcome is None or outcome.code != _FALLBACK):
        grav = wrench is None and twist is None and acceleration is None
        if grav:  # w = external − controller + gravity, in the kernel (as ctx.gravity)
            request = kernel_request(
                X,
                None if external_wrench is None else vector(external_wrench, 6, "external_wrench"),
                None
                if controller_force is None
                else vector(controller_force, 6, "controller_force"),
            )
        else:
            w = build_wrench(
                robot,
                X,
                ctx,
                wrench=wrench,
                twist=twist,
                external_wrench=external_wrench,
                acceleration=acceleration,
                controller_force=controller_force,
            )
            request = kernel_request(X, w)
        fast = polygon_fast(robot, ctx, plan, request, lo, hi, nu, direction, grav)
        if fast is not None:
            return fast
    if w is None:
        w = build_wrench(
            robot,
            X,
            ctx,
            wrench=wrench,
            external_wrench=external_wrench,
            twist=twist,
            acceleration=acceleration,
            controller_force=controller_force,
        )
    probe_d = probe_in_rows(direction, robot.wrench_rows) if meth in SO_METHODS else None
    W, l = ctx.wrench_and_lengths(X, "I" if point_model else "II")
    W = robot.rows_of(W, axis=-2)
    problem = geometry_problem(robot, X, W, l)
    if problem:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SINGULAR,
            details={"rank": None},
            message=problem,
        )
    try:
        if meth in POLYGON_METHODS:
            return polygon_method(
                robot, X, ctx, meth, W, w, lo, hi, nu, probe_d, model, point_model, l
            )
        rank = rank_of(W)
        if rank < W.shape[0]:
            return singular_answer(robot, ctx, meth, W, w, lo, hi, rank)
        if meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED):
            return closed_method(robot, ctx, meth, W, w, lo, hi)
        if meth is Method.LP_FEASIBILITY:
            return lp_method(robot, ctx, W, w, lo, hi)
        if meth in LITERATURE_METHODS:
            k = None
            if stiffness_gain:
                k = (
                    ctx.cable_stiffness(l)
                    if point_model
                    else np.asarray(cable_stiffness(robot, X, model), dtype=float)
                )
            return distribute_literature(
                robot,
                ctx,
                meth,
                W,
                w,
                lo,
                hi,
                weights=barrier_weights,
                stiffness_gain=stiffness_gain,
                cable_stiffness=k,
                penalty=penalty,
                wrench_error_threshold=wrench_error_threshold,
            )
        return qp_method(robot, ctx, meth, W, w, lo, hi, reference, point_model, l, X, model)
    except NonFiniteError as err:  # a guard fired: the pose is numerically singular
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SINGULAR,
            message=f"singular pose: {err}",
        )
    except np.linalg.LinAlgError as err:
        return finish(
            robot,
            ctx,
            meth,
            W,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SOLVER_ERROR,
            message=f"linear algebra failed: {err}",
        )


_FALLBACK = compiled.FALLBACK


__all__ = ["distribute", "distribute_outcome"]
