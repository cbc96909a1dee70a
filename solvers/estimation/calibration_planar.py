"""Self-calibration of a planar robot: exit points in its plane, initial lengths, poses (x, y, θ).

A planar robot's cables lie in its plane z = z0 (``models.robot``): the cable lengths are

    l_ij = ‖a_i − p_j − R_z(θ_j) b_i‖,   a_i = (a_x, a_y) in the plane, p_j = (x_j, y_j),

so the unknowns are x = [free in-plane exit-point coordinates (2m − k), l_0 (m), poses
(x, y, θ)_j (3n)] and the data the encoder changes Δl_ij = l_ij − l_i1 (residuals
f_ij = l_ij − (l_0,i + Δl_ij), model M1 of the spatial calibration restricted to the plane).
The gauge is the plane's three rigid motions (two translations, the rotation about the normal):
k = 3 fixed coordinates, by default A1x, A1y, A2y (:data:`PLANAR_FIXED`). Counting:
m n ≥ 3m − k + 3n, i.e. n ≥ (3m − k)/(m − 3): 9 poses for planar4 (m = 4), 5 for m = 5.

What a planar robot cannot identify (:data:`NOT_IDENTIFIABLE`, named in every report): the
exit points' height A_iz (every cable lies in the plane: it is the plane's z0 by definition),
and the poses' z, φx, φy (not motions of the platform). They keep their given values.

Solver and reports are the spatial calibration's: Levenberg–Marquardt on the CasADi residual
and its exact Jacobian (:func:`solvers.estimation.calibration._levenberg_marquardt`), the SVD
identifiability report and the χ² noise verdict (:func:`~.calibration.noise_test`). The
expected accuracy of a pose set is σ · sqrt(diag((JᵀJ)⁺)) at the nominal parameters
(:func:`planar_expected_accuracy`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import on_plane
from models.robot import Robot
from solvers.estimation.calibration import (
    CalibrationData,
    CalibrationResult,
    IdentifiabilityReport,
    _levenberg_marquardt,
    calibration_status,
    identifiability,
    noise_test,
)

Array = npt.NDArray[np.float64]

#: the default gauge: A1 and the y of A2 fixed (removes the plane's three rigid motions)
PLANAR_FIXED: tuple[str, ...] = ("A1x", "A1y", "A2y")
_AXES = "xy"


def not_identifiable(m: int) -> tuple[str, ...]:
    """Names of what a planar robot's calibration cannot identify (module doc)."""
    return (*(f"A{i + 1}z" for i in range(m)), "pose z", "pose φx", "pose φy")


def planar_minimum_poses(m: int, n_fixed: int = 3) -> int:
    """Smallest n with m n ≥ 3m − k + 3n (module doc): 9 for m = 4, k = 3."""
    if m <= 3:
        raise InvalidInputError(f"self-calibration needs m > 3 cables, got {m}", "robot")
    return int(np.ceil((3 * m - n_fixed) / (m - 3) - 1e-12))


def _parse_fixed(fixed: Sequence[str], m: int) -> tuple[int, ...]:
    out = []
    for name in fixed:
        if len(name) < 3 or name[0] != "A" or name[-1] not in _AXES or not name[1:-1].isdigit():
            raise InvalidInputError(
                f"bad in-plane coordinate name '{name}', expected like "
                "'A2x' or 'A2y' (a planar robot's exit points have no "
                "free z)",
                "fixed",
            )
        i = int(name[1:-1]) - 1
        if not 0 <= i < m:
            raise InvalidInputError(f"cable index in '{name}' out of range 1..{m}", "fixed")
        out.append(2 * i + _AXES.index(name[-1]))
    if len(set(out)) != 3:
        raise InvalidInputError(
            "a planar calibration fixes exactly 3 distinct in-plane "
            "coordinates (the plane's rigid motions)",
            "fixed",
        )
    return tuple(out)


@dataclass(frozen=True)
class _PlanarLayout:
    m: int
    n: int
    fixed: tuple[int, ...]
    free: tuple[int, ...]

    @property
    def n_a(self) -> int:
        return len(self.free)

    @property
    def size(self) -> int:
        return self.n_a + self.m + 3 * self.n

    def names(self) -> list[str]:
        a = [f"A{k // 2 + 1}{_AXES[k % 2]}" for k in self.free]
        return [
            *a,
            *(f"l0_{i + 1}" for i in range(self.m)),
            *(f"X{j + 1}_{c}" for j in range(self.n) for c in ("x", "y", "theta")),
        ]


