"""Calibration experiment design: expected accuracy before the experiment, and a pose designer
(thesis §3.3 perspective: choose the poses so the identification Jacobian is well conditioned).

Model. The self-calibration (:mod:`solvers.estimation.calibration`) solves the unweighted least
squares min ‖F(x)‖² over x = [free exit-point coordinates, l_0 (m), poses (d per pose)] with
F_ij = l*_ij(x) − (l_0,i + Δl_ij). Near the truth the estimate is x̂ − x ≈ −(JᵀJ)⁺ Jᵀ ε with
J = ∂F/∂x and ε the encoder noise on Δl. With i.i.d. noise of std σ on every Δl_ij of the poses
j ≥ 2 and the reference pose exact (Δl_i1 = 0 by definition; ``simulate_calibration_data``
does the same), the covariance is the sandwich

    C = σ² (JᵀJ)⁺ Jᵀ D J (JᵀJ)⁺,   D = diag(0 on the reference pose's rows, 1 elsewhere),

and the expected accuracy of a parameter is √C_kk (``expected_accuracy``). Parameters in a
near-null direction of J (participation > 0.2, singular value below rel_tol · σ_max) are not
identifiable from that pose set: std = inf (e.g. with every pose at the same orientation and
the orientations unknown, the rotation/exit-point trade of docs/estimation.md).

J is block structured: the rows of pose j depend on the robot parameters θ = [A_free, l_0] and
on pose j's own d coordinates only, J_j = [J_θ,j | J_X,j] (m × (p + d)), evaluated with the
calibration's CasADi residual for one pose. The poses are nuisance parameters: the information
pose j contributes about θ is the Schur complement I_j = J_θ,jᵀ (I − J_X,j J_X,j⁺) J_θ,j, and
the information of a set is Σ_j I_j. ``design_poses`` picks poses greedily from candidates
inside the wrench-feasible workspace (static gravity of the platform, barycenter tension
distribution) maximising the D-criterion log det(Σ I_j) ("D", default) or the smallest
eigenvalue ("E", the squared smallest singular value of the reduced Jacobian), until the
requested number of poses, or until the expected exit-point std reaches a target.

Sagging cables (``cable_model: catenary``). The blocks are those of the model actually
calibrated (:mod:`solvers.estimation.calibration_sag`): the catenary measurement model's
grouped central differences (``SagProblem.blocks``) at the nominal geometry and at the
tensions the experiment would measure, the exit tensions of the sagging statics' barycenter
under the platform's weight (or ``mass``) at each pose (``design_tensions``, the data of
``simulate_sag_calibration``). The tensions are data of that model, taken as exact: the
expected accuracy is the encoder noise's. A candidate without a feasible sagging statics is
dropped; each costs one sagging statics solve, so at most ``MAX_SAG_CANDIDATES`` are kept.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError
from models.kinematics import cable_lengths, wrench_matrix
from models.robot import Robot
from solvers.estimation.calibration import (
    DEFAULT_FIXED,
    CalibrationData,
    CalibrationModel,
    _Layout,
    _residual_function,
    calibrate,
    check_calibration_model,
    geometric_model,
    minimum_poses,
    parse_fixed,
)
from solvers.estimation.calibration_sag import calibrate_sag, design_tensions, sag_pose_blocks

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Array = npt.NDArray[np.float64]

CRITERIA = ("D", "E")
_PARTICIPATION = 0.2
_REL_TOL = 1e-8
MAX_DESIGN_WORK = 400_000  # feasible candidates × poses to pick (≈ 1–2 s of greedy steps)
MAX_SAG_CANDIDATES = 300  # catenary robots: one sagging statics solve each (≈ 0.1–0.2 s)


def _check_point_mass(robot: Robot, known_orientations: bool) -> None:
    if robot.dof == 3 and not known_orientations:
        raise InvalidInputError(
            "a point-mass robot (dof 3) has no orientation to estimate: "
            "use known_orientations=true",
            "known_orientations",
        )


@dataclass(frozen=True, eq=False)
class ExpectedAccuracy:
    """Expected accuracy of a self-calibration with a given pose set and encoder noise.

    parameter_names (p,); std (p,) [m | rad] (inf: not identifiable from this pose set);
    covariance (p, p) [m², …]; exit_point_std (m, 3) [m] (0 for the fixed coordinates);
    initial_length_std (m,) [m]; max_exit_point_std [m]; rank of J and its size p;
    smallest_singular_value of the reduced (robot-parameter) information, per unit noise
    [m/m]; log_det: D-criterion log det of that information (−inf if singular);
    poorly_determined: names with std > threshold (or not identifiable); encoder_noise [m];
    n_poses; model; fixed.
    """

    parameter_names: tuple[str, ...]
    std: Array
    covariance: Array
    exit_point_std: Array
    initial_length_std: Array
    max_exit_point_std: float
    rank: int
    n_parameters: int
    smallest_singular_value: float
    log_det: float
    poorly_determined: tuple[str, ...]
    encoder_noise: float
    n_poses: int
    model: CalibrationModel
    fixed: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class PoseDesign:
    """A designed pose set: poses (n, 6) [m, rad] (the first is the reference pose);
    accuracy (ExpectedAccuracy of the set); criterion ("D" | "E") and its value after each
    added pose (n,); candidates / feasible_candidates: how many were generated / kept inside
    the wrench-feasible workspace; target_std [m] and whether it was reached."""

    poses: Array
    accuracy: ExpectedAccuracy
    criterion: str
    history: Array
    candidates: int
    feasible_candidates: int
    target_std: float | None
    target_reached: bool


def _poses(poses: npt.ArrayLike) -> Array:
    X = np.asarray(poses, dtype=float)
    if X.ndim != 2 or X.shape[1] not in (3, 6) or X.shape[0] < 1:
        raise InvalidInputError("expected poses (n, 6) or positions (n, 3)", "poses")
    if X.shape[1] == 3:
        X = np.c_[X, np.zeros((X.shape[0], 3))]
    if not np.all(np.isfinite(X)):
        raise InvalidInputError("must be finite", "poses")
    return X


def _tensions(robot: Robot, X: Array, mass: float | None) -> Array:
    """Static tensions (n, m) for M3's elongation term (closed form about the mid tension)."""
    W = wrench_matrix(robot, X, "II")
    b = dynamic_wrench(robot, X, mass=mass)
    t_c = 0.5 * (robot.t_min + robot.t_max)
    rhs = b - np.einsum("nij,j->ni", W, t_c)
    return t_c + np.einsum("nij,nj->ni", np.linalg.pinv(W), rhs)


