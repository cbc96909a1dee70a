"""The payload regression model: result types, the regressor G and the per-sample information.

θ = [m, h] (h = m s, s the CoM in F_p) enters the equilibrium linearly, G θ = y with
y = −W t (+ the known dynamics, package docstring). Each sample contributes the information
H = Gᵀ Σ_y⁻¹ G, f = Gᵀ Σ_y⁻¹ y with Σ_y = W diag(σ_t²) Wᵀ. A single static sample has the reduced
form G θ = E B u (rows 2–4 only, u = [m, (R h)_x, (R h)_y]): :func:`static_sample`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.fastpath import WrenchKernel, kernel
from models.kinematics import GeometricModel
from models.robot import GRAVITY, Robot
from models.rotation import euler_xyz_to_matrix, rotation_tuple, skew
from solvers.estimation.payload.linalg import spd_solve
from solvers.estimation.sag import measured_cables

Array = npt.NDArray[np.float64]

GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])
#: Rows 2–4 of G for a static sample in the reduced unknowns u = [m, (R h)_x, (R h)_y] (3, 3).
B = GRAVITY * np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
B_INV = np.linalg.inv(B)
#: Rows of a static sample without θ first (o = 0, 1, 5), then rows 2–4.
STATIC_ROW_ORDER = np.array([0, 1, 5, 2, 3, 4])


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


ComStatus = tuple[Observability, Observability, Observability]


@dataclass(frozen=True, eq=False)
class PayloadEstimate:
    """Estimated total mass and CoM of platform + payload.

    mass [kg]; com (3,) in F_p [m]; std_mass [kg]; std_com (3,) [m] (inf where unobservable);
    covariance (4, 4) of [mass, com_x, com_y, com_z] (delta method from θ = [m, m s]);
    observable (3,) bool and com_status per CoM component; status; residual = ‖G θ − y‖_∞ over
    the samples [N, N·m] (the equilibrium mismatch left, model errors show up here); sigma the
    tension-noise scale used (given or estimated from the residuals) [N]; samples (effective
    number for the recursive estimator); residual_rms = √(mean_k ‖G_k θ − y_k‖₂²) over the
    samples (forgetting-weighted for the recursive estimator) [N, N·m].
    """

    mass: float
    com: Array
    std_mass: float
    std_com: Array
    covariance: Array
    observable: Array
    com_status: ComStatus
    status: PayloadStatus
    residual: float
    sigma: float
    samples: float
    residual_rms: float = float("nan")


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


def regressor(
    rotation: Array,
    lin_acc: Array | None = None,
    ang_acc: Array | None = None,
    ang_vel: Array | None = None,
) -> Array:
    """G (..., 6, 4) with −(the θ-linear part of the cable wrench) = G θ, θ = [m, h] (h = m s).

    rotation (..., 3, 3); lin_acc p̈ (..., 3) [m/s²], ang_acc ω̇ (..., 3) [rad/s²] and ang_vel ω
    (..., 3) [rad/s] optional (F_b). Force rows m (g − p̈) − (ω̇ × + [ω]ₓ²) R h, moment rows
    (R h) × (g − p̈); static: w_g = G θ.
    """
    R = np.asarray(rotation, dtype=float)
    batch = R.shape[:-2]
    a = np.broadcast_to(GRAVITY_VECTOR, batch + (3,)).copy()
    if lin_acc is not None:
        a = a - lin_acc
    G = np.zeros(batch + (6, 4))
    G[..., :3, 0] = a
    G[..., 3:, 1:] = -skew(a) @ R
    if ang_acc is not None or ang_vel is not None:
        K = np.zeros(batch + (3, 3))
        if ang_acc is not None:
            K = K + skew(ang_acc)
        if ang_vel is not None:
            S = skew(ang_vel)
            K = K + S @ S
        G[..., :3, 1:] = -K @ R
    return G


def static_G3(R: tuple[float, ...]) -> Array:
    """Rows 2–4 of G (3, 4) for a static sample (B Jᵀ); R (9,) row-major rotation."""
    g = GRAVITY
    return np.array(
        (
            (-g, 0.0, 0.0, 0.0),
            (0.0, -g * R[3], -g * R[4], -g * R[5]),
            (0.0, g * R[0], g * R[1], g * R[2]),
        )
    )


@dataclass(frozen=True, eq=False)
class Information:
    """Per-sample pieces: G (N,6,4), y (N,6); weighted H (N,4,4), f (N,4), S = yᵀΣ⁻¹y (N,);
    unweighted Hu = GᵀG, fu = Gᵀy, Su = yᵀy (for the residual RMS)."""

    G: Array
    y: Array
    H: Array
    f: Array
    S: Array
    Hu: Array
    fu: Array
    Su: Array

    def augmented(self) -> Array:
        """Σ over the samples of the augmented information (2, 5, 5): weighted [0] and
        unweighted [1] [[H, f], [fᵀ, S]] (the recursive estimator's state increment)."""
        out = np.empty((2, 5, 5))
        for q, (H, f, S) in enumerate(((self.H, self.f, self.S), (self.Hu, self.fu, self.Su))):
            out[q, :4, :4] = H.sum(axis=0)
            out[q, :4, 4] = out[q, 4, :4] = f.sum(axis=0)
            out[q, 4, 4] = S.sum()
        return out


def nominal_theta(robot: Robot, prior_com: npt.ArrayLike | None) -> Array:
    """θ (4,) of the nominal load: the platform's mass (1 kg if unknown) at ``prior_com`` (3,)
    [m] (default the platform's CoM): the prior of the unobservable components."""
    m = robot.platform.mass if robot.platform.mass > 0 else 1.0
    s = robot.platform.com if prior_com is None else np.asarray(prior_com, dtype=float)
    out = np.empty(4)
    out[0] = m
    out[1:] = m * s
    return out


def known_dynamics(
    robot: Robot,
    X: Array,
    G: Array,
    acc: Array | None,
    twist: Array | None,
    theta_ref: Array | None,
) -> Array:
    """b (N, 6) = dynamic_wrench(reference load) + G θ_ref: the part of the cable wrench not
    linear in θ (rotational inertia about P, package docstring), for the reference load θ_ref
    (None: the nominal platform). Zero without a known platform (mass ≤ 0)."""
    if theta_ref is None:
        if robot.platform.mass <= 0:
            return np.zeros(X.shape)
        mass, com = None, None
        theta_ref = nominal_theta(robot, None)
    else:
        mass, com = float(theta_ref[0]), theta_ref[1:] / float(theta_ref[0])
    D = dynamic_wrench(robot, X, twist, acc, mass=mass, com=com, coriolis=twist is not None)
    return D + G @ theta_ref


def cable_wrench(
    robot: Robot, X: Array, t: Array, model: GeometricModel, tension_at: str = "exit"
) -> tuple[Array, Array]:
    """(the cables' wrench on the platform (N, 6) [N, N·m], its Jacobian with respect to the
    measured tensions (N, 6, m)) at poses X (N, 6) with measured tensions t (N, m) [N].

    Straight cables: (W t, W). Sagging cables (``robot.sags``): each cable's catenary from its
    measured tension, taken at the exit or at the anchor (``tension_at``), pulls the platform
    along its tangent at the anchor (:func:`solvers.estimation.sag.measured_cables`); the
    Jacobian carries the tension noise into the wrench, so Σ_y = J diag(σ_t²) Jᵀ."""
    if robot.sags:
        mc = measured_cables(robot, X, t, model, tension_at)
        return mc.wrench, mc.jacobian
    W, _ = kernel(robot, model).batch(X)  # (N, 6, m)
    return np.einsum("nij,nj->ni", W, t), W


def information(
    robot: Robot,
    X: Array,
    t: Array,
    model: GeometricModel,
    sigma_t: Array,
    acc: Array | None,
    twist: Array | None,
    theta_ref: Array | None = None,
    tension_at: str = "exit",
) -> Information:
    """Per-sample information of N samples (vectorised; any motion).

    X (N, 6) poses, t (N, m) tensions [N], sigma_t (m,) or (N, m) [N]; acc, twist (N, 6) or
    None; theta_ref the load of the known dynamics (None: nominal platform); tension_at where
    sagging cables' tensions are measured (:func:`cable_wrench`).
    """
    f_c, W = cable_wrench(robot, X, t, model, tension_at)
    R = euler_xyz_to_matrix(X[:, 3:])
    y = -f_c
    if acc is None and twist is None:
        G = regressor(R)
    else:
        a = np.zeros_like(X) if acc is None else acc
        G = regressor(R, a[:, :3], a[:, 3:], None if twist is None else twist[:, 3:])
        y = y + known_dynamics(robot, X, G, acc, twist, theta_ref)
    s2 = sigma_t**2 if sigma_t.ndim == 1 else (sigma_t**2)[:, None, :]
    Sigma = (W * s2) @ np.swapaxes(W, -1, -2)
    QGy = np.linalg.solve(Sigma, np.concatenate([G, y[..., None]], axis=-1))  # (N, 6, 5)
    GT = np.swapaxes(G, -1, -2)
    return Information(
        G=G,
        y=y,
        H=GT @ QGy[..., :4],
        f=np.einsum("nji,nj->ni", G, QGy[..., 4]),
        S=np.einsum("nj,nj->n", y, QGy[..., 4]),
        Hu=GT @ G,
        fu=np.einsum("nji,nj->ni", G, y),
        Su=np.einsum("nj,nj->n", y, y),
    )


def fitted_tensions(
    robot: Robot,
    X: Array,
    t: Array,
    model: GeometricModel,
    sigma_t: Array,
    info: Information,
    theta: Array,
    tension_at: str = "exit",
) -> Array:
    """The tensions the estimate θ (4,) or per sample (N, 4) predicts (N, m) [N]: the
    maximum-likelihood correction
    of the measured t (N, m) onto the equilibrium of θ,
    t̂ = t + Σ_t Wᵀ (W Σ_t Wᵀ)⁻¹ (y − G θ), so that −W t̂ (+ the known dynamics) = G θ.

    Under Gaussian noise the part of the noise t̂ keeps (Σ_t-orthogonal to the rows of W) is
    independent of the part that enters y: weights built from t̂ do not correlate with the
    errors of y, which the weights from the measured t do (the relative-noise bias).
    Sagging cables: W is the Jacobian of :func:`cable_wrench` (the first-order correction)."""
    _, W = cable_wrench(robot, X, t, model, tension_at)
    s2 = sigma_t**2 if sigma_t.ndim == 1 else (sigma_t**2)[:, None, :]
    WS = W * s2  # W Σ_t (N, 6, m)
    Sigma = WS @ np.swapaxes(W, -1, -2)
    th = np.broadcast_to(theta, (info.G.shape[0], 4))
    r = info.y - np.einsum("nij,nj->ni", info.G, th)
    z = np.linalg.solve(Sigma, r[..., None])[..., 0]
    out: Array = t + np.einsum("nim,ni->nm", WS, z)
    return out


@dataclass(frozen=True, eq=False)
class StaticSample:
    """One static sample. Rows o = (0, 1, 5) of G are zero, rows 2–4 are B u; the GLS estimate of
    μ = B u is the conditional mean μ̂ = y₃ − Σ₃ₒ Σₒₒ⁻¹ yₒ with covariance C = Σ₃₃ − Σ₃ₒ Σₒₒ⁻¹ Σₒ₃
    (Schur complement) and weighted residual yₒᵀ Σₒₒ⁻¹ yₒ: one 3×3 solve per sample."""

    R: tuple[float, ...]  # R row-major (9,)
    y: Array  # (6,) −W t (natural row order)
    C: Array  # (3, 3)
    mu: Array  # (3,) μ̂
    r3: Array  # (3,) y₃ − μ̂ (rows 2–4 of the residual at the GLS optimum)
    wrss: float  # yₒᵀ Σₒₒ⁻¹ yₒ


def static_sample(
    kern: WrenchKernel, X: Array, t: Array, s2: Array, neg_inv_s2: Array
) -> StaticSample:
    """The static-sample pieces (numpy) at pose X (6,), tensions t (m,) [N], σ_t² (m,) [N²] and
    −1/σ_t² (m,) (precomputed by per-cycle callers)."""
    x = X.tolist()
    W, _ = kern.single(x)
    Wp = W[STATIC_ROW_ORDER]
    M = np.empty((W.shape[1], 7))
    M[:, :6] = Wp.T
    M[:, 6] = t * neg_inv_s2
    Z = (Wp * s2) @ M  # [Σ_y (permuted) | y (permuted)]
    sol = spd_solve(Z[:3, :3], Z[:3, 3:])  # Σₒₒ⁻¹ [Σₒ₃ | yₒ]
    D = Z[3:, :3] @ sol
    r3 = D[:, 3]
    y = np.empty(6)
    y[STATIC_ROW_ORDER] = Z[:, 6]
    return StaticSample(
        rotation_tuple(x[3], x[4], x[5]),
        y,
        Z[3:, 3:6] - D[:, :3],
        Z[3:, 6] - r3,
        r3,
        float(Z[:3, 6] @ sol[:, 3]),
    )