def _residual_function(robot: Robot, layout: _PlanarLayout) -> ca.Function:
    """F(x, p) -> (r, J) with p = [fixed coordinates (3), Δl (n m)]."""
    m, n = layout.m, layout.n
    x = ca.SX.sym("x", layout.size)
    p = ca.SX.sym("p", len(layout.fixed) + n * m)
    a: list[ca.SX] = [ca.SX(0)] * (2 * m)
    for j, k in enumerate(layout.free):
        a[k] = x[j]
    for j, k in enumerate(layout.fixed):
        a[k] = p[j]
    l0 = x[layout.n_a : layout.n_a + m]
    B = np.asarray(robot.anchor_points, dtype=float)[:, :2]
    res = []
    for j in range(n):
        k0 = layout.n_a + m + 3 * j
        px, py, th = x[k0], x[k0 + 1], x[k0 + 2]
        c, s = ca.cos(th), ca.sin(th)
        dl = p[len(layout.fixed) + j * m : len(layout.fixed) + (j + 1) * m]
        for i in range(m):
            vx = a[2 * i] - px - (c * B[i, 0] - s * B[i, 1])
            vy = a[2 * i + 1] - py - (s * B[i, 0] + c * B[i, 1])
            res.append(ca.sqrt(vx * vx + vy * vy) - (l0[i] + dl[i]))
    r = ca.vertcat(*res)
    return ca.Function("calib_planar", [x, p], [r, ca.jacobian(r, x)])


def _check_robot(robot: Robot) -> None:
    if not robot.planar:
        raise UnsupportedError(
            "the planar calibration serves planar robots; spatial robots "
            "and point masses use solvers.estimation.calibrate",
            "robot",
        )


def _start_progress(
    progress: Callable[[float], None] | None, start: int, starts: int
) -> Callable[[float], None] | None:
    """The progress of start ``start`` of ``starts`` (they share [0, 1] equally)."""
    if progress is None:
        return None
    report = progress

    def each(fraction: float) -> None:
        report((start + fraction) / starts)

    return each