def pose_blocks(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
    mass: float | None = None,
    tensions: npt.ArrayLike | None = None,
) -> tuple[Array, Array, tuple[str, ...]]:
    """Per-pose Jacobian blocks at the robot's nominal parameters.

    Returns (J_θ (n, m, p) w.r.t. θ = [A_free, l_0], J_X (n, m, d) w.r.t. the pose's own d
    coordinates (6, or 3 with known orientations), names of θ (p,)). A catenary robot: the
    sag calibration's blocks at ``tensions`` (n, m) [N] (default :func:`design_tensions`;
    a pose without a feasible sagging statics raises InvalidInputError naming ``poses``).
    """
    model = check_calibration_model(model)
    X = _poses(poses)
    if robot.sags:
        t = design_tensions(robot, X, model, mass) if tensions is None else np.asarray(tensions)
        bad = np.flatnonzero(~np.isfinite(t).all(axis=1))
        if bad.size:
            raise InvalidInputError(
                f"pose {int(bad[0]) + 1}: no feasible sagging statics (the tensions the "
                "experiment would measure)",
                "poses",
            )
        return sag_pose_blocks(robot, X, t, model, fixed, known_orientations)
    m = robot.m
    fixed_idx = parse_fixed(tuple(fixed), m)
    free = tuple(k for k in range(3 * m) if k not in fixed_idx)
    layout = _Layout(m, 1, fixed_idx, free, False, bool(known_orientations))
    fun = _residual_function(robot, model, layout, 1000.0)
    A = np.asarray(robot.exit_points, dtype=float).ravel()
    lengths = cable_lengths(robot, X, geometric_model(model))
    tens = _tensions(robot, X, mass) if model == "M3" else np.zeros_like(lengths)
    p_rob = len(free) + m
    d = layout.pose_dofs
    Jt = np.empty((X.shape[0], m, p_rob))
    Jx = np.empty((X.shape[0], m, d))
    for j in range(X.shape[0]):
        x = np.concatenate([A[list(free)], lengths[j], X[j, :d]])
        p = np.concatenate([A[list(fixed_idx)], np.zeros(m), tens[j], X[j, 3:]])
        _, J = fun(x, p)
        Jd = np.asarray(J.full() if hasattr(J, "full") else J, dtype=float)
        Jt[j], Jx[j] = Jd[:, :p_rob], Jd[:, p_rob:]
    names = layout.names()[:p_rob]
    return Jt, Jx, names


