"""Payload mass and centre-of-mass estimation from cable tensions (thesis §2.7, Eq. 2.56–2.57).

With gravity the only external wrench, static equilibrium W t + w_g = 0 gives

    w_g(m, s) = [m a ; (R h) × a],   a = g = [0, 0, −9.81],   h = m s  (s: CoM in F_p),

which is *linear* in θ = [m, h_x, h_y, h_z]: w_g = G(R, a) θ. So each sample gives six linear
equations G θ = y with y = −W t (W from the desired or estimated pose, model I or II), solved as
a generalised least-squares problem weighted by the tension-noise covariance
Σ_y = W diag(σ_t²) Wᵀ. The estimator accumulates the information H = Σ Gᵀ Σ_y⁻¹ G and
f = Σ Gᵀ Σ_y⁻¹ y (per sample, over a window, or recursively with a forgetting factor) and solves a
4×4 system; the covariance of θ is H⁻¹ (known σ_t) or σ̂² H⁻¹ with σ̂² from the residuals.

Optional inertial compensation with the desired acceleration [a_P, α] (N, 6) of P: the force rows
become m (g − a_P) − α × (R h) and the moment rows (R h) × (g − a_P) − I_P α, with I_P = R I_c Rᵀ
from the robot's nominal platform inertia (parallel-axis term and velocity terms neglected).

Observability: without roll/pitch, R h × a does not involve the vertical component of R h, so
z_G (more generally the CoM component along the vertical seen in F_p) is unobservable. The
estimator detects the null space of H, keeps the unobservable part at the prior (the robot's
nominal CoM) and reports those components as UNOBSERVABLE (std = inf).

Bounds: m ≥ ``min_mass`` and the CoM inside the platform box |s_k| ≤ box_k, i.e. the linear
constraints −box_k m ≤ h_k ≤ box_k m. When the unconstrained estimate violates them, the
bounded convex QP in θ is solved with CasADi (qpOASES), built once and reused.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from models.drives import friction_torque, motor_velocities, torque_to_tension
from models.errors import InvalidInputError
from models.kinematics import as_poses, wrench_matrix
from models.robot import GRAVITY, Robot
from models.rotation import euler_xyz_to_matrix, skew
from solvers.estimation.casadi_models import (
    check_model,
    geometry_sym,
    rotation_xyz,
    wrench_function,
)

Array = npt.NDArray[np.float64]

_GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])
_OBS_TOL = 1e-10  # relative eigenvalue threshold of H for the observable subspace
_COMPONENT_TOL = 1e-6  # a component is unobservable if the null space has more than this on it


class PayloadStatus(enum.Enum):
    """Outcome of a payload estimate."""

    OK = "ok"  # unconstrained estimate, every CoM component observable
    PARTIALLY_OBSERVABLE = "partially_observable"  # some CoM component kept at the prior
    BOUNDS_ACTIVE = "bounds_active"  # the bounded QP moved the estimate onto a bound
    NO_DATA = "no_data"  # no information yet (recursive estimator before its first sample)
    SOLVER_FAILED = "solver_failed"  # the bounded QP did not converge (unconstrained kept)


class Observability(enum.Enum):
    """Per-component observability of the CoM."""

    OBSERVABLE = "observable"
    UNOBSERVABLE = "unobservable"


@dataclass(frozen=True, eq=False)
class PayloadEstimate:
    """Estimated total mass and CoM of platform + payload.

    mass [kg]; com (3,) in F_p [m]; std_mass [kg]; std_com (3,) [m] (inf where unobservable);
    covariance (4, 4) of [mass, com_x, com_y, com_z] (delta method from θ = [m, m s]);
    observable (3,) bool and com_status per CoM component; status; residual = ‖G θ − y‖_∞ over
    the samples [N, N·m] (the equilibrium mismatch left, model errors show up here); sigma the
    tension-noise scale used (given or estimated from the residuals) [N]; samples (effective
    number for the recursive estimator).
    """

    mass: float
    com: Array
    std_mass: float
    std_com: Array
    covariance: Array
    observable: Array
    com_status: tuple[Observability, Observability, Observability]
    status: PayloadStatus
    residual: float
    sigma: float
    samples: float


@dataclass(frozen=True, eq=False)
class PayloadSeries:
    """Per-sample or sliding-window estimates along a trajectory (N samples).

    mass (N,), com (N, 3), std_mass (N,), std_com (N, 3), observable (N, 3) bool,
    status (N,) tuple of PayloadStatus; window: samples per estimate (1 = per sample).
    """

    mass: Array
    com: Array
    std_mass: Array
    std_com: Array
    observable: Array
    status: tuple[PayloadStatus, ...]
    window: int


# ----------------------------------------------------------------------------------------------
# regression pieces


def regressor(rotation: Array, lin_acc: Array | None = None, ang_acc: Array | None = None) -> Array:
    """G (..., 6, 4) with w_g-like wrench = G θ, θ = [m, h] (h = m s in F_p).

    rotation (..., 3, 3); lin_acc a_P (..., 3) [m/s²] and ang_acc α (..., 3) [rad/s²] optional.
    """
    R = np.asarray(rotation, dtype=float)
    batch = R.shape[:-2]
    a = np.broadcast_to(_GRAVITY_VECTOR, batch + (3,)).copy()
    if lin_acc is not None:
        a = a - lin_acc
    G = np.zeros(batch + (6, 4))
    G[..., :3, 0] = a
    G[..., 3:, 1:] = -skew(a) @ R
    if ang_acc is not None:
        G[..., :3, 1:] = -skew(ang_acc) @ R
    return G


def _validate(robot: Robot, poses: npt.ArrayLike, tensions: npt.ArrayLike) -> tuple[Array, Array]:
    X = as_poses(poses, "poses")
    t = np.asarray(tensions, dtype=float)
    X2 = X.reshape(-1, 6)
    t2 = t.reshape(-1, t.shape[-1]) if t.ndim >= 1 else t
    if t2.ndim != 2 or t2.shape != (X2.shape[0], robot.m):
        raise InvalidInputError(
            f"expected tensions of shape ({X2.shape[0]}, {robot.m}), got {t.shape}", "tensions"
        )
    if not np.all(np.isfinite(t2)):
        raise InvalidInputError("must be finite (no NaN or inf)", "tensions")
    return X2, t2


def _tension_std(robot: Robot, tension_std: float | npt.ArrayLike | None) -> tuple[Array, bool]:
    if tension_std is None:
        return np.ones(robot.m), False
    s = np.broadcast_to(np.asarray(tension_std, dtype=float), (robot.m,)).copy()
    if not np.all(s > 0) or not np.all(np.isfinite(s)):
        raise InvalidInputError("must be positive and finite", "tension_std")
    return s, True


def _accelerations(accelerations: npt.ArrayLike | None, n: int) -> Array | None:
    if accelerations is None:
        return None
    acc = np.asarray(accelerations, dtype=float).reshape(-1, 6)
    if acc.shape[0] != n or not np.all(np.isfinite(acc)):
        raise InvalidInputError(f"expected finite shape ({n}, 6)", "accelerations")
    return acc


def _sample_information(
    robot: Robot,
    X: Array,
    t: Array,
    model: str,
    sigma_t: Array,
    acc: Array | None,
) -> tuple[Array, Array, Array, Array, Array]:
    """Per-sample (G, y, S, H_k, f_k): (N,6,4), (N,6), (N,) yᵀΣ⁻¹y, (N,4,4), (N,4)."""
    if X.shape[0] == 1:
        return _single_information(robot, X[0], t[0], model, sigma_t, acc)
    W = wrench_matrix(robot, X, "II" if model == "II" else "I")  # (N, 6, m), numpy batch
    R = euler_xyz_to_matrix(X[:, 3:])
    y = -np.einsum("nij,nj->ni", W, t)
    if acc is not None:
        G = regressor(R, acc[:, :3], acc[:, 3:])
        I_p = R @ robot.platform.inertia @ np.swapaxes(R, -1, -2)
        y[:, 3:] += np.einsum("nij,nj->ni", I_p, acc[:, 3:])
    else:
        G = regressor(R)
    Sigma = (W * sigma_t**2) @ np.swapaxes(W, -1, -2)
    QGy = np.linalg.solve(Sigma, np.concatenate([G, y[..., None]], axis=-1))  # (N, 6, 5)
    H = np.swapaxes(G, -1, -2) @ QGy[..., :4]
    f = np.einsum("nji,nj->ni", G, QGy[..., 4])
    S = np.einsum("nj,nj->n", y, QGy[..., 4])
    return G, y, S, H, f


def _single_information(
    robot: Robot, X: Array, t: Array, model: str, sigma_t: Array, acc: Array | None
) -> tuple[Array, Array, Array, Array, Array]:
    """Fast path of :func:`_sample_information` for one sample (2-D numpy ops only)."""
    W = np.asarray(wrench_function(robot, model)(X))
    R = euler_xyz_to_matrix(X[3:])
    y = -(W @ t)
    G = np.zeros((6, 4))
    if acc is None:
        # a = [0, 0, −g]: −[a]× R = g [[−R₁·], [R₀·], [0]]
        G[2, 0] = -GRAVITY
        G[3, 1:] = -GRAVITY * R[1]
        G[4, 1:] = GRAVITY * R[0]
    else:
        G = regressor(R, acc[0, :3], acc[0, 3:])
        y[3:] += R @ robot.platform.inertia @ R.T @ acc[0, 3:]
    rhs = np.empty((6, 5))
    rhs[:, :4] = G
    rhs[:, 4] = y
    QGy = np.linalg.solve((W * sigma_t**2) @ W.T, rhs)
    H = G.T @ QGy[:, :4]
    f = G.T @ QGy[:, 4]
    S = y @ QGy[:, 4]
    return G[None], y[None], np.array([S]), H[None], f[None]


# ----------------------------------------------------------------------------------------------
# solving one information set


@lru_cache(maxsize=1)
def _bounded_qp() -> ca.Function:
    """Convex QP in θ (4,): min ½θᵀHθ − fᵀθ s.t. lba ≤ A θ (7 rows), built once."""
    H = ca.Sparsity.dense(4, 4)
    A = ca.Sparsity.dense(7, 4)
    opts: dict[str, Any] = {"printLevel": "none", "error_on_fail": False}
    return ca.conic("payload_qp", "qpoases", {"h": H, "a": A}, opts)


def _constraint_matrix(box: Array) -> Array:
    """Rows: m ≥ m_min;  box_k m − h_k ≥ 0;  box_k m + h_k ≥ 0  (7, 4)."""
    A = np.zeros((7, 4))
    A[0, 0] = 1.0
    for k in range(3):
        A[1 + k, 0], A[1 + k, 1 + k] = box[k], -1.0
        A[4 + k, 0], A[4 + k, 1 + k] = box[k], 1.0
    return A


@dataclass(frozen=True)
class _Solved:
    theta: Array
    cov_theta: Array  # (4,4) with inf on unobservable directions' diagonals handled outside
    observable: Array  # (3,) bool
    status: PayloadStatus
    rank: int  # rank of H (observable directions of θ)


def _solve_information(
    H: Array,
    f: Array,
    prior: Array,
    box: Array | None,
    min_mass: float,
) -> _Solved:
    """Minimum-deviation-from-prior solution of H θ = f, plus optional bounds."""
    # One scale for all of θ (h = m s per metre of lever is commensurate with m): a near-zero
    # information on h_z stays near zero after scaling (tilt below ~1e-5 rad = unobservable).
    c = float(H[0, 0]) if H[0, 0] > 1e-300 else 1.0
    lam, V = np.linalg.eigh(H / c)
    keep = lam > _OBS_TOL * max(float(lam[-1]), 1e-300)
    Vo = V[:, keep]
    rank = int(keep.sum())
    cov = (Vo / lam[keep]) @ Vo.T / c
    theta = prior + cov @ (f - H @ prior)
    return _bound(H, f, theta, cov, V, keep, rank, prior, box, min_mass)


def _bound(
    H: Array, f: Array, theta: Array, cov: Array, V: Array, keep: npt.NDArray[np.bool_],
    rank: int,
    prior: Array, box: Array | None, min_mass: float,
) -> _Solved:
    """Observability flags from the null space V[:, ~keep], then the bounded QP if violated."""
    if keep.all():
        observable = np.ones(3, dtype=bool)
        status = PayloadStatus.OK
        Vu = V[:, :0]
    else:
        Vu = V[:, ~keep]
        observable_theta = np.sqrt(np.sum(Vu**2, axis=1)) < _COMPONENT_TOL
        observable = observable_theta[1:] & observable_theta[0]
        status = PayloadStatus.PARTIALLY_OBSERVABLE
    if box is None:
        return _Solved(theta, cov, observable, status, rank)
    m = float(theta[0])
    if m >= min_mass and all(
        abs(float(theta[1 + k])) <= float(box[k]) * m + 1e-12 for k in range(3)
    ):
        return _Solved(theta, cov, observable, status, rank)
    # Regularise the unobservable directions towards the prior so the QP is strictly convex.
    Hq = H + 1e-8 * max(float(np.trace(H)), 1.0) * (Vu @ Vu.T)
    g = -(f + (Hq - H) @ prior)
    qp = _bounded_qp()
    sol = qp(h=Hq, g=g, a=_constraint_matrix(box), lba=np.r_[min_mass, np.zeros(6)],
             uba=np.full(7, np.inf), lbx=-np.inf, ubx=np.inf)
    if not qp.stats().get("success", False):
        return _Solved(theta, cov, observable, PayloadStatus.SOLVER_FAILED, rank)
    theta_b = np.asarray(sol["x"]).ravel()
    return _Solved(theta_b, cov, observable, PayloadStatus.BOUNDS_ACTIVE, rank)


@lru_cache(maxsize=64)
def _single_sample_function(robot: Robot, model: str) -> ca.Function:
    """CasADi fast path for one sample without acceleration, built once per robot and model.

    Input v = [X (6), t (m), σ_t² (m), θ_prior (4)]; output [θ (4), cov_θ (16), H (16), f (4),
    rss, ‖r‖_∞, n (4), yᵀΣ⁻¹y, y (6), R row 0 (3), R row 1 (3)]. For one static sample the
    null space of H is exactly n = [0, Rᵀ z] (the CoM component along the vertical), so the
    minimum-deviation solution is
    θ = θ_p + C (f − H θ_p) with C = (H + c n nᵀ)⁻¹ − n nᵀ / c = H⁺.
    """
    m = robot.m
    v = ca.SX.sym("v", 6 + 2 * m + 4)
    X, t, s2, prior = v[:6], v[6 : 6 + m], v[6 + m : 6 + 2 * m], v[6 + 2 * m :]
    _, _, W = geometry_sym(robot, X, model)
    R = rotation_xyz(X[3:6])
    g = GRAVITY
    zero = ca.SX.zeros(1, 3)
    G = ca.vertcat(
        ca.horzcat(0, zero), ca.horzcat(0, zero), ca.horzcat(-g, zero),
        ca.horzcat(0, -g * R[1, :]), ca.horzcat(0, g * R[0, :]), ca.horzcat(0, zero),
    )
    y = -W @ t
    Sigma = W @ ca.diag(s2) @ W.T
    QG = ca.solve(Sigma, ca.horzcat(G, y))
    H = G.T @ QG[:, :4]
    f = G.T @ QG[:, 4]
    S = ca.dot(y, QG[:, 4])
    n = ca.vertcat(0, R[2, 0], R[2, 1], R[2, 2])
    c = H[0, 0]
    C = ca.inv(H + c * (n @ n.T)) - (n @ n.T) / c
    theta = prior + C @ (f - H @ prior)
    rss = S - 2 * ca.dot(theta, f) + ca.dot(theta, H @ theta)
    res = ca.mmax(ca.fabs(y - G @ theta))
    out = ca.vertcat(theta, ca.vec(C), ca.vec(H), f, rss, res, n, S, y, R[0, :].T, R[1, :].T)
    return ca.Function(f"payload_sample_{model}", [v], [out])


def _estimate_single_fast(
    robot: Robot, X: Array, t: Array, model: str, sigma_t: Array, known: bool,
    prior: Array, box: Array | None, min_mass: float,
) -> PayloadEstimate:
    out = np.asarray(_single_sample_function(robot, model)(
        np.concatenate([X, t, sigma_t**2, prior])
    )).ravel()
    theta, C = out[:4], out[4:20].reshape(4, 4)
    H, f = out[20:36].reshape(4, 4), out[36:40]
    rss, res, n = max(float(out[40]), 0.0), float(out[41]), out[42:46]
    keep = np.array([True, True, True, False])
    V = np.zeros((4, 4))
    V[:, 3] = n
    solved = _bound(H, f, theta, C, V, keep, 3, prior, box, min_mass)
    return _finish(solved, _sigma2(rss, 3.0, known), res, 1.0)


_STATUS_ALL = (Observability.OBSERVABLE,) * 3


def _finish(
    solved: _Solved,
    sigma2: float,
    residual: float,
    samples: float,
) -> PayloadEstimate:
    theta, obs = solved.theta, solved.observable
    m = float(theta[0])
    m_safe = m if abs(m) > 1e-12 else 1e-12
    com = theta[1:] / m_safe
    # delta method: [m, s] = φ(θ), dφ/dθ
    J = np.eye(4) / m_safe
    J[0, 0] = 1.0
    J[1:, 0] = -com / m_safe
    cov = sigma2 * (J @ solved.cov_theta @ J.T)
    if obs.all():
        status_tuple = _STATUS_ALL
    else:
        for k in range(3):
            if not obs[k]:
                cov[1 + k, :] = 0.0
                cov[:, 1 + k] = 0.0
                cov[1 + k, 1 + k] = np.inf
        status_tuple = tuple(
            Observability.OBSERVABLE if o else Observability.UNOBSERVABLE for o in obs
        )  # type: ignore[assignment]
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return PayloadEstimate(
        mass=m,
        com=com,
        std_mass=float(std[0]),
        std_com=std[1:],
        covariance=cov,
        observable=obs,
        com_status=status_tuple,
        status=solved.status,
        residual=residual,
        sigma=float(np.sqrt(sigma2)),
        samples=samples,
    )


def _prior(robot: Robot, prior_com: npt.ArrayLike | None) -> Array:
    m = robot.platform.mass if robot.platform.mass > 0 else 1.0
    s = robot.platform.com if prior_com is None else np.asarray(prior_com, dtype=float)
    out = np.empty(4)
    out[0] = m
    out[1:] = m * s
    return out


def _sigma2(rss: float, dof: float, known: bool) -> float:
    if known:
        return 1.0
    return float(rss / dof) if dof > 0 else 0.0


# ----------------------------------------------------------------------------------------------
# public API


def estimate_payload(
    robot: Robot,
    poses: npt.ArrayLike,
    tensions: npt.ArrayLike,
    *,
    model: str = "I",
    accelerations: npt.ArrayLike | None = None,
    bounds: bool = True,
    tension_std: float | npt.ArrayLike | None = None,
    min_mass: float = 1e-3,
    prior_com: npt.ArrayLike | None = None,
) -> PayloadEstimate:
    """Mass and CoM from N samples (one estimate over all of them; N = 1 is per sample).

    Args:
        robot: the robot (B_i, exit points, pulleys; platform.box for bounds, platform.com prior).
        poses: (6,) or (N, 6) desired or estimated poses [m, rad].
        tensions: (m,) or (N, m) measured tensions [N] (force sensors, or
            :func:`tensions_from_torques`).
        model: geometric model of W, "I" (point exit points) or "II" (swivel pulleys).
        accelerations: optional (N, 6) desired [a_P (m/s²), α (rad/s²)] for inertial compensation.
        bounds: enforce m ≥ min_mass and CoM inside ``robot.platform.box`` (bounded QP if needed).
        tension_std: tension noise std σ_t [N] (scalar or (m,)); None: estimated from residuals.
        min_mass: lower mass bound [kg].
        prior_com: CoM prior (3,) [m] used for unobservable components (default platform.com).
    Returns:
        PayloadEstimate (status, std, covariance, per-component observability).
    """
    model = check_model(model)
    X, t = _validate(robot, poses, tensions)
    sigma_t, known = _tension_std(robot, tension_std)
    acc = _accelerations(accelerations, X.shape[0])
    box = np.asarray(robot.platform.box, dtype=float) if bounds else None
    prior = _prior(robot, prior_com)
    if X.shape[0] == 1 and acc is None:
        return _estimate_single_fast(robot, X[0], t[0], model, sigma_t, known, prior, box, min_mass)
    G, y, Sk, Hk, fk = _sample_information(robot, X, t, model, sigma_t, acc)
    if X.shape[0] == 1:
        H, f, S = Hk[0], fk[0], float(Sk[0])
    else:
        H, f, S = Hk.sum(axis=0), fk.sum(axis=0), float(Sk.sum())
    solved = _solve_information(H, f, prior, box, min_mass)
    th = solved.theta
    r = y - G @ th
    rss = max(S - 2.0 * float(th @ f) + float(th @ H @ th), 0.0)
    dof = 6 * X.shape[0] - solved.rank
    residual = float(np.abs(r).max())
    return _finish(solved, _sigma2(rss, dof, known), residual, float(X.shape[0]))


def estimate_payload_series(
    robot: Robot,
    poses: npt.ArrayLike,
    tensions: npt.ArrayLike,
    *,
    window: int = 1,
    model: str = "I",
    accelerations: npt.ArrayLike | None = None,
    bounds: bool = True,
    tension_std: float | npt.ArrayLike | None = None,
    min_mass: float = 1e-3,
    prior_com: npt.ArrayLike | None = None,
) -> PayloadSeries:
    """Per-sample (window = 1) or sliding-window estimates along N samples, vectorised.

    Sample k's estimate uses samples max(0, k − window + 1) … k (a causal window). Args as in
    :func:`estimate_payload`. The std uses σ_t when given, else the residual scale of the window.
    """
    model = check_model(model)
    if window < 1:
        raise InvalidInputError("must be ≥ 1", "window")
    X, t = _validate(robot, poses, tensions)
    n = X.shape[0]
    sigma_t, known = _tension_std(robot, tension_std)
    acc = _accelerations(accelerations, n)
    G, y, Sk, Hk, fk = _sample_information(robot, X, t, model, sigma_t, acc)

    def windowed(a: Array) -> Array:
        c = np.cumsum(a, axis=0)
        out = c.copy()
        out[window:] = c[window:] - c[:-window]
        return out

    H, f, S = windowed(Hk), windowed(fk), windowed(Sk)
    counts = np.minimum(np.arange(1, n + 1), window).astype(float)
    prior = _prior(robot, prior_com)
    box = np.asarray(robot.platform.box, dtype=float) if bounds else None
    return _solve_series(H, f, S, counts, prior, box, min_mass, known, window)


def _solve_series(
    H: Array, f: Array, S: Array, counts: Array, prior: Array, box: Array | None,
    min_mass: float, known: bool, window: int,
) -> PayloadSeries:
    """Batched version of _solve_information + _finish over N information sets."""
    n = H.shape[0]
    c = np.where(H[:, 0, 0] > 1e-300, H[:, 0, 0], 1.0)
    lam, V = np.linalg.eigh(H / c[:, None, None])
    keep = lam > _OBS_TOL * np.maximum(lam[:, -1:], 1e-300)
    inv_l = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    cov = (V * inv_l[:, None, :]) @ np.swapaxes(V, -1, -2) / c[:, None, None]
    theta = prior + np.einsum("nij,nj->ni", cov, f - H @ prior)
    unobs = np.sqrt(np.einsum("nik,nk->ni", V**2, (~keep).astype(float)))
    obs_theta = unobs < _COMPONENT_TOL
    obs = obs_theta[:, 1:] & obs_theta[:, :1]
    rank = keep.sum(axis=1)
    status = [PayloadStatus.OK if o.all() else PayloadStatus.PARTIALLY_OBSERVABLE for o in obs]
    if box is not None:
        m = theta[:, 0]
        bad = (m < min_mass) | np.any(np.abs(theta[:, 1:]) > box * np.maximum(m, 0)[:, None]
                                      + 1e-12, axis=1)
        for k in np.flatnonzero(bad):
            solved = _bound(H[k], f[k], theta[k], cov[k], V[k], keep[k], int(rank[k]), prior,
                            box, min_mass)
            theta[k] = solved.theta
            status[k] = solved.status
    rss = np.maximum(S - 2 * np.einsum("ni,ni->n", theta, f)
                     + np.einsum("ni,nij,nj->n", theta, H, theta), 0.0)
    dof = 6 * counts - rank
    sigma2 = np.ones(n) if known else np.where(dof > 0, rss / np.maximum(dof, 1), 0.0)
    mass = theta[:, 0]
    m_safe = np.where(np.abs(mass) > 1e-12, mass, 1e-12)
    com = theta[:, 1:] / m_safe[:, None]
    J = np.zeros((n, 4, 4))
    J[:, 0, 0] = 1.0
    J[:, 1:, 0] = -com / m_safe[:, None]
    J[:, 1:, 1:] = np.eye(3) / m_safe[:, None, None]
    cov_ms = sigma2[:, None, None] * (J @ cov @ np.swapaxes(J, -1, -2))
    var = np.maximum(np.diagonal(cov_ms, axis1=1, axis2=2), 0.0)
    std = np.sqrt(var)
    std_com = np.where(obs, std[:, 1:], np.inf)
    return PayloadSeries(mass, com, std[:, 0], std_com, obs, tuple(status), window)


class RecursivePayloadEstimator:
    """Streaming estimator: recursive (information-form) least squares with forgetting.

    H ← λ H + Gᵀ Σ⁻¹ G, f ← λ f + Gᵀ Σ⁻¹ y per sample; the estimate solves H θ = f (4×4), so
    each update is O(1) and exact for λ = 1 (equal to :func:`estimate_payload` over all samples).
    The effective memory is 1 / (1 − λ) samples. Not thread-safe: one instance per stream.
    """

    def __init__(
        self,
        robot: Robot,
        forgetting: float = 0.99,
        model: str = "I",
        *,
        bounds: bool = True,
        tension_std: float | npt.ArrayLike | None = None,
        min_mass: float = 1e-3,
        prior_com: npt.ArrayLike | None = None,
    ) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise InvalidInputError("must be in (0, 1]", "forgetting")
        self.robot = robot
        self.model = check_model(model)
        self.forgetting = float(forgetting)
        self.bounds = bounds
        self.min_mass = min_mass
        self._sigma_t, self._known = _tension_std(robot, tension_std)
        self._prior = _prior(robot, prior_com)
        self._box = np.asarray(robot.platform.box, dtype=float) if bounds else None
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._H = np.zeros((4, 4))
        self._f = np.zeros(4)
        self._S = 0.0
        self._count = 0.0

    @property
    def samples(self) -> float:
        """Effective number of samples in memory (Σ λ^k)."""
        return self._count

    def update(
        self,
        pose: npt.ArrayLike,
        tensions: npt.ArrayLike,
        acceleration: npt.ArrayLike | None = None,
    ) -> PayloadEstimate:
        """Add one sample (pose (6,), tensions (m,), optional acceleration (6,)) and re-estimate."""
        X, t = _validate(self.robot, pose, tensions)
        acc = _accelerations(acceleration, X.shape[0])
        lam = self.forgetting
        if acc is None and X.shape[0] == 1:  # CasADi fast path: H_k, f_k, S_k in one call
            out = np.asarray(_single_sample_function(self.robot, self.model)(
                np.concatenate([X[0], t[0], self._sigma_t**2, self._prior])
            )).ravel()
            self._H = lam * self._H + out[20:36].reshape(4, 4)
            self._f = lam * self._f + out[36:40]
            self._S = lam * self._S + float(out[46])
            self._count = lam * self._count + 1.0
            est = self.estimate()
            y, R0, R1 = out[47:53], out[53:56], out[56:59]
            h = est.mass * est.com
            r = y.copy()
            r[2] += GRAVITY * est.mass
            r[3] += GRAVITY * float(R1 @ h)
            r[4] -= GRAVITY * float(R0 @ h)
            return _with_residual(est, float(np.abs(r).max()))
        G, y, Sk, Hk, fk = _sample_information(self.robot, X, t, self.model, self._sigma_t, acc)
        self._H = lam * self._H + Hk.sum(axis=0)
        self._f = lam * self._f + fk.sum(axis=0)
        self._S = lam * self._S + float(Sk.sum())
        self._count = lam * self._count + X.shape[0]
        est = self.estimate()
        r = y - G @ np.r_[est.mass, est.mass * est.com]
        return _with_residual(est, float(np.abs(r).max()))

    def estimate(self) -> PayloadEstimate:
        """Current estimate without adding a sample (residual NaN: no sample at hand)."""
        if self._count == 0.0:
            nan3 = np.full(3, np.nan)
            return PayloadEstimate(
                mass=float("nan"), com=nan3, std_mass=float("inf"), std_com=np.full(3, np.inf),
                covariance=np.full((4, 4), np.inf), observable=np.zeros(3, dtype=bool),
                com_status=(Observability.UNOBSERVABLE,) * 3,  # type: ignore[arg-type]
                status=PayloadStatus.NO_DATA, residual=float("nan"), sigma=float("nan"),
                samples=0.0,
            )
        solved = _solve_information(self._H, self._f, self._prior, self._box, self.min_mass)
        th = solved.theta
        rss = max(float(self._S - 2 * th @ self._f + th @ self._H @ th), 0.0)
        dof = 6 * self._count - solved.rank
        return _finish(solved, _sigma2(rss, dof, self._known), float("nan"), self._count)


def _with_residual(est: PayloadEstimate, residual: float) -> PayloadEstimate:
    from dataclasses import replace

    return replace(est, residual=residual)


def tensions_from_torques(
    robot: Robot,
    torques: npt.ArrayLike,
    cable_rates: npt.ArrayLike | None = None,
    *,
    friction: bool = True,
) -> Array:
    """Cable tensions (..., m) [N] from motor torques (..., m) [N·m] (§2.7.2, App. B).

    Motor torque τ > 0 holds tension. With friction Model A and the cable rates l̇ (..., m)
    [m/s] (positive = paying out, q̇ = R l̇ / r_w as in :mod:`models.drives`), the load balance
    t r_w / R = τ + τ_f(q̇) gives t = (τ + τ_f(q̇)) R / r_w ("torques minus friction": the motor
    torque corrected for the friction it overcomes). friction=False gives the raw estimate.
    """
    tau = np.asarray(torques, dtype=float)
    if friction:
        if cable_rates is None:
            raise InvalidInputError("needed for the friction correction", "cable_rates")
        tau = tau + friction_torque(robot, motor_velocities(robot, cable_rates))
    return torque_to_tension(robot, tau)


__all__ = [
    "Observability",
    "PayloadEstimate",
    "PayloadSeries",
    "PayloadStatus",
    "RecursivePayloadEstimator",
    "estimate_payload",
    "estimate_payload_series",
    "regressor",
    "tensions_from_torques",
]