def calibrate_planar(
    robot: Robot,
    data: CalibrationData,
    fixed: Sequence[str] = PLANAR_FIXED,
    *,
    multistart: int = 1,
    seed: int = 0,
    encoder_noise: float = 0.0,
    max_iterations: int = 500,
    residual_tolerance: float = 1e-9,
    noise_ftol: float = 1e-9,
    rel_tol: float = 1e-8,
    std_threshold: float = 100.0,
    progress: Callable[[float], None] | None = None,
) -> CalibrationResult:
    """Self-calibrate a planar robot (module doc); data as for the spatial calibration with
    poses (n, 6) on the plane and exit-point guesses (m, 3) whose z is kept.

    Returns a :class:`~.calibration.CalibrationResult` (model "M1") whose identifiability report
    names the in-plane parameters and whose ``not_identifiable`` lists what a planar robot
    cannot identify. Raises InvalidInputError for bad shapes, off-plane poses, too few poses.
    """
    _check_robot(robot)
    m = robot.m
    dl = np.asarray(data.delta_lengths, dtype=float)
    X0 = np.asarray(data.pose_guesses, dtype=float)
    n = X0.shape[0] if X0.ndim == 2 else 0
    if X0.shape != (n, 6) or not np.all(np.isfinite(X0)):
        raise InvalidInputError("expected finite shape (n, 6)", "data.pose_guesses")
    on_plane(robot, X0, "data.pose_guesses")
    if dl.shape != (n, m) or not np.all(np.isfinite(dl)):
        raise InvalidInputError(f"expected finite shape ({n}, {m})", "data.delta_lengths")
    l0 = np.asarray(data.initial_lengths_guess, dtype=float)
    if l0.shape != (m,) or not np.all(np.isfinite(l0)):
        raise InvalidInputError(f"expected finite shape ({m},)", "data.initial_lengths_guess")
    sigma = float(encoder_noise)
    if not (np.isfinite(sigma) and 0.0 <= sigma <= 1.0):
        raise InvalidInputError("must be finite and in [0, 1] [m]", "encoder_noise")
    fixed_idx = _parse_fixed(fixed, m)
    need = planar_minimum_poses(m, len(fixed_idx))
    if n < need:
        raise InvalidInputError(
            f"{n} poses given; a planar calibration with m = {m} cables "
            f"needs n ≥ (3m − 3)/(m − 3), i.e. at least {need}",
            "data.delta_lengths",
        )
    A0 = np.asarray(
        robot.exit_points if data.exit_points_guess is None else data.exit_points_guess, dtype=float
    )
    if A0.shape != (m, 3) or not np.all(np.isfinite(A0)):
        raise InvalidInputError(f"expected finite shape ({m}, 3)", "data.exit_points_guess")
    a_flat = A0[:, :2].ravel()
    free_idx = tuple(k for k in range(2 * m) if k not in fixed_idx)
    layout = _PlanarLayout(m, n, fixed_idx, free_idx)
    fun = _residual_function(robot, layout)
    p = np.concatenate([a_flat[list(fixed_idx)], dl.ravel()])
    x0 = np.concatenate([a_flat[list(free_idx)], l0, X0[:, [0, 1, 5]].ravel()])
    noise_cost = noise_ftol * sigma**2 * max(1, n * m - layout.size)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    best = None
    costs = []
    starts = max(1, int(multistart))
    for s in range(starts):
        xs = x0.copy()
        if s > 0:
            xs[: layout.n_a] += rng.uniform(-0.1, 0.1, layout.n_a)
            xs[layout.n_a : layout.n_a + m] += rng.uniform(-0.2, 0.2, m)
        out = _levenberg_marquardt(
            fun,
            xs,
            p,
            max_iterations=max_iterations,
            xtol=1e-14,
            gtol=1e-18,
            ftol=1e-28,
            noise_cost=noise_cost,
            progress=_start_progress(progress, s, starts),
        )
        c = float(out.r @ out.r)
        costs.append(c)
        if best is None or c < float(best.r @ best.r) or (best.failed and not out.failed):
            best = out
    assert best is not None
    x = best.x
    a_est = a_flat.copy()
    a_est[list(free_idx)] = x[: layout.n_a]
    exits = A0.copy()
    exits[:, :2] = a_est.reshape(m, 2)
    poses = X0.copy()
    poses[:, [0, 1, 5]] = x[layout.n_a + m :].reshape(n, 3)
    r = best.r
    report = identifiability(best.J, layout.names(), rel_tol=rel_tol, std_threshold=std_threshold)
    dof, std, limit = noise_test(r, report.rank, sigma, residual_tolerance)
    status = calibration_status(best.failed, best.converged, x, std, limit)
    return CalibrationResult(
        exit_points=exits,
        initial_lengths=x[layout.n_a : layout.n_a + m].copy(),
        poses=poses,
        status=status,
        cost=float(r @ r),
        residual_max=float(np.abs(r).max(initial=0.0)),
        residual_rms=float(np.sqrt(np.mean(r**2))),
        iterations=best.iterations,
        evaluations=best.evaluations,
        first_order_optimality=float(np.abs(best.J.T @ r).max()),
        identifiability=report,
        model="M1",
        fixed=tuple(fixed),
        solve_time=time.perf_counter() - start,
        restarts=tuple(costs),
        encoder_noise=sigma,
        degrees_of_freedom=dof,
        residual_std=std,
        noise_limit=limit,
        not_identifiable=not_identifiable(m),
    )


@dataclass(frozen=True, eq=False)
class PlanarAccuracy:
    """Expected accuracy of a planar calibration with a pose set.

    parameter_names (p,) (free in-plane exit coordinates, l0_i, X_j x/y/theta); std (p,)
    [m | rad] (inf: not identifiable from this pose set); exit_point_std (m, 3) [m] (0 for the
    fixed coordinates; z: None, never identifiable); initial_length_std (m,) [m];
    max_exit_point_std [m]; rank and n_parameters; poorly_determined; not_identifiable (what no
    pose set identifies on a planar robot); encoder_noise [m]; n_poses.
    """

    parameter_names: tuple[str, ...]
    std: Array
    exit_point_std: list[list[float | None]]
    initial_length_std: Array
    max_exit_point_std: float
    rank: int
    n_parameters: int
    smallest_singular_value: float
    poorly_determined: tuple[str, ...]
    not_identifiable: tuple[str, ...]
    encoder_noise: float
    n_poses: int
    report: IdentifiabilityReport