def reduced_information(Jt: Array, Jx: Array) -> Array:
    """I_j = J_θᵀ (I − J_X J_X⁺) J_θ (n, p, p): pose j's information about θ, its own pose
    coordinates eliminated (per unit noise variance)."""
    P = np.eye(Jt.shape[1]) - Jx @ np.linalg.pinv(Jx)
    return np.asarray(np.swapaxes(Jt, -1, -2) @ P @ Jt, dtype=float)


def _full_jacobian(Jt: Array, Jx: Array) -> Array:
    n, m, p = Jt.shape
    d = Jx.shape[2]
    J = np.zeros((n * m, p + d * n))
    for j in range(n):
        J[j * m : (j + 1) * m, :p] = Jt[j]
        J[j * m : (j + 1) * m, p + d * j : p + d * (j + 1)] = Jx[j]
    return J


def _criteria(F: Array) -> tuple[float, float]:
    """(log det, smallest eigenvalue) of a symmetric information matrix (−inf / 0 if singular)."""
    ev = np.linalg.eigvalsh(0.5 * (F + F.T))
    lo = float(ev[0])
    top = float(ev[-1]) if ev.size else 0.0
    if not lo > _REL_TOL**2 * max(top, 1e-300):
        return -math.inf, max(lo, 0.0)
    return float(np.sum(np.log(ev))), lo


def expected_accuracy(
    robot: Robot,
    poses: npt.ArrayLike,
    encoder_noise: float = 1e-4,
    *,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
    mass: float | None = None,
    std_threshold: float = 1e-3,
) -> ExpectedAccuracy:
    """Expected std of every calibration parameter for ``poses`` (n, 6) and i.i.d. encoder
    noise ``encoder_noise`` [m] on Δl (the first pose is the exact reference; module docstring).

    std_threshold [m]: parameters with a larger expected std are listed as poorly determined.
    Raises InvalidInputError for fewer poses than the counting rule needs (Eq. 3.12–3.14).
    """
    if not (math.isfinite(encoder_noise) and encoder_noise > 0):
        raise InvalidInputError("must be finite and > 0 [m]", "encoder_noise")
    _check_point_mass(robot, known_orientations)
    X = _poses(poses)
    m = robot.m
    d = 3 if known_orientations else 6
    need = minimum_poses(m, len(tuple(fixed)), d)
    if X.shape[0] < need:
        raise InvalidInputError(
            f"{X.shape[0]} poses < {need} needed for {m} cables "
            f"({len(tuple(fixed))} fixed coordinates)",
            "poses",
        )
    Jt, Jx, names_rob = pose_blocks(
        robot, X, model=model, fixed=fixed, known_orientations=known_orientations, mass=mass
    )
    return _accuracy(robot, X, Jt, Jx, names_rob, encoder_noise, model, fixed, std_threshold)


