"""Self-calibration of a robot with sagging cables (``cable_model: catenary``).

The encoders count the *unstrained* length each winch has paid out. With sag that length is
the catenary's between the exit point (model I; model II: the sheave's tangent point) and the
anchor, plus the sheave wrap and the dead length, both straight at the exit tension
(:attr:`models.catenary.CableCatenaries.unstrained_lengths`); it depends on the exit points
A, the pose X and the measured tension t of each cable. The measurement model is then

    l_0,i + Δl_ij = L_ij(A, X_j, t_ij) − l_dead,i

(L from the catenary solved from the measured tension and the chord,
:func:`solvers.estimation.sag.measured_cables`; the dead length's constant part is absorbed by
l_0 as in M3), with the same unknowns, gauge, pose-count condition and noise verdict as the
straight calibration (:mod:`solvers.estimation.calibration`).

Solution: the straight model's residual (M1: IGM I; M2 or M3: IGM II) plus a sag correction
c_ij = L_ij − l_dead,i − l*_ij (the catenary's length minus the straight model's, both at the
current estimate) held as data in each Levenberg–Marquardt solve, re-evaluated at its answer,
until c moves by less than ``correction_tol``. c changes little with the geometry (on camera4
≈ 0.1 m over 80 m spans, its derivative ~1e-3), so the outer iteration contracts fast (3–5
passes). Its fixed point makes the catenary residual zero wherever the straight one is, so
noise-free data are fitted exactly; with noise the normal equations use the straight model's
Jacobian (a difference of the order of the chord–tangent angle in the sensitivities), and the
identifiability report and the verdict are those of the last inner solve.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import cable_lengths
from models.robot import Robot
from solvers.estimation.calibration import (
    DEFAULT_FIXED,
    CalibrationData,
    CalibrationModel,
    CalibrationResult,
    _Layout,
    _validate_data,
    calibrate,
    calibration_status,
    check_calibration_model,
    geometric_model,
    identifiability,
    minimum_poses,
    noise_test,
    parse_fixed,
)
from solvers.estimation.sag import check_tension_at, measured_cables

Array = npt.NDArray[np.float64]


def with_exit_points(robot: Robot, exit_points: Array) -> Robot:
    """``robot`` with exit points (m, 3) [m] (everything else unchanged)."""
    return dataclasses.replace(robot, exit_points=np.asarray(exit_points, dtype=float))


def sag_lengths(
    robot: Robot,
    exit_points: Array,
    poses: Array,
    tensions: Array,
    model: CalibrationModel,
    tension_at: str = "exit",
) -> Array:
    """l* of the sagging measurement model (n, m) [m]: the paid-out unstrained length minus
    the dead length, at exit points (m, 3), poses (n, 6) and measured tensions (n, m) [N]."""
    r = with_exit_points(robot, exit_points)
    mc = measured_cables(r, poses, tensions, geometric_model(model), tension_at)
    out: Array = mc.paid_out(r) - robot.dead_lengths
    return out


def straight_lengths(
    robot: Robot, exit_points: Array, poses: Array, tensions: Array, model: CalibrationModel
) -> Array:
    """l* of the straight models (n, m) [m] (:mod:`~solvers.estimation.calibration`: M1 the
    chord, M2 chord + wrap, M3 M2 less the elastic elongation at the tensions)."""
    r = with_exit_points(robot, exit_points)
    lengths = np.asarray(cable_lengths(r, poses, geometric_model(model)), dtype=float)
    if model == "M3":
        compliance = 1.0 / robot.stiffness_coefficients
        lengths = lengths - (lengths + robot.dead_lengths) * (tensions - robot.pretension) * (
            compliance
        )
    return lengths.reshape(poses.shape[0], robot.m)


def _unpack(x: Array, layout: _Layout, a_flat: Array, X0: Array) -> tuple[Array, Array, Array]:
    """(exit points (m, 3), l_0 (m,), poses (n, 6)) from the unknowns x."""
    m, n, pd = layout.m, layout.n, layout.pose_dofs
    a = a_flat.copy()
    a[list(layout.free)] = x[: layout.n_a]
    l0 = x[layout.n_a : layout.n_a + m]
    X = X0.copy()
    X[:, :pd] = x[layout.n_a + m :].reshape(n, pd)
    return a.reshape(m, 3), l0, X


@dataclass(frozen=True, eq=False)
class SagProblem:
    """The catenary calibration's residual and Jacobian over the unknowns x (layout of
    :mod:`~.calibration`: free exit-point coordinates, l_0, poses): r = l*(A, X, t) − l_0 − Δl
    (n m,) [m]."""

    robot: Robot
    layout: _Layout
    a_flat: Array  # (3m,) exit-point guesses (the fixed coordinates' values)
    X0: Array  # (n, 6) pose guesses (the known orientations' values)
    tensions: Array  # (n, m) [N]
    model: CalibrationModel
    tension_at: str
    target: Array  # Δl (n m,) [m]

    def lengths(self, x: Array) -> Array:
        """l* (n, m) [m] at the unknowns x."""
        A, _, X = _unpack(x, self.layout, self.a_flat, self.X0)
        return sag_lengths(self.robot, A, X, self.tensions, self.model, self.tension_at)

    def residual(self, x: Array) -> Array:
        """r (n m,) [m], row j m + i for pose j, cable i."""
        m = self.layout.m
        l0 = x[self.layout.n_a : self.layout.n_a + m]
        out: Array = (self.lengths(x) - l0).ravel() - self.target
        return out

    def blocks(self, x: Array, h: float = 1e-6, h_angle: float = 1e-7) -> tuple[Array, Array]:
        """The Jacobian's per-pose blocks by central differences, grouped: a residual (j, i)
        depends on A_i and X_j only, so one axis of every exit point (and one coordinate of
        every pose) moves at once: 2 (3 + pose dofs) evaluations of l*; l_0 enters as −1.

        Returns (J_θ (n, m, n_a + m) w.r.t. [A_free, l_0], J_X (n, m, pose dofs) w.r.t. the
        pose's own coordinates) [m/m, m/rad]."""
        lay = self.layout
        m, n, pd = lay.m, lay.n, lay.pose_dofs
        Jt = np.zeros((n, m, lay.n_a + m))
        for c in range(3):
            cols = [j for j, k in enumerate(lay.free) if k % 3 == c]
            if not cols:
                continue
            xp, xn = x.copy(), x.copy()
            xp[cols] += h
            xn[cols] -= h
            d = (self.lengths(xp) - self.lengths(xn)) / (2 * h)  # (n, m)
            for j in cols:
                i = lay.free[j] // 3
                Jt[:, i, j] = d[:, i]
        for i in range(m):
            Jt[:, i, lay.n_a + i] = -1.0
        Jx = np.zeros((n, m, pd))
        for c in range(pd):
            cols_p = lay.n_a + m + pd * np.arange(n) + c
            hc = h if c < 3 else h_angle
            xp, xn = x.copy(), x.copy()
            xp[cols_p] += hc
            xn[cols_p] -= hc
            Jx[:, :, c] = (self.lengths(xp) - self.lengths(xn)) / (2 * hc)
        return Jt, Jx

    def jacobian(self, x: Array, h: float = 1e-6, h_angle: float = 1e-7) -> Array:
        """∂r/∂x (n m, p): the :meth:`blocks` in the calibration's layout."""
        lay = self.layout
        m, n, pd = lay.m, lay.n, lay.pose_dofs
        Jt, Jx = self.blocks(x, h, h_angle)
        J = np.zeros((n * m, lay.size))
        J[:, : lay.n_a + m] = Jt.reshape(n * m, -1)
        rows = np.arange(n * m).reshape(n, m)
        for c in range(pd):
            cols_p = lay.n_a + m + pd * np.arange(n) + c
            J[rows, cols_p[:, None]] = Jx[:, :, c]
        return J


def design_tensions(
    robot: Robot, poses: Array, model: CalibrationModel, mass: float | None = None
) -> Array:
    """The tensions a calibration experiment would measure at ``poses`` (n, 6): the exit
    tensions (n, m) [N] of the sagging statics' barycenter under the platform's weight, or a
    point payload of ``mass`` [kg] at the platform's origin (the data of
    :func:`~solvers.estimation.sag_sim.simulate_sag_calibration`). A row is NaN where the
    sagging statics has no feasible answer."""
    from models.statics import gravity_wrench  # noqa: PLC0415 - light, kept beside its use
    from solvers.tension.sag import distribute_sag  # noqa: PLC0415 - loads numba on first use

    X = np.atleast_2d(np.asarray(poses, dtype=float))
    geo = geometric_model(model)
    out = np.full((X.shape[0], robot.m), np.nan)
    for k in range(X.shape[0]):
        w = None
        if mass is not None:
            g = gravity_wrench(robot, X[k], float(mass), np.zeros(3))
            w = g if robot.dof == 6 else g[:3]
        try:
            d = distribute_sag(robot, X[k], wrench=w, model=geo)
        except InvalidInputError:
            continue
        if d.distribution.action == "none" and d.exit_tensions is not None:
            out[k] = d.exit_tensions
    return out


def sag_pose_blocks(
    robot: Robot,
    poses: Array,
    tensions: Array,
    model: CalibrationModel,
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
    tension_at: str = "exit",
) -> tuple[Array, Array, tuple[str, ...]]:
    """The sag calibration's Jacobian (:meth:`SagProblem.blocks`) at the robot's nominal
    exit points, ``poses`` (n, 6) and measured ``tensions`` (n, m) [N]: (J_θ (n, m, p), J_X
    (n, m, d), names of θ (p,)), θ = [A_free, l_0]; d = 3 with known orientations, else 6."""
    X = np.atleast_2d(np.asarray(poses, dtype=float))
    m, n = robot.m, X.shape[0]
    fixed_idx = parse_fixed(tuple(fixed), m)
    free = tuple(k for k in range(3 * m) if k not in fixed_idx)
    layout = _Layout(m, n, fixed_idx, free, False, bool(known_orientations))
    a_flat = np.asarray(robot.exit_points, dtype=float).ravel()
    pd = layout.pose_dofs
    t = np.asarray(tensions, dtype=float)
    problem = SagProblem(robot, layout, a_flat, X, t, model, tension_at, np.zeros(n * m))
    x = np.concatenate([a_flat[list(free)], np.zeros(m), X[:, :pd].ravel()])
    Jt, Jx = problem.blocks(x)
    return Jt, Jx, layout.names()[: layout.n_a + m]


def calibrate_sag(
    robot: Robot,
    data: CalibrationData,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    multistart: int = 1,
    *,
    tension_at: str = "exit",
    known_orientations: bool = False,
    encoder_noise: float = 0.0,
    max_iterations: int = 200,
    residual_tolerance: float = 1e-9,
    rel_tol: float = 1e-8,
    std_threshold: float = 100.0,
    equilibrium: bool = False,
    progress: Callable[[float], None] | None = None,
) -> CalibrationResult:
    """Self-calibrate a sagging robot (module doc): exit points, l_0 and poses.

    Args:
        robot: a catenary robot. data: as :func:`~.calibration.calibrate`, with
            ``data.tensions`` required (n, m) [N] (the catenaries are solved from them).
        model: "M1" (catenaries from the exit points) or "M2"/"M3" (from the sheaves'
            tangent points; the elasticity is the catenary's in both).
        fixed, known_orientations, encoder_noise, residual_tolerance, rel_tol,
            std_threshold, progress: as :func:`~.calibration.calibrate`.
        tension_at: where the tensions are measured, "exit" (winch) or "anchor".
        max_iterations: bound on the Levenberg–Marquardt Jacobian evaluations.
        equilibrium: refused (its rows are the straight W's). multistart: one start (the
            guess) is made whatever the number; the catenary LM is MINPACK's (scipy).
    """
    dl, X0, l0_guess = _validate_data(robot, data, model)
    model = check_calibration_model(model)
    check_tension_at(tension_at)
    if equilibrium:
        raise InvalidInputError(
            "the equilibrium rows use straight cables: not with cable_model catenary",
            "equilibrium",
        )
    sigma = float(encoder_noise)
    if not (np.isfinite(sigma) and 0.0 <= sigma <= 1.0):
        raise InvalidInputError("must be finite and in [0, 1] [m]", "encoder_noise")
    m, n = robot.m, dl.shape[0]
    if data.tensions is None:
        raise InvalidInputError(
            "tensions are required: the catenaries are solved from them", "data.tensions"
        )
    t = np.asarray(data.tensions, dtype=float)
    if t.shape != (n, m) or not np.all(np.isfinite(t)):
        raise InvalidInputError(f"expected finite shape ({n}, {m})", "data.tensions")
    fixed_idx = parse_fixed(fixed, m)
    n_min = minimum_poses(m, len(fixed_idx), 3 if known_orientations else 6)
    if n < n_min:
        raise InvalidInputError(
            f"{n} poses given; self-calibration with m = {m} cables and {len(fixed_idx)} fixed "
            f"coordinates needs at least {n_min}",
            "data.delta_lengths",
        )
    A0 = np.asarray(
        robot.exit_points if data.exit_points_guess is None else data.exit_points_guess, dtype=float
    )
    if A0.shape != (m, 3) or not np.all(np.isfinite(A0)):
        raise InvalidInputError(f"expected finite shape ({m}, 3)", "data.exit_points_guess")
    free_idx = tuple(k for k in range(3 * m) if k not in fixed_idx)
    layout = _Layout(m, n, fixed_idx, free_idx, False, bool(known_orientations))
    a_flat = A0.ravel()
    pd = layout.pose_dofs
    x0 = np.concatenate([a_flat[list(free_idx)], l0_guess, X0[:, :pd].ravel()])

    problem = SagProblem(robot, layout, a_flat, X0, t, model, tension_at, dl.ravel())
    residual, jacobian = problem.residual, problem.jacobian

    calls = [0]

    def jac_progress(x: Array) -> Array:
        calls[0] += 1
        if progress is not None:
            progress(min(0.99, calls[0] / max(1, max_iterations)))
        return jacobian(x)

    start = time.perf_counter()
    failed = False
    try:
        sol = least_squares(
            residual,
            x0,
            jac=jac_progress,
            method="lm",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=100 * max_iterations,
            x_scale="jac",
        )
        x, converged = sol.x, bool(sol.status > 0)
        iterations, evaluations = int(sol.njev or calls[0]), int(sol.nfev)
    except InvalidInputError:  # an iterate without a catenary: the guess is too far
        x, converged, failed = x0, False, True
        iterations = evaluations = calls[0]
    elapsed = time.perf_counter() - start
    if progress is not None:
        progress(1.0)
    try:
        r = residual(x)
        J = jacobian(x)
    except InvalidInputError:
        r, J, failed = np.full(n * m, np.inf), np.zeros((n * m, layout.size)), True
    A, l0, X = _unpack(x, layout, a_flat, X0)
    finite = bool(np.all(np.isfinite(r)))
    report = identifiability(
        J if finite else np.eye(layout.size),
        layout.names(),
        rel_tol=rel_tol,
        std_threshold=std_threshold,
    )
    dof, std, limit = noise_test(
        r if finite else np.zeros(n * m), report.rank, sigma, residual_tolerance
    )
    status = calibration_status(failed or not finite, converged, x, std, limit)
    return CalibrationResult(
        exit_points=A,
        initial_lengths=l0.copy(),
        poses=X,
        status=status,
        cost=float(r @ r),
        residual_max=float(np.abs(r).max()),
        residual_rms=float(np.sqrt(np.mean(r**2))),
        iterations=iterations,
        evaluations=evaluations,
        first_order_optimality=float(np.abs(J.T @ r).max()) if finite else float("inf"),
        identifiability=report,
        model=model,
        fixed=tuple(fixed),
        solve_time=elapsed,
        restarts=(float(r @ r),),
        encoder_noise=sigma,
        degrees_of_freedom=dof,
        residual_std=std,
        noise_limit=limit,
    )


#: options of the straight calibration that tune its own solver only (dropped for sag)
_STRAIGHT_SOLVER_OPTIONS = frozenset(
    {"seed", "xtol", "gtol", "ftol", "noise_ftol", "exit_point_bound", "ipopt_tol"}
)


def calibrate_any(
    robot: Robot,
    data: CalibrationData,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    multistart: int = 1,
    **options: Any,
) -> CalibrationResult:
    """Self-calibration of any robot (exported as :func:`solvers.estimation.calibrate`):
    :func:`~.calibration.calibrate` for straight cables (``options`` its keywords), and for
    sagging ones :func:`calibrate_sag` (Levenberg–Marquardt only: another ``solver`` is
    refused naming ``solver``; the straight solver's tolerances are not used)."""
    if not robot.sags:
        return calibrate(robot, data, model, fixed, multistart, **options)
    if options.pop("solver", "lm") != "lm":
        raise UnsupportedError(
            "cable_model catenary: the calibration with sag runs Levenberg–Marquardt only",
            "solver",
        )
    kept = {k: v for k, v in options.items() if k not in _STRAIGHT_SOLVER_OPTIONS}
    return calibrate_sag(robot, data, model, fixed, multistart, **kept)


__all__ = [
    "SagProblem",
    "calibrate_any",
    "calibrate_sag",
    "design_tensions",
    "sag_lengths",
    "sag_pose_blocks",
    "straight_lengths",
    "with_exit_points",
]