def planar_expected_accuracy(
    robot: Robot,
    poses: npt.ArrayLike,
    encoder_noise: float = 1e-4,
    *,
    fixed: Sequence[str] = PLANAR_FIXED,
    std_threshold: float = 1e-3,
) -> PlanarAccuracy:
    """σ · sqrt(diag((JᵀJ)⁺)) of every parameter at the robot's nominal geometry and these
    poses (n, 6) on the plane (the first is the reference); std_threshold [m] lists the
    poorly determined ones."""
    _check_robot(robot)
    if not (np.isfinite(encoder_noise) and encoder_noise > 0):
        raise InvalidInputError("must be finite and > 0 [m]", "encoder_noise")
    X = np.asarray(poses, dtype=float)
    if X.ndim != 2 or X.shape[1] != 6 or not np.all(np.isfinite(X)):
        raise InvalidInputError("expected finite shape (n, 6)", "poses")
    on_plane(robot, X, "poses")
    m, n = robot.m, X.shape[0]
    fixed_idx = _parse_fixed(fixed, m)
    need = planar_minimum_poses(m, len(fixed_idx))
    if n < need:
        raise InvalidInputError(
            f"{n} poses < {need} needed for {m} cables (planar, "
            f"{len(fixed_idx)} fixed coordinates)",
            "poses",
        )
    free_idx = tuple(k for k in range(2 * m) if k not in fixed_idx)
    layout = _PlanarLayout(m, n, fixed_idx, free_idx)
    fun = _residual_function(robot, layout)
    a_flat = np.asarray(robot.exit_points, dtype=float)[:, :2].ravel()
    c, s = np.cos(X[:, 5]), np.sin(X[:, 5])
    B = np.asarray(robot.anchor_points, dtype=float)[:, :2]
    lengths = np.linalg.norm(
        a_flat.reshape(m, 2)[None]
        - X[:, None, :2]
        - np.stack(
            [
                c[:, None] * B[:, 0] - s[:, None] * B[:, 1],
                s[:, None] * B[:, 0] + c[:, None] * B[:, 1],
            ],
            axis=-1,
        ),
        axis=-1,
    )
    dl = lengths - lengths[0]
    x = np.concatenate([a_flat[list(free_idx)], lengths[0], X[:, [0, 1, 5]].ravel()])
    p = np.concatenate([a_flat[list(fixed_idx)], dl.ravel()])
    J = np.asarray(fun(x, p)[1], dtype=float)
    report = identifiability(J, layout.names(), std_threshold=std_threshold / encoder_noise)
    std = report.std_per_unit_noise * encoder_noise
    exit_std: list[list[float | None]] = [[0.0, 0.0, None] for _ in range(m)]
    for j, k in enumerate(free_idx):
        exit_std[k // 2][k % 2] = float(std[j])
    l_std = std[layout.n_a : layout.n_a + m]
    finite = [v for row in exit_std for v in row[:2] if v is not None]
    s_min = float(report.singular_values[report.rank - 1]) if report.rank else 0.0
    return PlanarAccuracy(
        parameter_names=tuple(layout.names()),
        std=std,
        exit_point_std=exit_std,
        initial_length_std=l_std,
        max_exit_point_std=float(max(finite, default=0.0)),
        rank=report.rank,
        n_parameters=layout.size,
        smallest_singular_value=s_min,
        poorly_determined=report.poorly_determined,
        not_identifiable=not_identifiable(m),
        encoder_noise=float(encoder_noise),
        n_poses=n,
        report=report,
    )


def simulate_planar_data(
    robot: Robot, poses: npt.ArrayLike, *, encoder_noise: float = 0.0, seed: int = 0
) -> tuple[Array, Array]:
    """(Δl (n, m), true lengths at pose 1 (m,)) of the robot's nominal geometry at poses
    (n, 6), with i.i.d. Gaussian encoder noise on poses 2…n [m] (seeded)."""
    _check_robot(robot)
    X = np.asarray(poses, dtype=float)
    m = robot.m
    c, s = np.cos(X[:, 5]), np.sin(X[:, 5])
    A = np.asarray(robot.exit_points, dtype=float)[:, :2]
    B = np.asarray(robot.anchor_points, dtype=float)[:, :2]
    rb = np.stack(
        [c[:, None] * B[:, 0] - s[:, None] * B[:, 1], s[:, None] * B[:, 0] + c[:, None] * B[:, 1]],
        axis=-1,
    )
    lengths = np.linalg.norm(A[None] - X[:, None, :2] - rb, axis=-1)
    dl = lengths - lengths[0]
    if encoder_noise > 0:
        rng = np.random.default_rng(seed)
        dl[1:] += rng.normal(0.0, encoder_noise, (X.shape[0] - 1, m))
    return dl, lengths[0]


__all__ = [
    "PLANAR_FIXED",
    "PlanarAccuracy",
    "calibrate_planar",
    "not_identifiable",
    "planar_expected_accuracy",
    "planar_minimum_poses",
    "simulate_planar_data",
]