def _accuracy(
    robot: Robot,
    X: Array,
    Jt: Array,
    Jx: Array,
    names_rob: tuple[str, ...],
    encoder_noise: float,
    model: CalibrationModel,
    fixed: Sequence[str],
    std_threshold: float = 1e-3,
) -> ExpectedAccuracy:
    """:func:`expected_accuracy` from the pose blocks of ``X`` (n, 6)."""
    m = robot.m
    d = Jx.shape[2]
    J = _full_jacobian(Jt, Jx)
    if not np.all(np.isfinite(J)):
        bad = int(
            np.flatnonzero(~np.isfinite(Jt).all(axis=(1, 2)) | ~np.isfinite(Jx).all(axis=(1, 2)))[0]
        )
        raise InvalidInputError(
            f"pose {bad + 1}: the identification Jacobian is not finite (a cable of zero length?)",
            "poses",
        )
    comp = ("x", "y", "z", "phix", "phiy", "phiz")[:d]
    names = names_rob + tuple(f"X{j + 1}_{c}" for j in range(X.shape[0]) for c in comp)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > _REL_TOL * float(s[0])
    inv_s = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    Jpinv = (Vt.T * inv_s) @ U.T  # (p, N)
    Dm = np.ones(J.shape[0])
    Dm[:m] = 0.0  # the reference pose's rows are exact
    A = Jpinv * Dm
    cov = encoder_noise**2 * (A @ Jpinv.T)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    null = Vt[~keep].T
    unident = np.abs(null).max(axis=1, initial=0.0) > _PARTICIPATION
    std = np.where(unident, np.inf, std)
    fixed_idx = parse_fixed(tuple(fixed), m)
    free = [k for k in range(3 * m) if k not in fixed_idx]
    a_std = np.zeros(3 * m)
    a_std[free] = std[: len(free)]
    l_std = std[len(free) : len(free) + m]
    F = reduced_information(Jt, Jx)[1:].sum(axis=0)  # reference pose: no noise, no info term
    logdet, lam = _criteria(F)
    poor = tuple(nm for nm, sd in zip(names, std, strict=True) if not sd <= std_threshold)
    return ExpectedAccuracy(
        parameter_names=names,
        std=std,
        covariance=cov,
        exit_point_std=a_std.reshape(m, 3),
        initial_length_std=l_std,
        max_exit_point_std=float(a_std.max()),
        rank=int(keep.sum()),
        n_parameters=int(J.shape[1]),
        smallest_singular_value=math.sqrt(lam),
        log_det=logdet,
        poorly_determined=poor,
        encoder_noise=float(encoder_noise),
        n_poses=int(X.shape[0]),
        model=model,
        fixed=tuple(fixed),
    )


