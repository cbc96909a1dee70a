"""Self-calibration of exit points, initial lengths and poses (thesis §3.3, Eq. 3.1–3.20).

Unknowns x = [free exit-point coordinates (3m − k), initial lengths l_0 (m), poses X_j (6n)]
(k fixed coordinates define the frame; plus θ = [m, m s] (4) with the optional equilibrium
equations). Data: encoder length differences Δl_ij = l_ij − l_i1 (n, m) and, for M3 or the
equilibrium equations, tensions t_ij. Residuals f_ij = l*_ij − (l_0,i + Δl_ij) with

    M1  l* = ‖a_i − p_j − R_j b_i‖                                  (Eq. 3.1, the norm: design §8)
    M2  l* = l_c + r_p (π − α)   (swivel pulleys, IGM II)            (Eq. 3.16–3.17)
    M3  l* = l_M2 − (l_M2 + L_WA)(t_ij − t_0,i) / (E S)              (Eq. 3.18–3.20)

For M3 the encoders see the *unstretched* length, so the elastic elongation is subtracted from
the geometric length (cable law of models.stiffness); Eq. 3.18 adds it. For self-generated data
the two conventions are mirror images and give the same accuracy.

Counting: m n equations for 4m + 6n − k unknowns, so n ≥ (4m − k)/(m − 6) (Eq. 3.12–3.14;
13 poses for m = 8, k = 6), checked with an InvalidInputError.

Gauge: the fixed coordinates must remove the six rigid motions of the whole set. The §3.3.2
text lists {A2x, A2y, A2z, A3x, A3z, A4z} (``THESIS_TEXT_FIXED``); for ROMP A2→A3 is along x,
so fixing A3x leaves the rotation about z free to first order (the Jacobian is rank-deficient
by one at the solution, see the identifiability report). Tab. 3.5 lists the free coordinates
and implies {A2x, A2y, A2z, A3y, A3z, A4z} (``THESIS_TABLE_FIXED``, the default), which fixes
all six. The fixed coordinates keep the values of ``data.exit_points_guess``.

Solver: Levenberg–Marquardt on the CasADi residual and its exact sparse Jacobian (one Function
built per robot, model, pose count and fixed set); the identifiability report is the SVD of the
Jacobian at the solution.

Noise (the stopping rules and the verdict know it). ``encoder_noise`` σ [m] is the std of the
i.i.d. encoder noise on Δl (pose 1 is the reference, Δl_i1 = 0 exactly). At the least-squares
optimum the length residuals then carry Σ r² ≈ σ² ν with ν = N − rank(J) degrees of freedom
(N = n m length rows; the m rows of pose 1 are fitted exactly by l_0, the (n − 1) m noisy rows by
the rank(J) − m remaining directions), Σ r²/σ² ~ χ²(ν). Hence:

- LM stops (converged) when an iteration can no longer lower the cost by more than
  ``noise_ftol`` · σ² ν (default 1e-9): the rest is far below what the noise can resolve; the
  absolute rules (xtol, gtol, ftol) still stop noise-free problems.
- ``residual_std`` = sqrt(Σ r²/ν) is the noise std the residual implies, and the verdict is
  CONVERGED when the solver stopped and residual_std ≤ ``noise_limit`` = κ sqrt(σ² + τ²) with
  κ = sqrt(1 + 4 sqrt(2/ν)) (the χ² mean plus four of its standard deviations) and
  τ = ``residual_tolerance`` (1e-9 m, the floor of exact data); STATIONARY otherwise: the
  residual is larger than the stated noise explains (model mismatch, a local minimum, or a
  noise stated too low). Equilibrium rows (force sensors) do not enter this test.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import casadi as ca
import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel
from models.robot import GRAVITY, Robot
from solvers.estimation.casadi_models import geometry_sym, rotation_xyz

Array = npt.NDArray[np.float64]

#: M1: point exit points (IGM I); M2: swivel pulleys (IGM II); M3: pulleys + cable elasticity.
CalibrationModel = Literal["M1", "M2", "M3"]
CALIBRATION_MODELS: tuple[CalibrationModel, ...] = ("M1", "M2", "M3")


def check_calibration_model(model: str, field: str = "model") -> CalibrationModel:
    """Validate a calibration model name, narrowed to :data:`CalibrationModel`."""
    for known in CALIBRATION_MODELS:
        if model == known:
            return known
    raise InvalidInputError(
        f"unknown calibration model '{model}', expected one of {CALIBRATION_MODELS}", field
    )


def geometric_model(model: CalibrationModel) -> GeometricModel:
    """The IGM a calibration model uses: I for M1, II (pulleys) for M2 and M3."""
    return "I" if model == "M1" else "II"


THESIS_TEXT_FIXED: tuple[str, ...] = ("A2x", "A2y", "A2z", "A3x", "A3z", "A4z")
THESIS_TABLE_FIXED: tuple[str, ...] = ("A2x", "A2y", "A2z", "A3y", "A3z", "A4z")
DEFAULT_FIXED = THESIS_TABLE_FIXED

_AXES = "xyz"


class CalibrationStatus(enum.Enum):
    """Outcome of a self-calibration."""

    CONVERGED = "converged"  # stopped with the residual at the noise floor (module doc)
    STATIONARY = "stationary"  # stopped, but the residual exceeds what the noise explains
    MAX_ITERATIONS = "max_iterations"
    FAILED = "failed"  # non-finite values


@dataclass(frozen=True, eq=False)
class CalibrationData:
    """Measurements and initial guesses for a self-calibration over n poses.

    delta_lengths (n, m): encoder length changes Δl_ij = l_ij − l_i1 [m] (pose 1 is the
        reference; its row is zero).
    pose_guesses (n, 6): initial pose estimates [m, rad].
    initial_lengths_guess (m,): l_0 guess [m] (thesis: 4 m).
    exit_points_guess (m, 3) or None: A guess [m] (default: the robot's); the fixed coordinates
        keep these values.
    tensions (n, m) or None: measured tensions [N] (M3, equilibrium equations).
    """

    delta_lengths: Array
    pose_guesses: Array
    initial_lengths_guess: Array
    exit_points_guess: Array | None = None
    tensions: Array | None = None


@dataclass(frozen=True, eq=False)
class IdentifiabilityReport:
    """SVD of the residual Jacobian at the solution.

    singular_values (p,) descending [m / unit]; condition_number; rank (σ > rel_tol σ_max);
    null_directions (p, k): right singular vectors of the k smallest (below rel_tol);
    std_per_unit_noise (p,): sqrt(diag((JᵀJ)⁺)) — a parameter's std per 1 m of i.i.d. length
    noise (multiply by the encoder noise std); poorly_determined: names of the parameters that
    take part in a near-null direction (|v| > 0.2) or whose std per unit noise exceeds
    ``std_threshold``; parameter_names (p,).
    """

    singular_values: Array
    condition_number: float
    rank: int
    null_directions: Array
    std_per_unit_noise: Array
    poorly_determined: tuple[str, ...]
    parameter_names: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """Estimated exit points (m, 3) [m], initial lengths l_0 (m,) [m], poses (n, 6) [m, rad].

    status; cost = ‖F‖² [m²] (lsqnonlin's 'resnorm'); residual_max = ‖F‖_∞ [m];
    residual_rms [m]; iterations; evaluations; first_order_optimality ‖Jᵀ F‖_∞ [m];
    identifiability; mass / com when the equilibrium equations were used (else None);
    model; fixed (coordinate names); solve_time [s]; restarts (costs of every start);
    encoder_noise σ [m] (as given); degrees_of_freedom ν = n m − rank(J); residual_std
    sqrt(Σ r²/ν) over the length rows [m]; noise_limit: the largest residual_std for
    CONVERGED [m] (module doc).
    """

    exit_points: Array
    initial_lengths: Array
    poses: Array
    status: CalibrationStatus
    cost: float
    residual_max: float
    residual_rms: float
    iterations: int
    evaluations: int
    first_order_optimality: float
    identifiability: IdentifiabilityReport
    model: CalibrationModel
    fixed: tuple[str, ...]
    solve_time: float
    restarts: tuple[float, ...] = field(default_factory=tuple)
    mass: float | None = None
    com: Array | None = None
    encoder_noise: float = 0.0
    degrees_of_freedom: int = 0
    residual_std: float = 0.0
    noise_limit: float = 0.0
    #: what this robot's calibration can never identify (a planar robot: the exit points'
    #: height, the poses' z, φx, φy); empty for spatial robots and point masses
    not_identifiable: tuple[str, ...] = ()


# ----------------------------------------------------------------------------------------------
# problem layout


def minimum_poses(m: int, n_fixed: int = 6, pose_dofs: int = 6) -> int:
    """Smallest n with m n ≥ 4m + d n − n_fixed (Eq. 3.12–3.14, d = 6 pose unknowns per pose);
    13 for m = 8."""
    if m <= pose_dofs:
        raise InvalidInputError(f"self-calibration needs m > {pose_dofs} cables, got {m}", "robot")
    return int(np.ceil((4 * m - n_fixed) / (m - pose_dofs) - 1e-12))


def parse_fixed(fixed: Sequence[str], m: int) -> tuple[int, ...]:
    """Flat indices (3i + axis) of fixed coordinates named like 'A2x' (1-based cable index)."""
    out = []
    for name in fixed:
        if len(name) < 3 or name[0] != "A" or name[-1] not in _AXES or not name[1:-1].isdigit():
            raise InvalidInputError(f"bad coordinate name '{name}', expected like 'A2x'", "fixed")
        i = int(name[1:-1]) - 1
        if not 0 <= i < m:
            raise InvalidInputError(f"cable index in '{name}' out of range 1..{m}", "fixed")
        out.append(3 * i + _AXES.index(name[-1]))
    if len(set(out)) != len(out):
        raise InvalidInputError("duplicate fixed coordinates", "fixed")
    return tuple(sorted(out))


@dataclass(frozen=True)
class _Layout:
    m: int
    n: int
    fixed: tuple[int, ...]
    free: tuple[int, ...]
    equilibrium: bool
    known_orientations: bool = False

    @property
    def n_a(self) -> int:
        return len(self.free)

    @property
    def pose_dofs(self) -> int:
        return 3 if self.known_orientations else 6

    @property
    def size(self) -> int:
        return self.n_a + self.m + self.pose_dofs * self.n + (4 if self.equilibrium else 0)

    def names(self) -> tuple[str, ...]:
        names = [f"A{k // 3 + 1}{_AXES[k % 3]}" for k in self.free]
        names += [f"l0_{i + 1}" for i in range(self.m)]
        comp = ("x", "y", "z", "phix", "phiy", "phiz")[: self.pose_dofs]
        names += [f"X{j + 1}_{c}" for j in range(self.n) for c in comp]
        if self.equilibrium:
            names += ["mass", "hx", "hy", "hz"]
        return tuple(names)


@lru_cache(maxsize=32)
def _residual_function(
    robot: Robot, model: CalibrationModel, layout: _Layout, equilibrium_scale: float
) -> ca.Function:
    """F(x, p) -> (r, J) with p = [fixed coords (k), Δl (n m), t (n m), orientations (3n)]."""
    m, n = layout.m, layout.n
    x = ca.SX.sym("x", layout.size)
    p = ca.SX.sym("p", len(layout.fixed) + 2 * n * m + 3 * n)
    a_entries: list[ca.SX] = [ca.SX(0)] * (3 * m)
    for j, k in enumerate(layout.free):
        a_entries[k] = x[j]
    for j, k in enumerate(layout.fixed):
        a_entries[k] = p[j]
    a = ca.vertcat(*a_entries)
    l0 = x[layout.n_a : layout.n_a + m]
    off_p = len(layout.fixed)
    geo = geometric_model(model)
    compliance = ca.DM((1.0 / robot.stiffness_coefficients).tolist())
    dead = ca.DM(robot.dead_lengths.tolist())
    t0 = ca.DM(robot.pretension.tolist())
    res = []
    eq_rows = []
    for j in range(n):
        k0 = layout.n_a + m + layout.pose_dofs * j
        if layout.known_orientations:
            o0 = off_p + 2 * n * m + 3 * j
            X = ca.vertcat(x[k0 : k0 + 3], p[o0 : o0 + 3])
        else:
            X = x[k0 : k0 + 6]
        dl = p[off_p + j * m : off_p + (j + 1) * m]
        t = p[off_p + n * m + j * m : off_p + n * m + (j + 1) * m]
        lengths, _, W = geometry_sym(robot, X, geo, exit_points=a)
        if model == "M3":
            lengths = lengths - (lengths + dead) * (t - t0) * compliance
        res.append(lengths - (l0 + dl))
        if layout.equilibrium:
            theta = x[layout.size - 4 :]
            R = rotation_xyz(X[3:6])
            g = ca.DM([0.0, 0.0, -GRAVITY])
            wg = ca.vertcat(theta[0] * g, ca.cross(R @ theta[1:4], g))
            eq_rows.append((W @ t + wg) / equilibrium_scale)
    r = ca.vertcat(*res, *eq_rows)
    J = ca.jacobian(r, x)
    return ca.Function(f"calib_{model}", [x, p], [r, J])


# ----------------------------------------------------------------------------------------------
# Levenberg–Marquardt


@dataclass
class _LMOutcome:
    x: Array
    r: Array
    J: Array
    iterations: int
    evaluations: int
    converged: bool
    failed: bool
    trace: list[float]


@lru_cache(maxsize=32)
def _lm_functions(fun: ca.Function) -> tuple[ca.Function, ca.Function]:
    """(step, residual) over the residual Function: the damped normal equations
    (JᵀJ + μ D) δ = −Jᵀ r are formed and solved sparsely inside CasADi (LDLᵀ), which keeps
    the LM iteration free of multi-threaded dense BLAS (slow on small shared machines)."""
    nx = fun.size1_in(0)
    x = ca.MX.sym("x", nx)
    p = ca.MX.sym("p", fun.size1_in(1))
    mu = ca.MX.sym("mu")
    r, J = fun(x, p)
    JtJ = ca.mtimes(J.T, J)
    g = ca.mtimes(J.T, r)
    d = ca.diag(JtJ)
    D = ca.fmax(d, 1e-12 * ca.mmax(d))
    dx = -ca.solve(JtJ + mu * ca.diag(D), g, "ldl")
    predicted = ca.dot(dx, mu * D * dx - g)
    step = ca.Function("lm_step", [x, p, mu], [dx, predicted, ca.dot(r, r), ca.norm_inf(g)])
    res = ca.Function("lm_cost", [x, p], [ca.dot(r, r)])
    return step, res


def _levenberg_marquardt(
    fun: ca.Function,
    x0: Array,
    p: Array,
    *,
    max_iterations: int,
    xtol: float,
    gtol: float,
    ftol: float,
    progress: Callable[[float], None] | None = None,
    noise_cost: float = 0.0,
) -> _LMOutcome:
    """Levenberg–Marquardt on ½‖r(x; p)‖² from x0; stops on the absolute rules (xtol, gtol,
    ftol) or when the predicted or the achieved cost decrease falls below ``noise_cost`` [m²]
    (the noise-scaled rule); ``progress(fraction)`` after every iteration
    (:func:`iteration_progress`)."""
    step, cost_fun = _lm_functions(fun)

    def finish(x: Array, it: int, evals: int, converged: bool, failed: bool) -> _LMOutcome:
        r, J = fun(x, p)
        return _LMOutcome(
            x, np.asarray(r).ravel(), np.asarray(ca.densify(J)), it, evals, converged, failed, trace
        )

    x = x0.copy()
    trace: list[float] = []
    mu = -1.0
    nu = 2.0
    evaluations = 0
    it = 0
    need_step = True
    dx = np.zeros_like(x)
    predicted = cost = gnorm = 0.0
    while it < max_iterations:
        it += 1
        if need_step or mu > 0:
            if mu < 0:  # first iteration: μ from the scale of JᵀJ
                _, _, cost0, _ = step(x, p, 0.0)
                mu = 1e-3
                cost = float(cost0)
            out = step(x, p, mu)
            evaluations += 1
            dx = np.asarray(out[0]).ravel()
            predicted, cost, gnorm = float(out[1]), float(out[2]), float(out[3])
        trace.append(cost)
        if progress is not None:
            progress(iteration_progress(it, max_iterations, trace[0], cost, ftol))
        if gnorm < gtol or cost < ftol or 0.0 <= predicted < noise_cost:
            return finish(x, it, evaluations, True, False)
        if not np.all(np.isfinite(dx)):
            mu *= nu
            nu *= 2.0
            if mu > 1e30:
                return finish(x, it, evaluations, False, True)
            continue
        x_new = x + dx
        cost_new = float(cost_fun(x_new, p))
        evaluations += 1
        rho = (cost - cost_new) / predicted if predicted > 0 and np.isfinite(cost_new) else -1.0
        if rho > 0:
            step_small = (
                float(np.abs(dx).max()) < xtol * (float(np.abs(x).max()) + xtol)
                or cost - cost_new < noise_cost
            )
            x = x_new
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            mu = max(mu, 1e-20)
            nu = 2.0
            if step_small:
                return finish(x, it, evaluations, True, False)
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e30:
                return finish(x, it, evaluations, True, False)
    return finish(x, it, evaluations, False, False)


def iteration_progress(
    it: int, max_iterations: int, cost0: float, cost: float, ftol: float
) -> float:
    """How far one solve has come, in [0, 1): the larger of the iterations used
    (it / max_iterations) and the decades of cost reduction achieved towards ``ftol``
    (log(cost0 / cost) / log(cost0 / ftol)); never 1 (the caller reports the end)."""
    by_count = it / max(1, max_iterations)
    by_cost = 0.0
    if cost0 > ftol > 0 and cost > 0 and np.isfinite(cost) and np.isfinite(cost0):
        by_cost = math.log(max(cost0 / cost, 1.0)) / math.log(cost0 / ftol)
    return min(0.99, max(by_count, by_cost))


# ----------------------------------------------------------------------------------------------
# IPOPT (bounded alternative)

CALIBRATION_SOLVERS = ("lm", "ipopt")


def ipopt_available() -> bool:
    """Whether this CasADi build has the IPOPT NLP plugin."""
    try:
        return bool(ca.has_nlpsol("ipopt"))
    except Exception:  # noqa: BLE001 - plugin loading errors mean "not available"
        return False


@lru_cache(maxsize=16)
def _ipopt_solver(fun: ca.Function, max_iterations: int, tol: float) -> ca.Function:
    """nlpsol('ipopt') for min ½‖r(x; p)‖² (exact Hessian by AD), built once per problem."""
    x = ca.SX.sym("x", fun.size1_in(0))
    p = ca.SX.sym("p", fun.size1_in(1))
    r = fun(x, p)[0]
    opts: dict[str, Any] = {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(max_iterations),
        "ipopt.tol": float(tol),
        "ipopt.acceptable_iter": 0,
        "error_on_fail": False,
    }
    return ca.nlpsol("calib_ipopt", "ipopt", {"x": x, "p": p, "f": 0.5 * ca.dot(r, r)}, opts)


def _ipopt(
    fun: ca.Function,
    x0: Array,
    p: Array,
    lbx: Array,
    ubx: Array,
    *,
    max_iterations: int,
    tol: float,
) -> _LMOutcome:
    solver = _ipopt_solver(fun, max_iterations, tol)
    x_start = np.clip(x0, lbx, ubx)
    sol = solver(x0=x_start, p=p, lbx=lbx, ubx=ubx)
    stats = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    r, J = fun(x, p)
    status = str(stats.get("return_status", ""))
    converged = bool(stats.get("success", False)) or status in (
        "Solve_Succeeded",
        "Solved_To_Acceptable_Level",
        "Search_Direction_Becomes_Too_Small",
    )
    failed = not np.all(np.isfinite(x)) or status in (
        "Invalid_Number_Detected",
        "Error_In_Step_Computation",
    )
    iterations = int(stats.get("iter_count", 0))
    return _LMOutcome(
        x,
        np.asarray(r).ravel(),
        np.asarray(ca.densify(J)),
        iterations,
        iterations + 1,
        converged and not failed,
        failed,
        [],
    )


def _bounds(layout: _Layout, x0: Array, exit_point_bound: float) -> tuple[Array, Array]:
    """lbx, ubx: free exit-point coordinates within ± exit_point_bound of the guess, l_0 > 0,
    mass ≥ 0 (equilibrium rows), everything else free."""
    lbx = np.full(x0.size, -np.inf)
    ubx = np.full(x0.size, np.inf)
    lbx[: layout.n_a] = x0[: layout.n_a] - exit_point_bound
    ubx[: layout.n_a] = x0[: layout.n_a] + exit_point_bound
    lbx[layout.n_a : layout.n_a + layout.m] = 1e-6
    if layout.equilibrium:
        lbx[layout.size - 4] = 0.0
    return lbx, ubx


# ----------------------------------------------------------------------------------------------
# public API


def _validate_data(robot: Robot, data: CalibrationData, model: str) -> tuple[Array, Array, Array]:
    m = robot.m
    dl = np.asarray(data.delta_lengths, dtype=float)
    if dl.ndim != 2 or dl.shape[1] != m or not np.all(np.isfinite(dl)):
        raise InvalidInputError(f"expected finite shape (n, {m})", "data.delta_lengths")
    n = dl.shape[0]
    X0 = np.asarray(data.pose_guesses, dtype=float)
    if X0.shape != (n, 6) or not np.all(np.isfinite(X0)):
        raise InvalidInputError(f"expected finite shape ({n}, 6)", "data.pose_guesses")
    l0 = np.broadcast_to(np.asarray(data.initial_lengths_guess, dtype=float), (m,)).copy()
    if not np.all(np.isfinite(l0)):
        raise InvalidInputError("must be finite", "data.initial_lengths_guess")
    check_calibration_model(model)
    return dl, X0, l0


def calibrate(
    robot: Robot,
    data: CalibrationData,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    multistart: int = 1,
    *,
    equilibrium: bool = False,
    equilibrium_scale: float = 1000.0,
    known_orientations: bool = False,
    seed: int = 0,
    max_iterations: int = 500,
    xtol: float = 1e-14,
    gtol: float = 1e-18,
    ftol: float = 1e-28,
    residual_tolerance: float = 1e-9,
    encoder_noise: float = 0.0,
    noise_ftol: float = 1e-9,
    rel_tol: float = 1e-8,
    std_threshold: float = 100.0,
    solver: str = "lm",
    exit_point_bound: float = 0.5,
    ipopt_tol: float = 1e-12,
    progress: Callable[[float], None] | None = None,
) -> CalibrationResult:
    """Self-calibrate exit points, initial lengths and poses (thesis §3.3).

    Args:
        robot: anchor points b_i, pulley radii/axes (M2, M3), E S, t_0, dead lengths (M3).
        data: measurements and guesses (:class:`CalibrationData`).
        model: "M1" (point exit points), "M2" (swivel pulleys), "M3" (pulleys + elasticity,
            needs data.tensions).
        fixed: coordinate names held at their guessed values (default ``THESIS_TABLE_FIXED``).
        multistart: number of starts (the first from the guess, the others perturbed, seeded).
        equilibrium: add the static equilibrium W_II(X_j) t_j + w_g(m, s) = 0 (force sensors)
            with mass and CoM as extra unknowns; rows divided by ``equilibrium_scale`` [N].
        known_orientations: hold the pose orientations at data.pose_guesses (e.g. a levelled
            platform, inclinometer) instead of estimating them: removes 3n unknowns and the
            degeneracy of constant-orientation data sets (see the module docstring).
        max_iterations, xtol, gtol, ftol: LM's absolute stopping rules (noise-free data).
        encoder_noise σ [m]: std of the i.i.d. noise on Δl; the verdict and the noise-scaled
            stopping rule (``noise_ftol``) use it (module doc "Noise").
        residual_tolerance τ [m]: the noise floor of exact data in the verdict.
        rel_tol: relative singular-value threshold of the identifiability report.
        solver: "lm" (Levenberg–Marquardt, unbounded, the default) or "ipopt" (CasADi nlpsol
            on ½‖F‖², exact Hessian, bounds: free exit-point coordinates within
            ± ``exit_point_bound`` [m] of the guess, l_0 > 0, mass ≥ 0; needs the IPOPT plugin,
            :func:`ipopt_available`). ``ipopt_tol``: IPOPT's (scaled) NLP tolerance.
        progress: called with the fraction done (0..1) after every LM iteration (and after
            each start): the starts share [0, 1] equally (:func:`iteration_progress`).
    Straight cables: for a robot with sagging cables use
    :func:`solvers.estimation.calibrate` (it dispatches to
    :func:`solvers.estimation.calibration_sag.calibrate_sag`).

    Raises:
        InvalidInputError: bad shapes, unknown model, missing tensions, too few poses.
    """
    dl, X0, l0 = _validate_data(robot, data, model)
    if solver not in CALIBRATION_SOLVERS:
        raise InvalidInputError(
            f"unknown solver '{solver}', expected one of {CALIBRATION_SOLVERS}", "solver"
        )
    if solver == "ipopt" and not ipopt_available():
        raise UnsupportedError("this CasADi build has no IPOPT plugin", "solver")
    if not exit_point_bound > 0:
        raise InvalidInputError("must be > 0 [m]", "exit_point_bound")
    sigma = float(encoder_noise)
    if not (np.isfinite(sigma) and 0.0 <= sigma <= 1.0):
        raise InvalidInputError("must be finite and in [0, 1] [m]", "encoder_noise")
    m, n = robot.m, dl.shape[0]
    fixed_idx = parse_fixed(fixed, m)
    n_min = minimum_poses(m, len(fixed_idx), 3 if known_orientations else 6)
    if n < n_min:
        raise InvalidInputError(
            f"{n} poses given; self-calibration with m = {m} cables and {len(fixed_idx)} fixed "
            f"coordinates needs n ≥ (4m − {len(fixed_idx)})/(m − "
            f"{3 if known_orientations else 6}), i.e. at least {n_min}",
            "data.delta_lengths",
        )
    needs_t = model == "M3" or equilibrium
    if needs_t:
        if data.tensions is None:
            raise InvalidInputError(
                f"tensions are required for {model}{' with equilibrium' if equilibrium else ''}",
                "data.tensions",
            )
        t = np.asarray(data.tensions, dtype=float)
        if t.shape != (n, m) or not np.all(np.isfinite(t)):
            raise InvalidInputError(f"expected finite shape ({n}, {m})", "data.tensions")
    else:
        t = np.zeros((n, m)) if data.tensions is None else np.asarray(data.tensions, dtype=float)
    A0 = np.asarray(
        robot.exit_points if data.exit_points_guess is None else data.exit_points_guess, dtype=float
    )
    if A0.shape != (m, 3) or not np.all(np.isfinite(A0)):
        raise InvalidInputError(f"expected finite shape ({m}, 3)", "data.exit_points_guess")
    free_idx = tuple(k for k in range(3 * m) if k not in fixed_idx)
    layout = _Layout(m, n, fixed_idx, free_idx, bool(equilibrium), bool(known_orientations))
    fun = _residual_function(robot, model, layout, float(equilibrium_scale))
    a_flat = A0.ravel()
    p = np.concatenate([a_flat[list(fixed_idx)], dl.ravel(), t.ravel(), X0[:, 3:].ravel()])
    parts = [a_flat[list(free_idx)], l0, (X0[:, :3] if known_orientations else X0).ravel()]
    if equilibrium:
        mass0 = robot.platform.mass
        parts.append(np.r_[mass0, mass0 * np.asarray(robot.platform.com)])
    x0 = np.concatenate(parts)

    noise_cost = noise_ftol * sigma**2 * max(1, n * m - layout.size)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    best: _LMOutcome | None = None
    costs = []
    starts = max(1, int(multistart))
    for s in range(starts):

        def start_progress(fraction: float, s: int = s) -> None:
            if progress is not None:
                progress((s + fraction) / starts)

        xs = x0.copy()
        if s > 0:
            xs[: layout.n_a] += rng.uniform(-0.1, 0.1, layout.n_a)
            xs[layout.n_a : layout.n_a + m] += rng.uniform(-0.2, 0.2, m)
            pd = layout.pose_dofs
            pos = layout.n_a + m + np.arange(pd * n).reshape(n, pd)[:, :3].ravel()
            xs[pos] += rng.uniform(-0.1, 0.1, pos.size)
        if solver == "ipopt":
            lbx, ubx = _bounds(layout, x0, exit_point_bound)
            out = _ipopt(fun, xs, p, lbx, ubx, max_iterations=max_iterations, tol=ipopt_tol)
        else:
            out = _levenberg_marquardt(
                fun,
                xs,
                p,
                max_iterations=max_iterations,
                xtol=xtol,
                gtol=gtol,
                ftol=ftol,
                progress=start_progress,
                noise_cost=noise_cost,
            )
        start_progress(1.0)
        c = float(out.r @ out.r)
        costs.append(c)
        if best is None or c < float(best.r @ best.r) or (best.failed and not out.failed):
            best = out
    assert best is not None
    elapsed = time.perf_counter() - start

    x = best.x
    a_est = a_flat.copy()
    a_est[list(free_idx)] = x[: layout.n_a]
    l0_est = x[layout.n_a : layout.n_a + m]
    pd = layout.pose_dofs
    poses = X0.copy()
    poses[:, :pd] = x[layout.n_a + m : layout.n_a + m + pd * n].reshape(n, pd)
    r = best.r
    length_r = r[: n * m]
    residual_max = float(np.abs(r).max())
    report = identifiability(best.J, layout.names(), rel_tol=rel_tol, std_threshold=std_threshold)
    dof, std, limit = noise_test(length_r, report.rank, sigma, residual_tolerance)
    status = calibration_status(best.failed, best.converged, x, std, limit)
    mass = com = None
    if equilibrium:
        theta = x[layout.size - 4 :]
        mass = float(theta[0])
        com = theta[1:] / theta[0]
    return CalibrationResult(
        exit_points=a_est.reshape(m, 3),
        initial_lengths=l0_est.copy(),
        poses=poses.copy(),
        status=status,
        cost=float(r @ r),
        residual_max=residual_max,
        residual_rms=float(np.sqrt(np.mean(length_r**2))),
        iterations=best.iterations,
        evaluations=best.evaluations,
        first_order_optimality=float(np.abs(best.J.T @ r).max()),
        identifiability=report,
        model=model,
        fixed=tuple(fixed),
        solve_time=elapsed,
        restarts=tuple(costs),
        mass=mass,
        com=com,
        encoder_noise=sigma,
        degrees_of_freedom=dof,
        residual_std=std,
        noise_limit=limit,
    )


def calibration_status(
    failed: bool, converged: bool, x: Array, std: float, limit: float
) -> CalibrationStatus:
    """The verdict of a solution x (p,): failed (a failed step or a non-finite parameter),
    max_iterations (not converged), stationary (residual std [m] above the noise ``limit``)
    or converged."""
    if failed or not np.all(np.isfinite(x)):
        return CalibrationStatus.FAILED
    if not converged:
        return CalibrationStatus.MAX_ITERATIONS
    if not std <= limit:
        return CalibrationStatus.STATIONARY
    return CalibrationStatus.CONVERGED


def noise_test(
    length_residuals: Array, rank: int, encoder_noise: float, residual_tolerance: float
) -> tuple[int, float, float]:
    """(ν, residual_std [m], noise_limit [m]) of the verdict (module doc "Noise") for the
    length residuals (N,) [m] at a solution whose Jacobian has ``rank``."""
    dof = max(1, int(length_residuals.size) - int(rank))
    std = float(np.sqrt(float(length_residuals @ length_residuals) / dof))
    kappa = float(np.sqrt(1.0 + 4.0 * np.sqrt(2.0 / dof)))
    return dof, std, kappa * float(np.hypot(encoder_noise, residual_tolerance))


def identifiability(
    J: Array,
    names: Sequence[str],
    *,
    rel_tol: float = 1e-8,
    std_threshold: float = 100.0,
    participation: float = 0.2,
) -> IdentifiabilityReport:
    """Identifiability of the parameters from the Jacobian J (N, p) at the solution."""
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    smax = float(s[0]) if s.size else 0.0
    keep = s > rel_tol * smax
    rank = int(keep.sum())
    null = Vt[~keep].T
    inv_s2 = np.where(keep, 1.0 / np.where(keep, s, 1.0) ** 2, 0.0)
    std = np.sqrt(np.einsum("kp,k->p", Vt**2, inv_s2))
    std = np.where(np.abs(null).max(axis=1, initial=0.0) > participation, np.inf, std)
    poor = tuple(
        nm for nm, sd in zip(names, std, strict=True) if not np.isfinite(sd) or sd > std_threshold
    )
    cond = float(smax / s[-1]) if s.size and s[-1] > 0 else float("inf")
    return IdentifiabilityReport(
        singular_values=s,
        condition_number=cond,
        rank=rank,
        null_directions=null,
        std_per_unit_noise=std,
        poorly_determined=poor,
        parameter_names=tuple(names),
    )


__all__ = [
    "CALIBRATION_MODELS",
    "CALIBRATION_SOLVERS",
    "DEFAULT_FIXED",
    "THESIS_TABLE_FIXED",
    "THESIS_TEXT_FIXED",
    "CalibrationData",
    "CalibrationModel",
    "CalibrationResult",
    "CalibrationStatus",
    "IdentifiabilityReport",
    "calibrate",
    "check_calibration_model",
    "geometric_model",
    "identifiability",
    "ipopt_available",
    "minimum_poses",
    "noise_test",
    "parse_fixed",
]
