"""Tension distribution with sagging cables: the catenary model (models.catenary).

A sagging cable pulls the platform along its tangent at the anchor, not along the chord, and
that tangent depends on the cable's own tension: with τ (m,) the anchor tensions [N], the
statics is

    W(τ) τ + w = 0,   t_min ≤ τ_B,i and τ_A,i ≤ t_max,

W(τ) (dof, m) built from the tangents u_i(τ_i) (:attr:`CableCatenaries.wrench_matrix`), and
the tension bounds holding at both ends of every cable (the exit end carries the weight of
the cable, τ_A − τ_B ≈ w Δz). A distribution method D chooses τ = D(W, w, bounds) for a
fixed W; with sag the answer is the fixed point

    τ = Φ(τ) = D(W(τ), w, [t_min + max(0, τ_B − τ_A), t_max − max(0, τ_A − τ_B)]),

which :func:`distribute_sag` finds from the straight cables' answer by quasi-Newton steps
from the catenaries' own Jacobian (``_initial_jacobian``), fixed-point passes, and a Newton
step on G(τ) = Φ(τ) − τ whenever a pass contracts by less than
:data:`NEWTON_BELOW` (its Jacobian by forward differences, m more evaluations of Φ, then
kept and corrected by Broyden's rank-one update at each further step while ‖G‖ decreases),
and damped passes when nothing decreases ‖G‖. At most ``max_iterations`` passes and
:data:`EVALUATIONS_PER_CABLE` × (m + 2) evaluations of Φ: a request never hangs; no
convergence is the status ``solver_error``, never an exception. A tension too small for a
cable to hold its own weight over its span has no catenary: the lower bound of each
cable's anchor tension is raised to :data:`HANG_MARGIN` × that minimum
(``details["catenary"]["minimum_tensions"]``, null when every t_min is far above the
cables' weight, w (x + |h|)); when it exceeds t_max the answer is ``infeasible``.

Methods: every method but sotda_grid (:data:`REFUSED`). The SOTDA family and the
ν-intermediate solution choose by the platform stiffness along a probe with the catenaries'
K (``models.catenary_stiffness``: at the unstrained lengths each candidate's tensions fix),
:func:`_so_choice`: on the feasible set of W(τ) the form's candidates (corners; the exact
form's vertices, edge and interior stationary points) are found with K linearised in the
tensions about τ (affine, as the straight K_p + K_a(t), so the forms of
``solvers.tension.sotda`` apply), and the choice among them is made with the exact K at each
(a cable's sag compliance grows as 1/H³: a linearisation about one corner misjudges the
others). The choice is re-made at every evaluation of Φ (the polygon moves with τ; a choice
on another method's converged polygon would not balance the platform with its own
catenaries). Where the fixed point does not settle, the tangent formulation is not tried for
these methods: its set is the equilibrium set linearised at τ, and a stiffness-oriented
choice compares candidates far from τ, where it is extrapolated (on camera4 it settled on a
corner 1000× softer than an equilibrium with two cables near t_max): the answer is
``solver_error`` with the reason (:data:`SO_UNSETTLED`). K is taken with each cable's
rigidity E S − τ_i, the straight methods' convention (their K_p = W diag(E S / l_total) Wᵀ
leaves out the strain stiffening τ / l), so that the choice tends to theirs as the linear
mass → 0. qp_stiffness weighs by E S / L, the cables' axial stiffness without sag.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from models import argcheck
from models import catenary_compiled as _compiled
from models.catenary import CableCatenaries, CablePlanes, cable_planes, minimum_tension
from models.catenary_stiffness import (
    CableMotion,
    TensionLinearisation,
    cable_motion,
    stiffness_at_tensions,
    tension_linearisation,
)
from models.drives import tension_to_torque
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import (
    GeometricModel,
    as_robot_poses,
    cable_geometry,
    on_plane,
    wrench_from_geometry,
)
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.finish import finish
from solvers.tension.inputs import SO_METHODS, check_nu, parse_method, robot_bounds, vector
from solvers.tension.methods import geometry_problem
from solvers.tension.polygon import particular_and_basis, polygon_from_parametrisation
from solvers.tension.polytope import MAX_REDUNDANCY, Polytope, polytope_from_parametrisation
from solvers.tension.problem import StiffnessModel, affine_in_lambda, solve_problem
from solvers.tension.problem import _dispatch as problem_dispatch
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.selection import so_form, so_point
from solvers.tension.sotda import best_stable
from solvers.tension.sotda import intermediate as sotda_intermediate
from solvers.tension.stiffness_affine import (
    DEFAULT_DIRECTION,
    AffineStiffness,
    AffineStiffnessR,
    probe_in_rows,
)
from solvers.tension.verdict import stability_verdict, stable_eigenvalue
from solvers.tension.wrench import build_wrench

Array = npt.NDArray[np.float64]

#: iteration bound of the fixed point (passes: a plain, Newton or damped step each)
MAX_ITERATIONS = 25
#: and on the evaluations of Φ, EVALUATIONS_PER_CABLE × (m + 2): a call never hangs
EVALUATIONS_PER_CABLE = 10
#: converged when ‖Φ(τ) − τ‖∞ ≤ TOLERANCE × max(1 N, ‖τ‖∞)
TOLERANCE = 1e-10
#: anchor tensions stay above this × the smallest tension a catenary exists with (the fold
#: where the taut and the deep-hanging cable meet; models.catenary.minimum_tension)
HANG_MARGIN = 1.01
#: a pass that shrinks ‖Φ(τ) − τ‖ by less than this factor is followed by a Newton step
NEWTON_BELOW = 0.1
#: least-norm methods: a step that shrinks ‖Φ(τ) − τ‖ by less than this factor is followed by
#: the catenaries' Jacobian at the new τ, a faster one by Broyden's update of the last
JACOBIAN_ABOVE = 1e-2
#: iteration bound of the tangent formulation (one evaluation of the method each)
TANGENT_ITERATIONS = 30

#: methods whose choice is the least-norm tensions (their first Jacobian follows the null space)
MIN_NORM = frozenset({Method.QP_MIN_NORM})

#: methods refused with sag, and why
REFUSED: dict[Method, str] = {
    Method.SOTDA_GRID: "the grid's points move with the feasible polygon of W(τ), which "
    "turns with the tensions: a choice among them jumps from point to point and the sagging "
    "statics' fixed point need not exist; use sotda_exact (the minimum over the whole set) "
    "or sotda_corners"
}
#: why a stiffness-oriented choice that did not settle is not sought on the tangent of the
#: equilibrium set (module doc)
SO_UNSETTLED = (
    ": the stiffness-oriented choice moves between the corners of a feasible set that turns "
    "with the tensions, and is not sought on the equilibrium set's tangent (its far corners "
    "are extrapolated); sotda_exact, intermediate or barycenter may settle here"
)
#: most candidates of a SOTDA form whose exact catenary stiffness is evaluated (the grid's
#: points beyond it: the best by the linearised K)
SO_EXACT_CANDIDATES = 400


@dataclass(frozen=True, eq=False)
class SagDistribution:
    """A tension distribution with catenary cables at one pose.

    distribution   the :class:`Distribution` (tensions = anchor tensions τ_B (m,) [N], which
                   balance w with the tangents' W; motor torques from the exit tensions;
                   ``details["catenary"]`` the figures below for the wire)
    cables         the catenaries at the answer (None when none exists)
    iterations     fixed-point passes and Newton steps taken
    evaluations    evaluations of Φ (each: m catenaries and one distribution)
    converged      ‖Φ(τ) − τ‖∞ reached the tolerance
    step           the last ‖Φ(τ) − τ‖∞ [N]
    """

    distribution: Distribution
    cables: CableCatenaries | None
    iterations: int
    evaluations: int
    converged: bool
    step: float

    @property
    def exit_tensions(self) -> Array | None:
        """τ_A (m,) [N]: the tensions the winches hold (None without catenaries)."""
        return None if self.cables is None else self.cables.catenary.tension_exit

    @property
    def unstrained_lengths(self) -> Array | None:
        """Unstrained total lengths (m,) [m] the winches must have paid out."""
        return None if self.cables is None else self.cables.unstrained_lengths


def check_method(meth: Method) -> None:
    """UnsupportedError(field "method") for a method the sagging statics refuses (module doc)."""
    if meth in REFUSED:
        raise UnsupportedError(
            f"method '{meth.value}' does not apply to sagging cables: {REFUSED[meth]}",
            field="method",
        )


def _bounds(cc: CableCatenaries, lo: Array, hi: Array) -> tuple[Array, Array]:
    """Anchor-tension bounds that keep both ends of every cable in [lo, hi]."""
    rise = cc.catenary.tension_exit - cc.catenary.tension_anchor
    lo_e = lo + np.maximum(-rise, 0.0)
    hi_e = np.maximum(hi - np.maximum(rise, 0.0), lo_e)
    return lo_e, hi_e


def distribute_sag(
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
    model: GeometricModel | None = None,
    t_min: npt.ArrayLike | None = None,
    t_max: npt.ArrayLike | None = None,
    reference: npt.ArrayLike | None = None,
    direction: npt.ArrayLike = DEFAULT_DIRECTION,
    max_iterations: int = MAX_ITERATIONS,
    tolerance: float = TOLERANCE,
) -> SagDistribution:
    """Anchor tensions τ (m,) [N] with W(τ) τ + w = 0 for sagging cables (module doc).

    Args:
        robot: a robot with a linear mass > 0 on every cable (not planar).
        pose: (6,) [m, rad]; wrench ... controller_force: the wrench to balance, as
            :func:`solvers.tension.distribute` (the platform's dynamics only: the cables'
            own inertia is not modelled).
        method: a :class:`Method` name.
        model: "I" or "II" (default the robot's own: II with swivel pulleys).
        t_min, t_max: override the robot's bounds (scalars or (m,)) [N].
        reference: t_ref (m,) for ``qp_reference`` (default the median of the bounds).
        direction: the SOTDA probe δw (6,) [N, N·m] (SOTDA family and intermediate).
        max_iterations: bound on the passes (1 … 200); tolerance: on ‖Φ(τ) − τ‖∞ relative.
    Raises:
        InvalidInputError / UnsupportedError: malformed input, a refused method, a robot
            without linear mass.
    """
    meth = parse_method(method)
    check_method(meth)
    geo = argcheck.geometric_model(robot.own_model if model is None else model)
    if (
        isinstance(max_iterations, bool)
        or not isinstance(max_iterations, int)
        or not 1 <= max_iterations <= 200
    ):
        raise InvalidInputError("expected an integer in [1, 200]", field="max_iterations")
    if not 0 < tolerance < 1e-3:
        raise InvalidInputError("expected a number in (0, 1e-3)", field="tolerance")
    X = on_plane(robot, vector(pose, 6, "pose"))
    ctx = DistributionContext(robot, use_kernel=False)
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
    lo, hi = (
        (ctx.t_min, ctx.t_max)
        if t_min is None and t_max is None
        else robot_bounds(robot, t_min, t_max)
    )
    nu = check_nu(meth, nu)
    ref = None if reference is None else vector(reference, robot.m, "reference")
    probe = probe_in_rows(direction, robot.wrench_rows)[0] if meth in SO_METHODS else None
    EA = robot.stiffness_coefficients

    full_rank: list[bool] = []  # the straight W's rank check, reused by every evaluation
    so_pose: list[_SoPose] = []  # the pose's planes and cable motion, for the SO methods

    def solve(
        W: Array,
        lo_e: Array,
        hi_e: Array,
        L: Array,
        wr: Array | None = None,
        cc_s: CableCatenaries | None = None,
    ) -> Distribution:
        wv = w if wr is None else wr
        if probe is not None:  # the SOTDA family: the catenaries' stiffness (module doc)
            if cc_s is None:  # the straight start: the barycenter
                return solve_problem(W, wv, lo_e, hi_e, method=Method.BARYCENTER)
            if not so_pose:
                so_pose.append(_SoPose(planes, cable_motion(robot, X, planes.anchors, geo)))
            return _so_choice(robot, X, geo, meth, W, wv, lo_e, hi_e, nu, probe, cc_s, so_pose[0])
        stiff = (
            StiffnessModel(probe=np.ones(W.shape[0]), cable_stiffness=EA / L)
            if meth is Method.QP_STIFFNESS
            else None
        )
        if not full_rank:  # the first (straight) problem: every check of a raw problem
            out = solve_problem(
                W, wv, lo_e, hi_e, method=meth, nu=nu, stiffness=stiff, reference=ref
            )
            full_rank.append(out.status is not Status.SINGULAR)
            return out
        if not full_rank[0] or not np.all(np.isfinite(W)) or not np.all(np.isfinite(wv)):
            return solve_problem(
                W, wv, lo_e, hi_e, method=meth, nu=nu, stiffness=stiff, reference=ref
            )
        # the catenaries' W is the straight one turned by the chord–tangent angles: same
        # shape, finite, of full rank like it; only the method's own work is repeated
        try:
            out = problem_dispatch(meth, W, wv, lo_e, hi_e, nu, stiff, ref, "corners", 100)
        except np.linalg.LinAlgError:  # the raw problem's answer to it (a status)
            return solve_problem(
                W, wv, lo_e, hi_e, method=meth, nu=nu, stiffness=stiff, reference=ref
            )
        out.details["redundancy"] = W.shape[1] - W.shape[0]
        return out

    # start: the straight cables' answer
    geom = cable_geometry(robot, X, geo)
    W0 = robot.rows_of(wrench_from_geometry(geom), axis=-2)
    problem = geometry_problem(robot, X, W0, geom.lengths)
    if problem:
        return SagDistribution(
            finish(
                robot, None, meth, W0, w, lo.copy(), lo, hi, status=Status.SINGULAR, message=problem
            ),
            None,
            0,
            0,
            False,
            float("nan"),
        )
    L0 = geom.lengths + robot.dead_lengths
    planes = cable_planes(robot, X, geo, geom)
    # τ_min < w (x + |h|) (the whole cable's weight and more): only near it is it computed
    near = lo < HANG_MARGIN * 1.5 * planes.weight * (planes.span + np.abs(planes.height))
    hang = (
        minimum_tension(planes.span, planes.height, planes.weight)
        if np.any(near)
        else np.zeros(robot.m)
    )
    lo = np.maximum(lo, HANG_MARGIN * hang)
    if np.any(lo > hi):
        k = int(np.argmax(lo > hi))
        d0 = finish(
            robot,
            None,
            meth,
            W0,
            w,
            np.minimum(lo, hi),
            np.minimum(lo, hi),
            hi,
            status=Status.INFEASIBLE,
            details={"catenary": {"minimum_tensions": hang.tolist()}},
            message=f"cable {k + 1} cannot hang between its ends with a tension "
            f"below t_max: its own weight needs at least {hang[k]:.4g} N here",
        )
        return SagDistribution(d0, None, 0, 0, False, float("nan"))
    fast0 = barycenter_tensions(W0, w, lo, hi) if meth is Method.BARYCENTER else None
    if fast0 is not None:  # of full rank (checked there): the raw problem's checks hold
        full_rank.append(True)
        t = fast0
    else:
        t = solve(W0, lo, hi, L0).tensions
    t = np.clip(np.where(np.isfinite(t), t, 0.5 * (lo + hi)), lo, hi)

    evaluations = 0
    budget = EVALUATIONS_PER_CABLE * (robot.m + 2)  # evaluations of Φ
    last: list[CableCatenaries] = []  # the latest catenaries: Newton starts from them
    # catenaries already solved, with the tensions they were solved at (reused, not re-solved)
    solved: list[tuple[Array, CableCatenaries]] = []

    def known(tau: Array) -> CableCatenaries | None:
        for t_k, cc_k in solved:
            if np.array_equal(t_k, tau):
                return cc_k
        return None

    def phi(tau: Array) -> tuple[Distribution | Choice, CableCatenaries] | None:
        nonlocal evaluations
        evaluations += 1
        if not np.all(np.isfinite(tau)):
            return None
        t_in = np.clip(tau, lo, hi)
        cc = planes.catenaries(t_in, last[0] if last else None)
        if not cc.converged and last:  # a far start: again from the straight cable
            cc = planes.catenaries(t_in)
        if not cc.converged:
            return None
        last[:] = [cc]
        solved[:] = [(t_in, cc)]
        W = robot.rows_of(cc.wrench_matrix, axis=-2)
        lo_e, hi_e = _bounds(cc, lo, hi)
        if meth is Method.BARYCENTER and full_rank and full_rank[0]:
            fast = barycenter_tensions(W, w, lo_e, hi_e)
            if fast is not None:
                return Choice(fast), cc
        return solve(W, lo_e, hi_e, cc.unstrained_lengths, cc_s=cc), cc

    w_scale = max(1.0, float(np.abs(w).max()))

    def settled(
        g: float,
        tau: Array,
        g_before: float = float("inf"),
        nxt: Array | None = None,
        cc_t: CableCatenaries | None = None,
    ) -> bool:
        """‖Φ(τ) − τ‖∞ = g within the tolerance; or, contracting by ρ = g / g_before < 1/2,
        the a-posteriori bound ρ g / (1 − ρ) of Φ(τ)'s distance to the fixed point within it
        and Φ(τ) = ``nxt`` balancing the platform with its own catenaries (‖W t + w‖∞ ≤
        tolerance × max(1, ‖w‖∞)): the answer is then Φ(τ), one evaluation earlier."""
        tol = tolerance * max(1.0, float(np.abs(tau).max()))
        if g <= tol:
            return True
        rho = g / g_before if 0.0 < g_before < float("inf") else 1.0
        if nxt is None or not (rho < 0.5 and rho * g / (1.0 - rho) <= tol):
            return False
        t_n = np.clip(nxt, lo, hi)
        cc_n = planes.catenaries(t_n, cc_t)
        if not cc_n.converged:
            return False
        solved.append((t_n, cc_n))
        r = robot.rows_of(cc_n.wrench_matrix, axis=-2) @ cc_n.catenary.tension_anchor + w
        return float(np.abs(r).max()) <= tolerance * w_scale

    def phi_full(tau: Array, start: CableCatenaries) -> Distribution | None:
        """Φ(τ) by the method's full path (its status, figures and message)."""
        nonlocal evaluations
        evaluations += 1
        t_in = np.clip(tau, lo, hi)
        cc_k = known(t_in) or planes.catenaries(t_in, start)
        if not cc_k.converged:
            return None
        lo_e, hi_e = _bounds(cc_k, lo, hi)
        return solve(
            robot.rows_of(cc_k.wrench_matrix, axis=-2),
            lo_e,
            hi_e,
            cc_k.unstrained_lengths,
            cc_s=cc_k,
        )

    def tangent_choice(
        tau: Array, start: CableCatenaries
    ) -> tuple[Distribution | None, CableCatenaries, Array, bool, int, float]:
        """The method D on the tangent of the equilibrium set E = {τ : W(τ) τ + w = 0}:
        τ ← D(W̃(τ), W(τ) τ + w − W̃ τ) with W̃ = ∂(W(τ) τ)/∂τ (column i: the change of
        cable i's anchor force and moment with its own tension, central differences);
        (distribution, catenaries, τ, converged, evaluations, last step [N])."""
        cc_k, d_k, n_eval, step_n = start, None, 0, float("inf")
        for _ in range(min(TANGENT_ITERATIONS, max_iterations)):
            cc_k = planes.catenaries(tau, cc_k)
            h = 1e-6 * np.maximum(tau, 1.0)
            cc_p = planes.catenaries(tau + h, cc_k)
            cc_m = planes.catenaries(np.maximum(tau - h, 0.5 * tau), cc_k)
            if not (cc_k.converged and cc_p.converged and cc_m.converged):
                break
            W_k = robot.rows_of(cc_k.wrench_matrix, axis=-2)
            tm = np.maximum(tau - h, 0.5 * tau)
            Wt = (
                robot.rows_of(cc_p.wrench_matrix, axis=-2) * (tau + h)
                - robot.rows_of(cc_m.wrench_matrix, axis=-2) * tm
            ) / (tau + h - tm)
            lo_e, hi_e = _bounds(cc_k, lo, hi)
            n_eval += 1
            d_k = solve(Wt, lo_e, hi_e, cc_k.unstrained_lengths, W_k @ tau + w - Wt @ tau, cc_k)
            if not np.all(np.isfinite(d_k.tensions)):
                break
            new = _clipped(d_k, lo, hi)
            step_n = float(np.abs(new - tau).max())
            tau = new
            if settled(step_n, tau):
                return d_k, planes.catenaries(tau, cc_k), tau, True, n_eval, step_n
        return d_k, cc_k, tau, False, n_eval, step_n

    out = phi(t)
    if out is None:
        return _no_catenary(robot, meth, W0, w, t, lo, hi, 0, evaluations)
    d: Distribution | Choice = out[0]
    cc = out[1]
    G = _clipped(d, lo, hi) - t
    g_norm = float(np.abs(G).max())
    converged = settled(g_norm, t)
    it = 0
    # Jacobian of G (m, m): the catenaries' own at first (``_initial_jacobian``), Broyden updates
    # at each step (least norm far from the answer: that Jacobian again); forward differences
    # when a step does not decrease ‖G‖
    J: Array | None = (
        -np.eye(robot.m) if converged else _initial_jacobian(robot, d, cc, lo, hi, meth in MIN_NORM)
    )
    while not converged and it < max_iterations and evaluations < budget:
        it += 1
        best: tuple[float, Array, Distribution | Choice, CableCatenaries, Array] | None = None
        if J is not None:  # a quasi-Newton step
            try:
                step = np.linalg.solve(J, -G)
            except np.linalg.LinAlgError:
                step = None
            if step is not None and np.all(np.isfinite(step)):
                t_try = np.clip(t + step, lo, hi)
                nxt = phi(t_try)
                if nxt is not None:
                    G_try = _clipped(nxt[0], lo, hi) - t_try
                    n_try = float(np.abs(G_try).max())
                    if n_try < g_norm:
                        dt = t_try - t
                        converged = settled(n_try, t_try, g_norm, t_try + G_try, nxt[1])
                        # least norm, far from the answer: the catenaries' Jacobian at the new
                        # τ (Newton); else Broyden's rank-one update
                        dd = float(dt @ dt)
                        if not converged and meth in MIN_NORM and n_try > JACOBIAN_ABOVE * g_norm:
                            J = _initial_jacobian(robot, nxt[0], nxt[1], lo, hi, True)
                        elif not converged and dd > 0.0:  # dd = 0: a step clipped to nothing
                            J = J + np.outer(G_try - G - J @ dt, dt) / dd
                        g_norm, t, d, cc, G = n_try, t_try, nxt[0], nxt[1], G_try
                        continue
            J = None  # no progress: plain and damped passes, a fresh Jacobian
        # the plain pass τ + G; if it contracts too little, a Newton step from it (Jacobian by
        # forward differences, kept for the next steps); if nothing decreases ‖G‖, damped
        # passes τ + α G (α = 1/2, 1/4, 1/8)
        for alpha in (1.0, 0.5, 0.25, 0.125):
            t_try = np.clip(t + alpha * G, lo, hi)
            nxt = phi(t_try)
            if nxt is None:
                continue
            G_try = _clipped(nxt[0], lo, hi) - t_try
            n_try = float(np.abs(G_try).max())
            if best is None or n_try < best[0]:
                best = (n_try, t_try, nxt[0], nxt[1], G_try)
            if (
                alpha == 1.0
                and n_try > NEWTON_BELOW * g_norm
                and evaluations + robot.m + 1 <= budget
            ):
                newton = _newton_step(phi, t_try, G_try, lo, hi)
                if newton is not None and float(np.abs(newton[2]).max()) < best[0]:
                    t_n, (d_n, cc_n), G_n, J = newton
                    best = (float(np.abs(G_n).max()), t_n, d_n, cc_n, G_n)
            if best[0] < g_norm or evaluations >= budget:
                break
        if best is None:
            return _no_catenary(robot, meth, W0, w, t, lo, hi, it, evaluations)
        converged = settled(best[0], best[1], g_norm, best[1] + best[4], best[3])
        g_norm, t, d, cc, G = best

    formulation = "fixed_point"
    if not converged and np.all(np.isfinite(t)) and probe is None:
        # the fixed point stalled (Φ not contracting, and its finite-difference Newton steps
        # misled by a Φ that is only piecewise smooth, or by an iterative method's rounding):
        # the method's choice on the tangent of the true equilibrium set instead (module doc)
        tangent = tangent_choice(t, cc)
        evaluations += tangent[4]
        if tangent[3] and tangent[0] is not None:
            d, cc, t, _ok, n_t, g_norm = tangent[0], *tangent[1:]
            it += n_t
            converged, formulation = True, "tangent"

    if isinstance(d, Choice):  # the method's full answer at the last τ (its figures, status)
        full = phi_full(t, cc)
        if full is None:
            return _no_catenary(robot, meth, W0, w, t, lo, hi, it, evaluations)
        d = full
    # the answer: Φ's choice at the last τ, with its own catenaries
    tau = _clipped(d, lo, hi) if d.feasible else d.tensions
    t_fin = np.clip(tau, lo, hi)
    cc_final = (
        (known(t_fin) or planes.catenaries(t_fin, cc)) if np.all(np.isfinite(tau)) else None
    )  # the catenaries only: Φ's choice there is not needed
    if cc_final is None or not cc_final.converged:
        return _no_catenary(robot, meth, W0, w, tau, lo, hi, it, evaluations)
    cc = cc_final
    W = robot.rows_of(cc.wrench_matrix, axis=-2)
    lo_e, hi_e = _bounds(cc, lo, hi)
    figures = _figures(cc, it, evaluations, converged, g_norm) | {
        "minimum_tensions": hang.tolist() if np.any(near) else None,
        "formulation": formulation,
    }
    details = dict(d.details) | {"catenary": figures}
    if not converged:
        out_d = finish(
            robot,
            None,
            meth,
            W,
            w,
            tau,
            lo_e,
            hi_e,
            status=Status.SOLVER_ERROR,
            details=details,
            message=f"the sagging cables' tensions did not settle "
            f"in {it} iterations, {evaluations} evaluations (last change "
            f"{g_norm:.3g} N)" + (SO_UNSETTLED if probe is not None else ""),
        )
    elif d.status in (Status.FEASIBLE, Status.DEGENERATE, Status.OUT_OF_BOUNDS):
        out_d = finish(
            robot,
            None,
            meth,
            W,
            w,
            tau,
            lo_e,
            hi_e,
            details=details,
            degenerate=d.status is Status.DEGENERATE,
        )
    else:
        out_d = finish(
            robot,
            None,
            meth,
            W,
            w,
            tau,
            lo_e,
            hi_e,
            status=d.status,
            details=details,
            message=d.message,
        )
    exit_t = cc.catenary.tension_exit
    if out_d.action == "none":  # within the bounds at both ends
        exit_t = np.clip(exit_t, lo, hi)
    out_d = replace(out_d, motor_torques=np.asarray(tension_to_torque(robot, exit_t), dtype=float))
    return SagDistribution(out_d, cc, it, evaluations, converged, g_norm)


@dataclass(frozen=True, eq=False)
class _SoPose:
    """What the SOTDA family's stiffness shares at one pose: the cables' planes and how their
    ends move with the twist (independent of the tensions)."""

    planes: CablePlanes
    motion: CableMotion


def _so_choice(
    robot: Robot,
    X: Array,
    model: GeometricModel,
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    nu: float,
    probe: Array,
    cc: CableCatenaries,
    pose: _SoPose,
) -> Distribution:
    """A SOTDA-family method on the feasible set of W (d, m), w (d,), [lo, hi] with the
    catenaries' stiffness (module doc): the candidates of the method's form (corners: the
    vertices; exact: also its edge and interior candidates by K linearised about ``cc``'s
    tensions), the choice by the exact K at each (stable ones only, as the straight forms);
    ν-intermediate: BM + ν (SO − BM). A set without interior, an empty one or a failed
    linearisation: the raw problem's answer (its status)."""
    form = so_form(meth, "corners")
    if form == "corners":  # the candidates are the vertices: K at the current tensions only
        K_now, ok = stiffness_at_tensions(
            robot,
            X,
            pose.planes,
            pose.motion,
            cc.catenary.tension_anchor[None, :],
            straight_convention=True,
        )
        lin = TensionLinearisation(K_now[0], np.zeros((robot.m, *K_now.shape[1:])))
        lin_ok = bool(ok[0])
    else:
        lin_or_none = tension_linearisation(
            robot, X, cc, model, planes=pose.planes, motion=pose.motion, straight_convention=True
        )
        lin_ok = lin_or_none is not None
        lin = (
            lin_or_none
            if lin_or_none is not None
            else TensionLinearisation(np.zeros((0, 0)), np.zeros((0, 0, 0)))
        )
    if not lin_ok:
        return solve_problem(W, w, lo, hi, method=Method.BARYCENTER)
    sm = StiffnessModel(probe=probe, constant=lin.constant, per_tension=lin.per_tension)
    t_p, N, rank = particular_and_basis(W, w)
    r = N.shape[1]
    if rank != W.shape[0] or not 1 <= r <= MAX_REDUNDANCY:
        return solve_problem(W, w, lo, hi, method=meth, nu=nu, stiffness=sm)
    poly: Polygon | Polytope
    if r == 2:
        poly = polygon_from_parametrisation(t_p, N, lo, hi)
        solid = poly.kind == "polygon"
    else:
        poly = polytope_from_parametrisation(t_p, N, lo, hi)
        solid = poly.dimension == r and not poly.is_empty
    if not solid:
        return solve_problem(W, w, lo, hi, method=meth, nu=nu, stiffness=sm)
    cands = [poly.vertices]
    if form != "corners":  # the exact form's edge and interior candidates, by the linearised K
        stiff_r = affine_in_lambda(sm, W, t_p, N)
        stiff: AffineStiffness | AffineStiffnessR = stiff_r
        if r == 2:
            stiff = AffineStiffness(
                stiff_r.K0, stiff_r.Ks[0], stiff_r.Ks[1], stiff_r.probe, stiff_r.direction
            )
        lin_so = so_point(poly, stiff, form, 100)
        cands.append(lin_so.lam[None, :])
        extra = lin_so.info.get("points", lin_so.info.get("candidates"))
        if isinstance(extra, np.ndarray) and extra.ndim == 2 and extra.shape[1] == r:
            if extra.shape[0] > SO_EXACT_CANDIDATES:
                vals = np.abs(np.asarray(lin_so.info["values"], dtype=float))
                extra = extra[np.argsort(vals, kind="stable")[:SO_EXACT_CANDIDATES]]
            cands.append(extra)
    C = np.unique(np.vstack(cands), axis=0) if len(cands) > 1 else poly.vertices
    lam_bm = np.asarray(poly.barycenter, dtype=float)
    f, ev = _exact_criterion(robot, X, pose, t_p, N, np.vstack([C, lam_bm[None, :]]), probe)
    k, stable = best_stable(f[:-1], ev[:-1])
    lam_so = C[k]
    lam, f_fin, ev_fin = lam_so, f[k], ev[k]
    if meth is Method.INTERMEDIATE:
        lam = sotda_intermediate(lam_bm, lam_so, nu)
        f_i, ev_i = _exact_criterion(robot, X, pose, t_p, N, lam[None, :], probe)
        f_fin, ev_fin = f_i[0], ev_i[0]
    details: dict[str, Any] = {
        "bm_lambda": lam_bm.tolist(),
        "so_lambda": lam_so.tolist(),
        "so_displacement": float(f[k]),
        "so_evaluations": int(C.shape[0]),
        "so_form": form,
        "so_stable": stable,
        "so_stiffness": "catenary",
        "nu": nu if meth is Method.INTERMEDIATE else 1.0,
        "bm_displacement": float(f[-1]),
        "displacement": float(f_fin),
        "stable": stable and stable_eigenvalue(float(ev_fin)),
        "stability_eigenvalue": float(ev_fin),
        "lambda": lam.tolist(),
    }
    status, message = stability_verdict(
        stable,
        stable_eigenvalue(float(ev_fin)),
        "polygon" if isinstance(poly, Polygon) else "polytope",
    )
    t = t_p + N @ lam
    return finish(
        None, None, meth, W, w, t, lo, hi, status=status, details=details, message=message
    )


def _exact_criterion(
    robot: Robot, X: Array, pose: _SoPose, t_p: Array, N: Array, lam: Array, probe: Array
) -> tuple[Array, Array]:
    """(δp_d (n,) [m or rad], smallest eigenvalue of sym K (n,)) at λ (n, r) with the exact
    catenary K at the tensions t_p + N λ: the displacement along d = δw/|δw| under the probe
    δw; NaN and −inf where a candidate has no catenary."""
    T = t_p[None, :] + lam @ N.T
    K, ok = stiffness_at_tensions(robot, X, pose.planes, pose.motion, T, straight_convention=True)
    f = np.full(lam.shape[0], np.nan)
    ev = np.full(lam.shape[0], -np.inf)
    if np.any(ok):
        Ks = K[ok]
        x = np.linalg.solve(Ks, np.broadcast_to(probe, Ks.shape[:-1])[..., None])[..., 0]
        f[ok] = x @ (probe / float(np.linalg.norm(probe)))
        ev[ok] = np.linalg.eigvalsh(0.5 * (Ks + np.swapaxes(Ks, -1, -2)))[:, 0]
    f = np.where(np.isfinite(f), f, np.inf)
    return f, ev


@dataclass(frozen=True, eq=False)
class Choice:
    """A method's tensions (m,) [N] alone, from its fast path (the barycenter's centroid):
    what the fixed point iterates on; the answer is the method's full path at the end."""

    tensions: Array


def barycenter_tensions(W: Array, w: Array, lo: Array, hi: Array) -> Array | None:
    """The barycenter (m,) [N] of {t : W t = −w, lo ≤ t ≤ hi} for W (d, m) of full rank d at
    redundancy 1 (the midpoint of the feasible segment) or 2 (the area centroid of the
    feasible polygon, :func:`solvers.tension.polygon.polygon_from_parametrisation`), without
    the distribution's figures; None when the set is empty or a point, or at another
    redundancy (the full path decides there)."""
    t_p, N, rank = particular_and_basis(W, w)
    if rank != W.shape[0]:
        return None
    if N.shape[1] == 1:
        n = N[:, 0]
        tol = 1e-12 * max(1.0, float(np.abs(hi).max()), float(np.abs(t_p).max()))
        flat = np.abs(n) <= 1e-14
        if np.any(flat & ((t_p < lo - tol) | (t_p > hi + tol))):
            return None
        nz = np.where(flat, 1.0, n)
        a, b = (lo - t_p) / nz, (hi - t_p) / nz
        lam_lo = float(np.max(np.where(flat, -np.inf, np.minimum(a, b))))
        lam_hi = float(np.min(np.where(flat, np.inf, np.maximum(a, b))))
        if not lam_hi > lam_lo + tol:
            return None
        return np.asarray(t_p + n * (0.5 * (lam_lo + lam_hi)), dtype=float)
    if N.shape[1] == 2:
        poly = polygon_from_parametrisation(t_p, N, lo, hi)
        return None if poly.kind != "polygon" else np.asarray(poly.barycenter_tensions, dtype=float)
    return None


def _clipped(d: Distribution | Choice, lo: Array, hi: Array) -> Array:
    """Φ's tensions (m,) [N] within [lo, hi] (the candidate of an answer outside the bounds
    is only a diagnosis; the iteration goes on inside them), t_min where not finite."""
    return np.clip(np.where(np.isfinite(d.tensions), d.tensions, lo), lo, hi)


def _initial_jacobian(
    robot: Robot,
    d: Distribution | Choice,
    cc: CableCatenaries,
    lo: Array,
    hi: Array,
    min_norm: bool,
) -> Array:
    """A first Jacobian (m, m) of G(τ) = Φ(τ) − τ from the catenaries alone (no evaluation of
    the method): Φ balances the platform, W(τ) Φ(τ) = −w, so W ∂Φ/∂τ = −C diag(Φ) with C's
    column j the change of cable j's wrench column with its own tension (the tangent's turn
    dθ_B/dτ_B, :func:`models.catenary_compiled.wrench_column_rate`); ∂Φ is its least-norm
    solution over the cables off their bounds, 0 on the others, and for a least-norm method
    (``min_norm``) also the move of Φ's null-space part that keeps it in W's row space (then
    it is the exact Jacobian while the active bounds stay). −I (the plain pass) when that is
    not defined."""
    c = cc.catenary
    m = c.horizontal.size
    eye = np.eye(m)
    phi_t = _clipped(d, lo, hi)
    C = np.empty((6, m))  # C's column j: d/dτ_j of [u_j ; (R b_j) × u_j]
    _compiled.wrench_column_rate(
        c.horizontal,
        c.vertical_anchor,
        c.unstrained_length,
        c.weight,
        c.axial_rigidity,
        cc.horizontal_axes,
        cc.vertical_axis,
        cc.anchors,
        C,
    )
    C = robot.rows_of(C, axis=-2)
    W = robot.rows_of(cc.wrench_matrix, axis=-2)
    lo_e, hi_e = _bounds(cc, lo, hi)
    gap = 1e-9 * np.maximum(1.0, np.abs(phi_t))
    free = (phi_t > lo_e + gap) & (phi_t < hi_e - gap)
    if int(free.sum()) < W.shape[0]:
        return -eye
    J_phi = np.zeros((m, m))
    W_f = W[:, free]
    try:  # W_f⁺ = W_fᵀ (W_f W_fᵀ)⁻¹: W_f (dof, k) has full rank dof like the straight W
        pinv = np.linalg.solve(W_f @ W_f.T, W_f).T
    except np.linalg.LinAlgError:
        return -eye
    J_phi[free] = -pinv @ (C * phi_t)
    if min_norm:  # Φ_f = W_fᵀ z stays in W_f's row space: its null-space part moves too
        z = pinv.T @ phi_t[free]
        null = np.eye(W_f.shape[1]) - pinv @ W_f
        idx = np.flatnonzero(free)
        J_phi[np.ix_(free, idx)] += null * (C[:, idx].T @ z)
    J = J_phi - eye
    return J if np.all(np.isfinite(J)) else -eye


def _newton_step(
    phi: Any, t: Array, G: Array, lo: Array, hi: Array
) -> tuple[Array, tuple[Distribution | Choice, CableCatenaries], Array, Array] | None:
    """One Newton step on G(τ) = Φ(τ) − τ at τ = t (G given), its Jacobian (m, m) by forward
    differences: (τ', Φ(τ'), G(τ'), Jacobian at τ); None when a perturbed Φ has no catenary
    or the system is singular."""
    m = t.size
    J = np.empty((m, m))
    for j in range(m):
        h = 1e-5 * max(1.0, abs(float(t[j])))
        tp = t.copy()
        tp[j] += h
        out = phi(tp)
        if out is None:
            return None
        J[:, j] = (_clipped(out[0], lo, hi) - tp - G) / h
    J_G = J
    try:
        delta = np.linalg.solve(J, -G)
    except np.linalg.LinAlgError:
        return None
    t_new = np.clip(t + delta, lo, hi)
    out = phi(t_new)
    if out is None:
        return None
    return t_new, out, _clipped(out[0], lo, hi) - t_new, J_G


def _figures(
    cc: CableCatenaries, iterations: int, evaluations: int, converged: bool, step: float
) -> dict[str, Any]:
    c = cc.catenary
    return {
        "iterations": iterations,
        "evaluations": evaluations,
        "converged": converged,
        "last_change": step,
        "exit_tensions": c.tension_exit.tolist(),
        "unstrained_lengths": cc.unstrained_lengths.tolist(),
        "sag_ratio": c.sag_ratio.tolist(),
        "chord_tangent_angle": c.chord_tangent_angle.tolist(),
    }


def _no_catenary(
    robot: Robot,
    meth: Method,
    W: Array,
    w: Array,
    t: Array,
    lo: Array,
    hi: Array,
    iterations: int,
    evaluations: int,
) -> SagDistribution:
    """The answer when some cable cannot hang between its ends with its tension."""
    tt = np.where(np.isfinite(t), t, lo)
    d = finish(
        robot,
        None,
        meth,
        W,
        w,
        tt,
        lo,
        hi,
        status=Status.INFEASIBLE,
        details={
            "catenary": {"iterations": iterations, "evaluations": evaluations, "converged": False}
        },
        message="no catenary: a cable's tension is too small to hold its own weight "
        "over its span at this pose",
    )
    return SagDistribution(d, None, iterations, evaluations, False, float("nan"))


@dataclass(frozen=True, eq=False)
class SagLengths:
    """Unstrained cable lengths along poses with sagging cables.

    unstrained_lengths (N, m) [m]: what the winches must have paid out (exit → anchor
    catenary + sheave wrap + dead length), NaN rows where no applicable answer exists;
    tensions (N, m) [N] at the anchors and exit_tensions (N, m) [N] at the exits (NaN rows
    likewise); statuses (N,) the distribution statuses; iterations (N,) of the fixed point.
    """

    unstrained_lengths: Array
    tensions: Array
    exit_tensions: Array
    statuses: tuple[Status, ...]
    iterations: npt.NDArray[np.int_]


def sag_lengths(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    method: Method | str = "barycenter",
    model: GeometricModel | None = None,
    external_wrench: npt.ArrayLike | None = None,
) -> SagLengths:
    """The unstrained lengths (N, m) [m] along poses (N, 6) [m, rad] (a trajectory's samples):
    at each pose the sagging statics (:func:`distribute_sag` with ``method``) fixes the
    tensions, and the catenaries with those tensions their unstrained lengths. A pose without
    an applicable answer (infeasible, no convergence) has a NaN row and its status."""

    X = np.atleast_2d(as_robot_poses(robot, poses, "poses"))
    n, m = X.shape[0], robot.m
    L = np.full((n, m), np.nan)
    T = np.full((n, m), np.nan)
    TA = np.full((n, m), np.nan)
    statuses: list[Status] = []
    its = np.zeros(n, dtype=np.int_)
    for k in range(n):
        s = distribute_sag(robot, X[k], method=method, model=model, external_wrench=external_wrench)
        statuses.append(s.distribution.status)
        its[k] = s.iterations
        if s.distribution.action == "none" and s.cables is not None:
            L[k] = s.cables.unstrained_lengths
            T[k] = s.distribution.tensions
            TA[k] = s.cables.catenary.tension_exit
    return SagLengths(L, T, TA, tuple(statuses), its)


__all__ = [
    "EVALUATIONS_PER_CABLE",
    "HANG_MARGIN",
    "MAX_ITERATIONS",
    "NEWTON_BELOW",
    "REFUSED",
    "TOLERANCE",
    "SagDistribution",
    "SagLengths",
    "check_method",
    "distribute_sag",
    "sag_lengths",
]