def candidate_poses(
    robot: Robot,
    *,
    grid: int = 6,
    tilt: float | Sequence[float] = (0.15, 0.3, 0.5),
    margin: float = 0.15,
    mass: float | None = None,
    model: CalibrationModel = "M1",
) -> tuple[Array, int]:
    """Candidate poses inside the wrench-feasible workspace, and how many were generated.

    Positions on a grid³ over the frame box shrunk by ``margin`` [m] on every side (the lower
    z bound at 10 % of the height), orientations {0, ±tilt about x, ±tilt about y, ±tilt about
    z} [rad] for every tilt magnitude given; kept if the static gravity wrench of ``mass``
    (default the platform's) has a tension distribution within [t_min, t_max] (barycenter /
    LP max-margin, as along paths).
    """
    from solvers.trajectory._physics import distribute_batch_detailed  # noqa: PLC0415 - loads numba, ruckig on first use

    box = np.asarray(robot.frame_box, dtype=float)
    if not np.all(box[1] > box[0]):
        box = np.array([robot.exit_points.min(axis=0), robot.exit_points.max(axis=0)])
    lo = box[0] + margin
    hi = box[1] - margin
    lo[2] = max(lo[2], box[0, 2] + 0.1 * (box[1, 2] - box[0, 2]))
    axes = [np.linspace(lo[k], hi[k], grid) for k in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    orient = [np.zeros(3)]
    for mag in np.atleast_1d(np.asarray(tilt, dtype=float)).tolist():
        if not (math.isfinite(mag) and 0.0 <= mag <= math.pi / 2):
            raise InvalidInputError("tilts must lie in [0, π/2] rad", "tilt")
        if mag == 0.0:
            continue
        for k in range(3):
            for sgn in (1.0, -1.0):
                o = np.zeros(3)
                o[k] = sgn * mag
                orient.append(o)
    X = np.concatenate([np.c_[P, np.tile(o, (P.shape[0], 1))] for o in orient])
    W = wrench_matrix(robot, X, geometric_model(model))
    b = dynamic_wrench(robot, X, mass=mass)
    _, status, margin_t, _, _ = distribute_batch_detailed(robot, W, b)
    ok = (status == 0) & np.isfinite(margin_t)
    return X[ok], int(X.shape[0])


def design_poses(
    robot: Robot,
    n_poses: int | None = None,
    *,
    encoder_noise: float = 1e-4,
    target_std: float | None = None,
    max_poses: int = 60,
    criterion: str = "D",
    candidates: npt.ArrayLike | None = None,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
    mass: float | None = None,
    grid: int = 6,
    tilt: float | Sequence[float] = (0.15, 0.3, 0.5),
) -> PoseDesign:
    """Greedy D- (or E-) optimal pose set inside the wrench-feasible workspace.

    Either ``n_poses`` (exactly that many) or ``target_std`` [m] (add poses until the expected
    largest exit-point std ≤ target, at most ``max_poses``), or both (n_poses is then the
    minimum). The first pose (the reference, no information of its own) is the feasible
    candidate closest to the workspace centre. ``candidates`` (k, 6): your own candidate poses
    instead of :func:`candidate_poses` (grid, tilt); they are filtered the same way.
    """
    model = check_calibration_model(model)
    if criterion not in CRITERIA:
        raise InvalidInputError(f"expected one of {CRITERIA}", "criterion")
    if n_poses is None and target_std is None:
        raise InvalidInputError("give n_poses or target_std", "n_poses")
    if target_std is not None and not (math.isfinite(target_std) and target_std > 0):
        raise InvalidInputError("must be finite and > 0 [m]", "target_std")
    if not (math.isfinite(encoder_noise) and encoder_noise > 0):
        raise InvalidInputError("must be finite and > 0 [m]", "encoder_noise")
    _check_point_mass(robot, known_orientations)
    if robot.dof == 3:
        tilt = 0.0  # orientations do not matter for a point mass
    d = 3 if known_orientations else 6
    need = minimum_poses(robot.m, len(tuple(fixed)), d)
    if n_poses is not None and not need <= int(n_poses) <= 500:
        raise InvalidInputError(
            f"must be in [{need}, 500] (counting rule, Eq. 3.12–3.14)", "n_poses"
        )
    if not need <= max_poses <= 500:
        raise InvalidInputError(f"must be in [{need}, 500]", "max_poses")
    if candidates is None:
        cand, generated = candidate_poses(robot, grid=grid, tilt=tilt, mass=mass, model=model)
    else:
        given = _poses(candidates)
        cand, generated = _filter_feasible(robot, given, mass, model), int(given.shape[0])
    if cand.shape[0] < need:
        raise InvalidInputError(
            f"only {cand.shape[0]} wrench-feasible candidates, {need} needed", "candidates"
        )
    if n_poses is not None and cand.shape[0] < int(n_poses):
        raise InvalidInputError(
            f"only {cand.shape[0]} wrench-feasible candidates for "
            f"{n_poses} poses: refine the grid or lower the tilt",
            "n_poses",
        )
    work = cand.shape[0] * (max(max_poses, need) if target_std is not None else int(n_poses or 0))
    if work > MAX_DESIGN_WORK:
        raise InvalidInputError(
            f"{cand.shape[0]} candidates × {work // cand.shape[0]} poses "
            f"exceeds {MAX_DESIGN_WORK}: reduce grid, tilts or poses",
            "grid",
        )
    tens = None
    if robot.sags:
        if cand.shape[0] > MAX_SAG_CANDIDATES:
            raise InvalidInputError(
                f"{cand.shape[0]} wrench-feasible candidates > {MAX_SAG_CANDIDATES} for "
                "catenary cables (one sagging statics each): reduce grid or tilts, or give "
                "candidates",
                "grid" if candidates is None else "candidates",
            )
        tens = design_tensions(robot, cand, model, mass)
        ok = np.isfinite(tens).all(axis=1)
        cand, tens = cand[ok], tens[ok]
        if cand.shape[0] < max(need, int(n_poses or 0)):
            raise InvalidInputError(
                f"only {cand.shape[0]} candidates with a feasible sagging statics, "
                f"{max(need, int(n_poses or 0))} needed",
                "candidates",
            )
    Jt, Jx, names_rob = pose_blocks(
        robot,
        cand,
        model=model,
        fixed=fixed,
        known_orientations=known_orientations,
        mass=mass,
        tensions=tens,
    )
    if not (np.all(np.isfinite(Jt)) and np.all(np.isfinite(Jx))):
        good = np.isfinite(Jt).all(axis=(1, 2)) & np.isfinite(Jx).all(axis=(1, 2))
        cand, Jt, Jx = cand[good], Jt[good], Jx[good]
    info = reduced_information(Jt, Jx)
    centre = cand[:, :3].mean(axis=0)
    ref = int(
        np.argmin(np.linalg.norm(cand[:, :3] - centre, axis=1) + np.abs(cand[:, 3:]).sum(axis=1))
    )
    chosen = [ref]
    p_rob = int(info.shape[1])
    F = np.zeros((p_rob, p_rob))
    scale = float(np.trace(info.mean(axis=0))) / p_rob
    reg = 1e-9 * max(scale, 1e-300) * np.eye(p_rob)
    history = [-math.inf if criterion == "D" else 0.0]
    n_min = need if n_poses is None else int(n_poses)
    n_max = n_min if target_std is None else max(max_poses, n_min)
    available = np.ones(cand.shape[0], dtype=bool)
    available[ref] = False
    reached = False
    while len(chosen) < n_max and available.any():
        idx = np.flatnonzero(available)
        Fc = F[None] + info[idx] + reg[None]
        ev = np.linalg.eigvalsh(0.5 * (Fc + np.swapaxes(Fc, -1, -2)))
        score = np.log(np.maximum(ev, 1e-300)).sum(axis=1) if criterion == "D" else ev[:, 0]
        k = int(idx[int(np.argmax(score))])
        chosen.append(k)
        available[k] = False
        F = F + info[k]
        logdet, lam = _criteria(F)
        history.append(logdet if criterion == "D" else lam)
        if target_std is not None and len(chosen) >= n_min:
            cov = encoder_noise**2 * np.linalg.pinv(F)
            n_a = 3 * robot.m - len(tuple(fixed))
            a_std = np.sqrt(np.maximum(np.diag(cov)[:n_a], 0.0))
            if np.isfinite(logdet) and float(a_std.max()) <= target_std:
                reached = True
                break
    poses = cand[chosen]
    acc = _accuracy(robot, poses, Jt[chosen], Jx[chosen], names_rob, encoder_noise, model, fixed)
    if target_std is not None:
        reached = acc.max_exit_point_std <= target_std
    return PoseDesign(
        poses=poses,
        accuracy=acc,
        criterion=criterion,
        history=np.array(history),
        candidates=generated,
        feasible_candidates=int(cand.shape[0]),
        target_std=target_std,
        target_reached=reached,
    )


def monte_carlo_accuracy(
    robot: Robot,
    poses: npt.ArrayLike,
    encoder_noise: float = 1e-4,
    *,
    runs: int = 200,
    seed: int = 0,
    guess_error: float = 0.01,
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
) -> Array:
    """Spread (std over ``runs`` seeded M1 self-calibrations) of every exit-point coordinate
    (m, 3) [m] for ``poses`` and i.i.d. encoder noise on Δl (reference pose exact, as in
    ``simulate_calibration_data``); guesses: truth + N(0, guess_error) on the free exit-point
    coordinates, l_0 and the poses. The check of :func:`expected_accuracy`."""

    X = _poses(poses)
    L = cable_lengths(robot, X, "I")
    idx = list(parse_fixed(tuple(fixed), robot.m))
    truth = np.asarray(robot.exit_points, dtype=float)
    rng = np.random.default_rng(seed)
    est = []
    for _ in range(int(runs)):
        dl = L - L[0] + rng.normal(0.0, encoder_noise, L.shape)
        dl[0] = 0.0
        A0 = truth + rng.normal(0.0, guess_error, truth.shape)
        A0.ravel()[idx] = truth.ravel()[idx]
        Xg = X + rng.normal(0.0, guess_error, X.shape)
        if known_orientations:
            Xg[:, 3:] = X[:, 3:]
        data = CalibrationData(
            delta_lengths=dl,
            pose_guesses=Xg,
            initial_lengths_guess=L[0] + rng.normal(0, guess_error, robot.m),
            exit_points_guess=A0,
        )
        est.append(
            calibrate(
                robot, data, "M1", fixed=tuple(fixed), known_orientations=known_orientations
            ).exit_points
        )
    return np.asarray(np.std(np.asarray(est), axis=0, ddof=1), dtype=float)


def monte_carlo_sag_errors(
    robot: Robot,
    poses: npt.ArrayLike,
    encoder_noise: float = 1e-4,
    *,
    runs: int = 20,
    seed: int = 0,
    model: CalibrationModel = "M1",
    fixed: Sequence[str] = DEFAULT_FIXED,
    known_orientations: bool = False,
) -> Array:
    """Exit-point errors (runs, m, 3) [m] of ``runs`` seeded catenary self-calibrations
    (:func:`~solvers.estimation.calibration_sag.calibrate_sag`) of data simulated with the
    sagging statics (:func:`~solvers.estimation.sag_sim.simulate_sag_calibration`: barycenter
    tensions, encoder noise on Δl off the reference pose, perturbed guesses): the check of
    :func:`expected_accuracy` for a catenary robot (0 on the fixed coordinates)."""
    from solvers.estimation.sag_sim import simulate_sag_calibration  # noqa: PLC0415 - avoids loading the payload estimators here

    X = _poses(poses)
    out = np.empty((int(runs), robot.m, 3))
    for k in range(int(runs)):
        sim = simulate_sag_calibration(
            robot, X, model, fixed=tuple(fixed), seed=seed + k, encoder_noise=encoder_noise
        )
        res = calibrate_sag(
            robot,
            sim.data,
            model,
            tuple(fixed),
            known_orientations=known_orientations,
            encoder_noise=encoder_noise,
        )
        out[k] = res.exit_points - sim.true_exit_points
    return out


def _filter_feasible(robot: Robot, X: Array, mass: float | None, model: CalibrationModel) -> Array:
    from solvers.trajectory._physics import distribute_batch_detailed  # noqa: PLC0415 - loads numba, ruckig on first use

    W = wrench_matrix(robot, X, geometric_model(model))
    b = dynamic_wrench(robot, X, mass=mass)
    _, status, _, _, _ = distribute_batch_detailed(robot, W, b)
    return X[status == 0]


def design_figure(robot: Robot, design: PoseDesign) -> Figure:
    """matplotlib Figure (Agg, no pyplot): the designed poses in the frame (top and side views,
    tilted poses marked) and the expected std of every exit-point coordinate [mm]."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 - optional or heavy, loaded on first use
    from matplotlib.figure import Figure  # noqa: PLC0415 - optional or heavy, loaded on first use

    fig = Figure(figsize=(12, 4.2))
    FigureCanvasAgg(fig)
    X = design.poses
    tilted = np.abs(X[:, 3:]).max(axis=1) > 1e-9
    A = np.asarray(robot.exit_points)
    for k, (i, j, lab) in enumerate(((0, 1, "top view (x, y)"), (0, 2, "side view (x, z)"))):
        ax = fig.add_subplot(1, 3, k + 1)
        ax.scatter(A[:, i], A[:, j], marker="^", c="k", label="exit points")
        ax.scatter(X[~tilted, i], X[~tilted, j], c="tab:blue", label="level poses")
        ax.scatter(X[tilted, i], X[tilted, j], c="tab:orange", label="tilted poses")
        ax.scatter(X[:1, i], X[:1, j], marker="*", s=160, c="tab:red", label="reference")
        ax.set_title(lab)
        ax.set_xlabel("xyz"[i] + " [m]")
        ax.set_ylabel("xyz"[j] + " [m]")
        ax.set_aspect("equal")
        if k == 0:
            ax.legend(fontsize=7, loc="upper right")
    ax = fig.add_subplot(1, 3, 3)
    s = design.accuracy.exit_point_std * 1e3
    m = s.shape[0]
    for c, col in enumerate(("tab:blue", "tab:green", "tab:purple")):
        vals = np.where(np.isfinite(s[:, c]), s[:, c], np.nan)
        ax.bar(np.arange(m) + 1 + (c - 1) * 0.27, vals, width=0.27, color=col, label="xyz"[c])
    ax.set_xlabel("exit point")
    ax.set_ylabel("expected std [mm]")
    ax.set_title(
        f"{design.accuracy.n_poses} poses, σ_enc = "
        f"{design.accuracy.encoder_noise * 1e3:g} mm ({design.criterion}-optimal)"
    )
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def design_png(robot: Robot, design: PoseDesign) -> bytes:
    """The :func:`design_figure` as PNG bytes."""

    fig = design_figure(robot, design)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


__all__ = [
    "CRITERIA",
    "ExpectedAccuracy",
    "PoseDesign",
    "candidate_poses",
    "design_figure",
    "design_png",
    "design_poses",
    "expected_accuracy",
    "monte_carlo_accuracy",
    "monte_carlo_sag_errors",
    "pose_blocks",
    "reduced_information",
]
