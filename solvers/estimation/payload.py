"""Payload mass and centre-of-mass estimation from cable tensions (thesis §2.7, Eq. 2.56–2.57).

With gravity the only external wrench, static equilibrium W t + w_g = 0 gives

    w_g(m, s) = [m a ; (R h) × a],   a = g = [0, 0, −9.81],   h = m s  (s: CoM in F_p),

which is *linear* in θ = [m, h_x, h_y, h_z]: w_g = G(R, a) θ. So each sample gives six linear
equations G θ = y with y = −W t (W from the desired or estimated pose, model I or II), solved as
a generalised least-squares problem weighted by the tension-noise covariance
Σ_y = W diag(σ_t²) Wᵀ. The estimator accumulates the information H = Σ Gᵀ Σ_y⁻¹ G and
f = Σ Gᵀ Σ_y⁻¹ y (per sample, over a window, or recursively with a forgetting factor) and solves a
4×4 system; the covariance of θ is H⁻¹ (known σ_t) or σ̂² H⁻¹ with σ̂² = rss / (6 N − rank H)
from the residuals. Noise model (``tension_noise``): "absolute" (σ_t [N] per cable, the same in
every sample) or "relative" (σ_t,k,i = ρ |t_k,i|, ρ = tension_std, e.g. 0.01: force sensors
whose noise scales with the load). When the noise is proportional to the tension, the absolute
model weights the cables wrongly and its std is optimistic (≈ 8–10 % at 1 % noise, 5 poses,
measured against Monte Carlo); the relative model's std matches the spread (≈ 1 %, 10 000 runs).

Single static sample (the per-cycle path): only rows 2–4 of G are non-zero and they depend on θ
through u = [m, (R h)_x, (R h)_y] alone, G θ = E B u with the constant
B = g [[−1, 0, 0], [0, 0, −1], [0, 1, 0]]. The GLS estimate of μ = B u is the conditional mean
μ̂ = y₃ − Σ₃ₒ Σₒₒ⁻¹ yₒ (o = rows 0, 1, 5) with covariance C = Σ₃₃ − Σ₃ₒ Σₒₒ⁻¹ Σₒ₃: one 3×3 solve.
The CoM component along the vertical, (R h)_z, stays at the prior:
θ = J u + n (n·θ_prior) with J = [[1, 0, 0], [0, R₀ᵀ, R₁ᵀ]], n = [0, R₂ᵀ] (R_k row k of R), and
cov θ = J B⁻¹ C B⁻ᵀ Jᵀ = H⁺. All of it (W from the symbolic IGM included) is one compiled CasADi
Function evaluated through ``Function.buffer()`` (≈1 µs call overhead); the recursive estimator
adds LAPACK dsyevd on H and a second compiled Function. The numpy version of the same algebra
(W from :mod:`models.fastpath`) is the fallback when a bound is violated (bounded QP) or the
compiled geometry is singular.

Inertial compensation (accelerations v̇ = [p̈, ω̇], optionally twists v = [ṗ, ω], all in F_b):
the cables produce W t = 𝕀_p v̇ + C v − w_g (:func:`models.dynamics.dynamic_wrench`). Every term
that involves only m and MS = R h is linear in θ and kept exactly:

    force   m (p̈ − g) + (ω̇ × + [ω]ₓ²) R h,        moment   (R h) × (p̈ − g) + I_P ω̇ + ω × I_P ω.

The rotational inertia about P, I_P = R I_G Rᵀ − [R h]ₓ² / m, is *not* linear in θ (it depends on
the inertia tensor and on h h ᵀ / m). Approximation: I_P is taken as known, that of the robot's
nominal platform (``robot.platform``: mass, CoM, inertia; the parallel-axis term included), so
only the payload's contribution to the rotational inertia about P is neglected. The known part is
evaluated with ``dynamic_wrench`` itself: b = dynamic_wrench(nominal) + G θ_nominal = [0 ;
I_P ω̇ + ω × I_P ω], and y = −W t + b. ``inertia_passes`` > 0 (batch estimate) re-evaluates b at
the current estimate (``dynamic_wrench(mass=m̂, com=ŝ)``, i.e. models.dynamics' convention that
the inertia tensor scales with the mass) and re-solves: a fixed point that removes the
approximation when the payload follows that convention.

Observability: without roll/pitch, R h × a does not involve the vertical component of R h, so
z_G (more generally the CoM component along the vertical seen in F_p) is unobservable. The
estimator detects the null space of H, keeps the unobservable part at the prior (the robot's
nominal CoM) and reports those components as UNOBSERVABLE (std = inf).

Bounds: m ≥ ``min_mass`` and the CoM inside the platform box |s_k| ≤ box_k, i.e. the linear
constraints −box_k m ≤ h_k ≤ box_k m. Only when the unconstrained estimate violates them, the
bounded convex QP in θ is solved with CasADi (qpOASES), built once and reused.
"""

from __future__ import annotations

import enum
import math
import threading
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack

from models.drives import friction_torque, motor_velocities, torque_to_tension
from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError, UnsupportedError
from models.fastpath import WrenchKernel, kernel
from models.kinematics import as_poses
from models.robot import GRAVITY, Robot
from models.rotation import euler_xyz_to_matrix, rotation_tuple, skew
from solvers.estimation.casadi_models import check_model, geometry_sym, rotation_xyz

Array = npt.NDArray[np.float64]

_GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])
_OBS_TOL = 1e-10  # relative eigenvalue threshold of H for the observable subspace
_COMPONENT_TOL = 1e-6  # a component is unobservable if the null space has more than this on it
# Rows 2–4 of G for a static sample in the reduced unknowns u = [m, (R h)_x, (R h)_y].
_B = GRAVITY * np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_BT = np.ascontiguousarray(_B.T)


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
    number for the recursive estimator); residual_rms = √(mean_k ‖G_k θ − y_k‖₂²) over the
    samples (forgetting-weighted for the recursive estimator) [N, N·m].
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




# ----------------------------------------------------------------------------------------------
# regression pieces


def regressor(rotation: Array, lin_acc: Array | None = None, ang_acc: Array | None = None,
              ang_vel: Array | None = None) -> Array:
    """G (..., 6, 4) with −(the θ-linear part of the cable wrench) = G θ, θ = [m, h] (h = m s).

    rotation (..., 3, 3); lin_acc p̈ (..., 3) [m/s²], ang_acc ω̇ (..., 3) [rad/s²] and ang_vel ω
    (..., 3) [rad/s] optional (F_b). Force rows m (g − p̈) − (ω̇ × + [ω]ₓ²) R h, moment rows
    (R h) × (g − p̈); static: w_g = G θ.
    """
    R = np.asarray(rotation, dtype=float)
    batch = R.shape[:-2]
    a = np.broadcast_to(_GRAVITY_VECTOR, batch + (3,)).copy()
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


def _check_robot(robot: Robot) -> None:
    if robot.dof != 6:
        raise UnsupportedError("payload CoM estimation needs a rigid platform (dof 6)", "robot")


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


def _single_or_none(robot: Robot, pose: npt.ArrayLike,
                    tensions: npt.ArrayLike) -> tuple[Array, Array] | None:
    """(X (6,), t (m,)) when they are one valid sample (cheap checks), else None."""
    X = np.asarray(pose, dtype=float)
    t = np.asarray(tensions, dtype=float)
    if X.shape == (6,) and t.shape == (robot.m,) and math.isfinite(float(X.sum()) + float(t.sum())):
        return X, t
    return None


_NOISE_MODELS = ("absolute", "relative")


def _noise_std(robot: Robot, tension_std: float | npt.ArrayLike | None, noise: str,
               t: Array) -> tuple[Array, bool]:
    """σ_t per cable (m,) or per sample and cable (N, m) [N], and whether its scale is known.

    noise "absolute": σ_t = tension_std [N] (scalar or (m,)); "relative": σ_t,k,i = tension_std
    × |t_k,i| (tension_std a fraction, e.g. 0.01 for 1 %), i.e. a noise proportional to the
    measured tension; with tension_std None the shape (1 or |t|) is used and the scale is
    estimated from the residuals."""
    if noise not in _NOISE_MODELS:
        raise InvalidInputError(f"unknown tension noise model '{noise}', expected one of "
                                f"{list(_NOISE_MODELS)}", "tension_noise")
    if noise == "absolute":
        return _tension_std(robot, tension_std)
    scale, known = _tension_std(robot, 1.0 if tension_std is None else tension_std)
    shape = np.maximum(np.abs(t), 1e-9 * max(float(np.abs(t).max(initial=0.0)), 1.0))
    return scale * shape, (tension_std is not None) and known


def _tension_std(robot: Robot, tension_std: float | npt.ArrayLike | None) -> tuple[Array, bool]:
    if tension_std is None:
        return np.ones(robot.m), False
    s = np.broadcast_to(np.asarray(tension_std, dtype=float), (robot.m,)).copy()
    if not np.all(s > 0) or not np.all(np.isfinite(s)):
        raise InvalidInputError("must be positive and finite", "tension_std")
    return s, True


def _motion(value: npt.ArrayLike | None, n: int, field: str) -> Array | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float).reshape(-1, 6)
    if arr.shape[0] != n or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"expected finite shape ({n}, 6)", field)
    return arr


def _spd_solve(A: Array, B: Array) -> Array:
    """A⁻¹ B for a small symmetric positive definite A (LAPACK dposv: ~1 µs, a quarter of
    numpy.linalg.solve's call overhead); general solve if A is not positive definite."""
    _, x, info = lapack.dposv(A, B)
    if info != 0:
        return np.asarray(np.linalg.solve(A, B), dtype=float)
    return np.asarray(x, dtype=float)


def _eigh(A: Array) -> tuple[Array, Array]:
    """Eigenvalues (ascending) and eigenvectors of a small symmetric matrix (LAPACK dsyevd)."""
    w, v, info = lapack.dsyevd(A)
    if info != 0:
        w, v = np.linalg.eigh(A)
    return np.asarray(w, dtype=float), np.asarray(v, dtype=float)


@dataclass(frozen=True, eq=False)
class _Information:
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


def _known_dynamics(robot: Robot, X: Array, G: Array, acc: Array | None, twist: Array | None,
                    theta_ref: Array | None) -> Array:
    """b (N, 6) = dynamic_wrench(reference load) + G θ_ref: the part of the cable wrench not
    linear in θ (rotational inertia about P, module docstring), for the reference load θ_ref
    (None: the nominal platform). Zero without a known platform (mass ≤ 0)."""
    if theta_ref is None:
        if robot.platform.mass <= 0:
            return np.zeros(X.shape)
        mass, com = None, None
        theta_ref = _prior(robot, None)
    else:
        mass, com = float(theta_ref[0]), theta_ref[1:] / float(theta_ref[0])
    D = dynamic_wrench(robot, X, twist, acc, mass=mass, com=com, coriolis=twist is not None)
    return D + G @ theta_ref


def _information(robot: Robot, X: Array, t: Array, model: str, sigma_t: Array,
                 acc: Array | None, twist: Array | None,
                 theta_ref: Array | None = None) -> _Information:
    """Per-sample information of N samples (vectorised; any motion)."""
    W, _ = kernel(robot, "II" if model == "II" else "I").batch(X)  # (N, 6, m)
    R = euler_xyz_to_matrix(X[:, 3:])
    y = -np.einsum("nij,nj->ni", W, t)
    if acc is None and twist is None:
        G = regressor(R)
    else:
        a = np.zeros_like(X) if acc is None else acc
        G = regressor(R, a[:, :3], a[:, 3:], None if twist is None else twist[:, 3:])
        y = y + _known_dynamics(robot, X, G, acc, twist, theta_ref)
    s2 = sigma_t**2 if sigma_t.ndim == 1 else (sigma_t**2)[:, None, :]
    Sigma = (W * s2) @ np.swapaxes(W, -1, -2)
    QGy = np.linalg.solve(Sigma, np.concatenate([G, y[..., None]], axis=-1))  # (N, 6, 5)
    GT = np.swapaxes(G, -1, -2)
    return _Information(
        G=G, y=y,
        H=GT @ QGy[..., :4],
        f=np.einsum("nji,nj->ni", G, QGy[..., 4]),
        S=np.einsum("nj,nj->n", y, QGy[..., 4]),
        Hu=GT @ G,
        fu=np.einsum("nji,nj->ni", G, y),
        Su=np.einsum("nj,nj->n", y, y),
    )


_MINUS_ONE = np.array([-1.0])
_PERM = np.array([0, 1, 5, 2, 3, 4])  # rows without θ first (o = 0, 1, 5), then rows 2–4
_BINV = np.linalg.inv(_B)


@dataclass(frozen=True, eq=False)
class _Static:
    """One static sample. Rows o = (0, 1, 5) of G are zero, rows 2–4 are B u; the GLS estimate of
    μ = B u is the conditional mean μ̂ = y₃ − Σ₃ₒ Σₒₒ⁻¹ yₒ with covariance C = Σ₃₃ − Σ₃ₒ Σₒₒ⁻¹ Σₒ₃
    (Schur complement) and weighted residual yₒᵀ Σₒₒ⁻¹ yₒ: one 3×3 solve per sample."""

    R: tuple[float, ...]  # R row-major (9,)
    y: Array  # (6,) −W t (natural row order)
    C: Array  # (3, 3)
    mu: Array  # (3,) μ̂
    r3: Array  # (3,) y₃ − μ̂ (rows 2–4 of the residual at the GLS optimum)
    wrss: float  # yₒᵀ Σₒₒ⁻¹ yₒ


def _static_sample(kern: WrenchKernel, X: Array, t: Array, s2: Array, neg_inv_s2: Array
                   ) -> _Static:
    x = X.tolist()
    W, _ = kern.single(x)
    Wp = W[_PERM]
    M = np.empty((W.shape[1], 7))
    M[:, :6] = Wp.T
    M[:, 6] = t * neg_inv_s2
    Z = (Wp * s2) @ M  # [Σ_y (permuted) | y (permuted)]
    sol = _spd_solve(Z[:3, :3], Z[:3, 3:])  # Σₒₒ⁻¹ [Σₒ₃ | yₒ]
    D = Z[3:, :3] @ sol
    r3 = D[:, 3]
    y = np.empty(6)
    y[_PERM] = Z[:, 6]
    return _Static(rotation_tuple(x[3], x[4], x[5]), y, Z[3:, 3:6] - D[:, :3], Z[3:, 6] - r3, r3,
                   float(Z[:3, 6] @ sol[:, 3]))


# Compiled static sample: one CasADi Function (W from the symbolic IGM, the Schur-complement GLS,
# the augmented information and the single-sample estimate) evaluated through a FunctionBuffer,
# whose call costs ~1 µs where an ordinary CasADi call with numpy conversion costs 15–50 µs.
# Output layout (flat float vector):
_O_THETA, _O_COVMS, _O_WRSS, _O_RES, _O_RSQ = 0, 4, 20, 21, 22
_O_K, _O_G3, _O_Y, _O_R, _O_YO, _O_C, _O_MU = 23, 73, 85, 91, 100, 101, 110
_O_SIZE = 113


@lru_cache(maxsize=64)
def _static_function(robot: Robot, model: str) -> ca.Function:
    """F(X (6), t (m), σ_t² (m), θ_prior (4)) -> flat (113,) vector (layout above).

    θ, covms: the single-sample estimate and the covariance of [m, s] for σ = 1 (the CoM
    component along Rᵀz at the prior, its variance still to be set to inf); wrss = yₒᵀΣₒₒ⁻¹yₒ;
    res = ‖r‖_∞, rsq = ‖r‖²; K = [[G | μ̂]ᵀ C⁻¹ [G | μ̂] + wrss e₅e₅ᵀ, [G | y]ᵀ[G | y]] (2, 5, 5)
    (augmented information, weighted / unweighted; rows 2–4 of G only); G3 (3, 4); y (6,); R (9,)
    row-major; max |yₒ|; C (3, 3); μ̂ (3)."""
    m = robot.m
    X = ca.SX.sym("X", 6)
    t = ca.SX.sym("t", m)
    s2 = ca.SX.sym("s2", m)
    prior = ca.SX.sym("prior", 4)
    _, _, W = geometry_sym(robot, X, model)
    R = rotation_xyz(X[3:6])
    Wp = ca.vertcat(W[0, :], W[1, :], W[5, :], W[2, :], W[3, :], W[4, :])
    Sig = (Wp @ ca.diag(s2)) @ Wp.T
    yp = -(Wp @ t)
    yo, y3 = yp[:3], yp[3:]
    sol = ca.solve(Sig[:3, :3], ca.horzcat(Sig[:3, 3:], yo))
    D = Sig[3:, :3] @ sol
    C = Sig[3:, 3:] - D[:, :3]
    C = 0.5 * (C + C.T)
    r3 = D[:, 3]
    mu = y3 - r3
    wrss = ca.dot(yo, sol[:, 3])
    g = GRAVITY
    G3 = ca.vertcat(ca.horzcat(-g, 0, 0, 0), ca.horzcat(0, -g * R[1, :]),
                    ca.horzcat(0, g * R[0, :]))
    Ga = ca.horzcat(G3, mu)
    e5 = ca.DM.zeros(5, 5)
    e5[4, 4] = 1.0
    Kw = Ga.T @ ca.solve(C, Ga) + wrss * e5
    Gy = ca.horzcat(G3, y3)
    Ku = Gy.T @ Gy + ca.dot(yo, yo) * e5
    Binv = ca.DM(_BINV)
    u = Binv @ mu
    vz = ca.dot(R[2, :].T, prior[1:])
    h = R[0, :].T * u[1] + R[1, :].T * u[2] + R[2, :].T * vz
    theta = ca.vertcat(u[0], h)
    J = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(ca.SX.zeros(3, 1), R[0, :].T, R[1, :].T))
    JB = J @ Binv
    cov_theta = JB @ C @ JB.T
    mass = theta[0]
    mi = ca.if_else(ca.fabs(mass) > 1e-12, 1.0 / mass, 1e12)
    com = h * mi
    Jd = ca.vertcat(ca.horzcat(1, 0, 0, 0), ca.horzcat(-com * mi, mi * ca.SX.eye(3)))
    covms = Jd @ cov_theta @ Jd.T
    r = ca.vertcat(yo, r3)
    y = ca.vertcat(yp[0], yp[1], yp[3:6], yp[2])
    out = ca.vertcat(
        theta, ca.vec(covms.T), wrss, ca.mmax(ca.fabs(r)), ca.dot(r, r),
        ca.vec(Kw.T), ca.vec(Ku.T), ca.vec(G3.T), y, ca.vec(R.T), ca.mmax(ca.fabs(yo)),
        ca.vec(C.T), mu,
    )
    assert out.numel() == _O_SIZE
    return ca.Function(f"payload_static_{model}", [X, t, s2, prior], [out])


class _StaticBuffer:
    """A FunctionBuffer of :func:`_static_function` with its own input/output arrays (one per
    thread or per estimator: not thread-safe)."""

    def __init__(self, robot: Robot, model: str) -> None:
        fun = _static_function(robot, "II" if model == "II" and robot.has_pulleys else "I")
        self.X = np.zeros(6)
        self.t = np.zeros(robot.m)
        self.s2 = np.ones(robot.m)
        self.prior = np.zeros(4)
        self.out = np.zeros(_O_SIZE)
        self._buf, self._eval = fun.buffer()
        for k, a in enumerate((self.X, self.t, self.s2, self.prior)):
            # (the casadi stubs declare a size argument the runtime binding does not take)
            self._buf.set_arg(k, memoryview(a))  # type: ignore[call-arg, arg-type]
        self._buf.set_res(0, memoryview(self.out))  # type: ignore[call-arg, arg-type]

    def __call__(self, X: Array, t: Array) -> bool:
        """Evaluate at (X, t) with the stored σ_t² and prior; False if the result is not finite
        (e.g. an anchor on a swivel axis: the caller falls back to the numpy path)."""
        self.X[:] = X
        self.t[:] = t
        self._eval()
        return math.isfinite(float(self.out.sum()))


@lru_cache(maxsize=1)
def _post_function() -> ca.Function:
    """F(K (2·25), V (16), w (4), θ_prior (4)) -> [θ (4), covms (16), rss, uss] for the
    recursive estimator: cov_θ = V diag(w) Vᵀ (w = 1/λ on the observable eigen-directions,
    0 on the null space), θ = θ_p + cov_θ (f − H θ_p), covms = D cov_θ Dᵀ (delta method, σ = 1),
    rss / uss = θₐᵀ K θₐ (θₐ = [θ, −1], weighted / unweighted). Matrices row-major."""
    Kin = ca.SX.sym("K", 50)
    Vin = ca.SX.sym("V", 16)
    w = ca.SX.sym("w", 4)
    prior = ca.SX.sym("prior", 4)
    Kw = ca.reshape(Kin[:25], 5, 5).T
    Ku = ca.reshape(Kin[25:], 5, 5).T
    V = ca.reshape(Vin, 4, 4).T
    H, f = Kw[:4, :4], Kw[:4, 4]
    cov_theta = (V @ ca.diag(w)) @ V.T
    theta = prior + cov_theta @ (f - H @ prior)
    mass = theta[0]
    mi = ca.if_else(ca.fabs(mass) > 1e-12, 1.0 / mass, 1e12)
    com = theta[1:] * mi
    Jd = ca.vertcat(ca.horzcat(1, 0, 0, 0), ca.horzcat(-com * mi, mi * ca.SX.eye(3)))
    covms = Jd @ cov_theta @ Jd.T
    ta = ca.vertcat(theta, -1.0)
    out = ca.vertcat(theta, ca.vec(covms.T), ca.dot(ta, Kw @ ta), ca.dot(ta, Ku @ ta))
    return ca.Function("payload_post", [Kin, Vin, w, prior], [out])


class _PostBuffer:
    """FunctionBuffer of :func:`_post_function`; ``K`` (2, 5, 5) is the estimator's own state."""

    def __init__(self) -> None:
        self.K = np.zeros((2, 5, 5))
        self.V = np.zeros((4, 4))
        self.w = np.zeros(4)
        self.prior = np.zeros(4)
        self.out = np.zeros(22)
        self._buf, self.eval = _post_function().buffer()
        for k, a in enumerate((self.K, self.V, self.w, self.prior)):
            self._buf.set_arg(k, memoryview(a))  # type: ignore[call-arg, arg-type]
        self._buf.set_res(0, memoryview(self.out))  # type: ignore[call-arg, arg-type]


_TLS = threading.local()


def _thread_buffer(robot: Robot, model: str) -> _StaticBuffer:
    cache: dict[tuple[int, str], tuple[Robot, _StaticBuffer]] | None = getattr(_TLS, "c", None)
    if cache is None:
        cache = _TLS.c = {}
    key = (id(robot), model)
    hit = cache.get(key)
    if hit is not None and hit[0] is robot:
        return hit[1]
    if len(cache) > 32:
        cache.clear()
    buf = _StaticBuffer(robot, model)
    cache[key] = (robot, buf)
    return buf


def _static_G3(R: tuple[float, ...]) -> Array:
    """Rows 2–4 of G (3, 4) for a static sample: B Jᵀ."""
    g = GRAVITY
    return np.array(((-g, 0.0, 0.0, 0.0), (0.0, -g * R[3], -g * R[4], -g * R[5]),
                     (0.0, g * R[0], g * R[1], g * R[2])))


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


class _Solved(NamedTuple):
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
    lam, V = _eigh(H * (1.0 / c))
    lo, hi = float(lam[0]), float(lam[-1])
    if lo > _OBS_TOL * hi:  # full rank (the common case once orientations vary)
        cov_f = (V / (lam * c)) @ V.T
        theta_f = cov_f @ f
        if box is None or _inside(theta_f, box, min_mass):
            return _Solved(theta_f, cov_f, _ALL_OBSERVABLE, PayloadStatus.OK, 4)
    thr = _OBS_TOL * max(hi, 1e-300)
    lam_l = lam.tolist()
    keep_l = [v > thr for v in lam_l]
    keep = np.array(keep_l)
    cov = (V * np.array([1.0 / (v * c) if k else 0.0 for v, k in zip(lam_l, keep_l, strict=True)])
           ) @ V.T
    theta = cov @ (f - H @ prior)
    theta += prior
    return _bound(H, f, theta, cov, V, keep, sum(keep_l), prior, box, min_mass)


def _bound(
    H: Array, f: Array, theta: Array, cov: Array, V: Array, keep: npt.NDArray[np.bool_],
    rank: int,
    prior: Array, box: Array | None, min_mass: float,
) -> _Solved:
    """Observability flags from the null space V[:, ~keep], then the bounded QP if violated."""
    null = [j for j, k in enumerate(keep.tolist()) if not k]
    if not null:
        observable = np.ones(3, dtype=bool)
        status = PayloadStatus.OK
        Vu = V[:, :0]
    else:
        Vu = V[:, null]
        tol2 = _COMPONENT_TOL * _COMPONENT_TOL
        unobs = [sum(row[j] * row[j] for j in null) for row in V.tolist()]
        ok_m = unobs[0] < tol2
        observable = np.array([ok_m and v < tol2 for v in unobs[1:]])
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




def _estimate_single_compiled(
    robot: Robot, X: Array, t: Array, model: str, sigma_t: Array, known: bool,
    prior: Array, box: Array | None, min_mass: float,
) -> PayloadEstimate | None:
    """One static sample through the compiled function; None when the numpy path must take over
    (non-finite geometry, or a bound violated: the bounded QP lives there)."""
    b = _thread_buffer(robot, model)
    b.s2[:] = sigma_t * sigma_t
    b.prior[:] = prior
    if not b(X, t):
        return None
    out = b.out
    theta = out[:4].copy()
    if box is not None and not _inside(theta, box, min_mass):
        return None
    R6, R7, R8 = out[_O_R + 6 : _O_R + 9].tolist()
    obs_l = [abs(R6) < _COMPONENT_TOL, abs(R7) < _COMPONENT_TOL, abs(R8) < _COMPONENT_TOL]
    wrss, res, rsq = out[_O_WRSS : _O_WRSS + 3].tolist()
    sigma2 = 1.0 if known else max(wrss, 0.0) / 3.0
    cov = out[_O_COVMS : _O_COVMS + 16].reshape(4, 4) * sigma2
    status, com_status = _mask_unobservable(cov, obs_l, PayloadStatus.OK)
    std = np.sqrt(np.maximum(cov.diagonal(), 0.0))
    m = float(theta[0])
    mi = 1.0 / m if abs(m) > 1e-12 else 1e12
    return PayloadEstimate(
        mass=m, com=theta[1:] * mi, std_mass=float(std[0]), std_com=std[1:], covariance=cov,
        observable=np.array(obs_l), com_status=com_status, status=status, residual=res,
        sigma=math.sqrt(sigma2), samples=1.0, residual_rms=math.sqrt(max(rsq, 0.0)),
    )


def _estimate_single_static(
    robot: Robot, X: Array, t: Array, model: str, sigma_t: Array, known: bool,
    prior: Array, box: Array | None, min_mass: float,
) -> PayloadEstimate:
    """One static sample (numpy): θ = J u + n (n·θ_prior) from μ̂; the bounded QP only when a
    bound is violated. Same result as the generic path (tested)."""
    s2 = sigma_t * sigma_t
    st = _static_sample(kernel(robot, "II" if model == "II" else "I"), X, t, s2, -1.0 / s2)
    R = st.R
    mu0, mu1, mu2 = st.mu.tolist()
    g = GRAVITY
    m, u1, u2 = -mu0 / g, mu2 / g, -mu1 / g
    _, hx0, hy0, hz0 = prior.tolist()
    vz = R[6] * hx0 + R[7] * hy0 + R[8] * hz0  # (R h)_z kept at the prior
    theta = np.array((m, R[0] * u1 + R[3] * u2 + R[6] * vz, R[1] * u1 + R[4] * u2 + R[7] * vz,
                      R[2] * u1 + R[5] * u2 + R[8] * vz))
    obs = np.array((abs(R[6]) < _COMPONENT_TOL, abs(R[7]) < _COMPONENT_TOL,
                    abs(R[8]) < _COMPONENT_TOL))
    status = PayloadStatus.OK if obs.all() else PayloadStatus.PARTIALLY_OBSERVABLE
    wrss, r3 = st.wrss, st.r3
    if box is not None and not _inside(theta, box, min_mass):
        J = np.array(((1.0, 0.0, 0.0), (0.0, R[0], R[3]), (0.0, R[1], R[4]), (0.0, R[2], R[5])))
        JB = J @ _BINV
        cov_theta = JB @ st.C @ JB.T
        G3 = _static_G3(R)
        Ci = np.linalg.inv(st.C)
        H = G3.T @ Ci @ G3
        V = np.zeros((4, 4))
        V[1:, 3] = R[6:9]
        solved = _bound(H, H @ theta, theta, cov_theta, V, np.array([True, True, True, False]),
                        3, prior, box, min_mass)
        r3 = st.y[2:5] - G3 @ solved.theta
        d = st.mu - st.y[2:5] + r3  # μ̂ − G₃ θ_b
        wrss = wrss + float(d @ Ci @ d)
        est = _finish(solved, _sigma2(wrss, 3.0, known), 1.0, 1.0)
    else:
        # covariance of [m, s] = σ² (D J B⁻¹) C (D J B⁻¹)ᵀ, D the delta-method Jacobian
        mi = 1.0 / m if abs(m) > 1e-12 else 1e12
        sx, sy, sz = theta[1] * mi, theta[2] * mi, theta[3] * mi
        M = np.array(((1.0, 0.0, 0.0), (-sx * mi, R[0] * mi, R[3] * mi),
                      (-sy * mi, R[1] * mi, R[4] * mi), (-sz * mi, R[2] * mi, R[5] * mi))) @ _BINV
        sigma2 = _sigma2(wrss, 3.0, known)
        cov = (sigma2 * M) @ st.C @ M.T
        for k in range(3):
            if not obs[k]:
                cov[1 + k, :] = 0.0
                cov[:, 1 + k] = 0.0
                cov[1 + k, 1 + k] = np.inf
        std = np.sqrt(np.maximum(cov.diagonal(), 0.0))
        est = PayloadEstimate(
            mass=m, com=np.array((sx, sy, sz)), std_mass=float(std[0]), std_com=std[1:],
            covariance=cov, observable=obs,
            com_status=tuple(Observability.OBSERVABLE if o else Observability.UNOBSERVABLE
                             for o in obs.tolist()),  # type: ignore[arg-type]
            status=status, residual=1.0, sigma=math.sqrt(sigma2), samples=1.0,
        )
    y = st.y
    ro = (float(y[0]), float(y[1]), float(y[5]))
    r3l = r3.tolist()
    res = max(abs(v) for v in ro + tuple(r3l))
    rms = math.sqrt(sum(v * v for v in ro) + sum(v * v for v in r3l))
    return replace(est, residual=res, residual_rms=rms)


def _inside(theta: Array, box: Array, min_mass: float) -> bool:
    m, hx, hy, hz = theta.tolist()
    bx, by, bz = box.tolist()
    tol = 1e-12
    return (m >= min_mass and abs(hx) <= bx * m + tol and abs(hy) <= by * m + tol
            and abs(hz) <= bz * m + tol)




_STATUS_ALL = (Observability.OBSERVABLE,) * 3
_ALL_OBSERVABLE = np.ones(3, dtype=bool)
_ALL_OBSERVABLE.flags.writeable = False

ComStatus = tuple[Observability, Observability, Observability]


def _mask_unobservable(cov: np.ndarray, observable: list[bool], status_if_all: PayloadStatus
                       ) -> tuple[PayloadStatus, ComStatus]:
    """Give unobservable CoM components infinite variance in ``cov`` (4, 4), in place.

    Returns (status, per-component observability): ``status_if_all`` when every component is
    observable, else PARTIALLY_OBSERVABLE.
    """
    if all(observable):
        return status_if_all, _STATUS_ALL
    for k in range(3):
        if not observable[k]:
            cov[1 + k, :] = 0.0
            cov[:, 1 + k] = 0.0
            cov[1 + k, 1 + k] = np.inf
    x, y, z = (Observability.OBSERVABLE if o else Observability.UNOBSERVABLE for o in observable)
    return PayloadStatus.PARTIALLY_OBSERVABLE, (x, y, z)



def _finish(
    solved: _Solved,
    sigma2: float,
    residual: float,
    samples: float,
    residual_rms: float = float("nan"),
) -> PayloadEstimate:
    theta, obs = solved.theta, solved.observable
    m, hx, hy, hz = theta.tolist()
    mi = 1.0 / m if abs(m) > 1e-12 else 1e12
    sx, sy, sz = hx * mi, hy * mi, hz * mi
    com = np.array((sx, sy, sz))
    # delta method: [m, s] = φ(θ), dφ/dθ
    J = np.array(((1.0, 0.0, 0.0, 0.0), (-sx * mi, mi, 0.0, 0.0), (-sy * mi, 0.0, mi, 0.0),
                  (-sz * mi, 0.0, 0.0, mi)))
    cov = (sigma2 * J) @ solved.cov_theta @ J.T
    obs_l = obs.tolist()
    if all(obs_l):
        status_tuple = _STATUS_ALL
    else:
        for k in range(3):
            if not obs_l[k]:
                cov[1 + k, :] = 0.0
                cov[:, 1 + k] = 0.0
                cov[1 + k, 1 + k] = np.inf
        status_tuple = tuple(
            Observability.OBSERVABLE if o else Observability.UNOBSERVABLE for o in obs_l
        )  # type: ignore[assignment]
    std = np.sqrt(np.maximum(cov.diagonal(), 0.0))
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
        sigma=math.sqrt(sigma2),
        samples=samples,
        residual_rms=residual_rms,
    )


@lru_cache(maxsize=64)
def _defaults(robot: Robot) -> tuple[Array, Array, Array]:
    """(σ_t = 1 (m,), default prior θ (4,), box (3,)) of a robot, read-only, built once."""
    out = (np.ones(robot.m), _prior(robot, None), np.array(robot.platform.box, dtype=float))
    for a in out:
        a.flags.writeable = False
    return out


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
    twists: npt.ArrayLike | None = None,
    inertia_passes: int = 0,
    tension_noise: str = "absolute",
) -> PayloadEstimate:
    """Mass and CoM from N samples (one estimate over all of them; N = 1 is per sample).

    Args:
        robot: the robot (B_i, exit points, pulleys; platform.box for bounds, platform.com prior,
            platform mass/CoM/inertia as the known rotational inertia of the compensation).
        poses: (6,) or (N, 6) desired or estimated poses [m, rad].
        tensions: (m,) or (N, m) measured tensions [N] (force sensors, or
            :func:`tensions_from_torques`).
        model: geometric model of W, "I" (point exit points) or "II" (swivel pulleys).
        accelerations: optional (N, 6) [p̈ (m/s²), ω̇ (rad/s²)] (F_b) for inertial compensation.
        bounds: enforce m ≥ min_mass and CoM inside ``robot.platform.box`` (bounded QP if needed).
        tension_std: tension noise std σ_t [N] (scalar or (m,)); None: estimated from residuals.
        min_mass: lower mass bound [kg].
        prior_com: CoM prior (3,) [m] used for unobservable components (default platform.com).
        twists: optional (N, 6) [ṗ, ω] (F_b) [m/s, rad/s]: adds the centripetal and gyroscopic
            terms of the compensation (C v of Eq. 2.23).
        inertia_passes: with a motion given, re-evaluate the rotational inertia at the estimate
            this many times (module docstring); 0 keeps the nominal platform's.
        tension_noise: "absolute" (σ_t in N, the same for every sample) or "relative"
            (σ_t = tension_std × |t| per sample and cable, tension_std a fraction such as 0.01;
            None: the scale from the residuals). With noise proportional to the tension the
            absolute model weights the cables wrongly and its std is optimistic (≈ 10 % at
            1 % noise and 5 poses); the relative model is exact.
    Returns:
        PayloadEstimate (status, std, covariance, per-component observability).
    """
    model = check_model(model)
    _check_robot(robot)
    if tension_noise != "absolute":
        X, t = _validate(robot, poses, tensions)
        sigma_n, known = _noise_std(robot, tension_std, tension_noise, t)
        prior = _prior(robot, prior_com)
        box_r = np.asarray(robot.platform.box, dtype=float) if bounds else None
        if accelerations is None and twists is None and X.shape[0] == 1:
            return _estimate_single_static(robot, X[0], t[0], model, sigma_n[0], known, prior,
                                           box_r, min_mass)
        acc = _motion(accelerations, X.shape[0], "accelerations")
        twist = _motion(twists, X.shape[0], "twists")
        info = _information(robot, X, t, model, sigma_n, acc, twist)
        return _estimate_from(info, prior, box_r, min_mass, known)[0]
    if tension_std is None and prior_com is None:
        sigma_t, prior, box_d = _defaults(robot)
        known = False
    else:
        sigma_t, known = _tension_std(robot, tension_std)
        prior = _prior(robot, prior_com)
        box_d = np.asarray(robot.platform.box, dtype=float)
    box = box_d if bounds else None
    if accelerations is None and twists is None:
        single = _single_or_none(robot, poses, tensions)
        if single is not None:
            est = _estimate_single_compiled(robot, single[0], single[1], model, sigma_t, known,
                                            prior, box, min_mass)
            if est is not None:
                return est
            return _estimate_single_static(robot, single[0], single[1], model, sigma_t, known,
                                           prior, box, min_mass)
    X, t = _validate(robot, poses, tensions)
    acc = _motion(accelerations, X.shape[0], "accelerations")
    twist = _motion(twists, X.shape[0], "twists")
    if inertia_passes < 0:
        raise InvalidInputError("must be ≥ 0", "inertia_passes")
    info = _information(robot, X, t, model, sigma_t, acc, twist)
    est, theta = _estimate_from(info, prior, box, min_mass, known)
    moving = acc is not None or twist is not None
    for _ in range(inertia_passes if moving else 0):
        if not theta[0] > 0:
            break
        info = _information(robot, X, t, model, sigma_t, acc, twist, theta_ref=theta)
        est, theta = _estimate_from(info, prior, box, min_mass, known)
    return est


def _estimate_from(info: _Information, prior: Array, box: Array | None, min_mass: float,
                   known: bool) -> tuple[PayloadEstimate, Array]:
    n = info.G.shape[0]
    H, f, S = info.H.sum(axis=0), info.f.sum(axis=0), float(info.S.sum())
    solved = _solve_information(H, f, prior, box, min_mass)
    th = solved.theta
    r = info.y - info.G @ th
    rss = max(S - 2.0 * float(th @ f) + float(th @ H @ th), 0.0)
    dof = 6 * n - solved.rank
    rms = math.sqrt(float(np.sum(r * r)) / n)
    est = _finish(solved, _sigma2(rss, dof, known), float(np.abs(r).max()), float(n), rms)
    return est, th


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
    twists: npt.ArrayLike | None = None,
    tension_noise: str = "absolute",
) -> PayloadSeries:
    """Per-sample (window = 1) or sliding-window estimates along N samples, vectorised.

    Sample k's estimate uses samples max(0, k − window + 1) … k (a causal window). Args as in
    :func:`estimate_payload` (nominal rotational inertia). The std uses σ_t when given, else the
    residual scale of the window.
    """
    model = check_model(model)
    _check_robot(robot)
    if window < 1:
        raise InvalidInputError("must be ≥ 1", "window")
    X, t = _validate(robot, poses, tensions)
    n = X.shape[0]
    sigma_t, known = _noise_std(robot, tension_std, tension_noise, t)
    acc = _motion(accelerations, n, "accelerations")
    twist = _motion(twists, n, "twists")
    info = _information(robot, X, t, model, sigma_t, acc, twist)

    def windowed(a: Array) -> Array:
        c = np.cumsum(a, axis=0)
        out = c.copy()
        out[window:] = c[window:] - c[:-window]
        return out

    H, f, S = windowed(info.H), windowed(info.f), windowed(info.S)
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

    Residuals (``update`` and ``estimate`` report the same): ``residual`` = ‖G θ − y‖_∞ of the
    latest sample under the current estimate; ``residual_rms`` = the forgetting-weighted RMS of
    the per-sample residual norm ‖G_k θ − y_k‖₂ over the memory, √(Σ λʲ ‖r‖² / Σ λʲ), kept
    exactly from unweighted accumulators (Σ λʲ GᵀG, Gᵀy, yᵀy).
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
        _check_robot(robot)
        self.robot = robot
        self.model = check_model(model)
        self.forgetting = float(forgetting)
        self.bounds = bounds
        self.min_mass = min_mass
        self._sigma_t, self._known = _tension_std(robot, tension_std)
        self._s2 = self._sigma_t**2
        self._nis2 = -1.0 / self._s2
        self._prior = _prior(robot, prior_com)
        self._box = np.asarray(robot.platform.box, dtype=float) if bounds else None
        self._kernel = kernel(robot, "II" if self.model == "II" else "I")
        self._make_buffers(np.zeros((2, 5, 5)))
        self.reset()

    def _make_buffers(self, K: Array) -> None:
        self._buffer = _StaticBuffer(self.robot, self.model)
        self._buffer.s2[:] = self._s2
        self._buffer.prior[:] = self._prior
        self._post = _PostBuffer()
        self._post.prior[:] = self._prior
        self._post.K[...] = K
        self._K = self._post.K  # the accumulated information lives in the buffer's input

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_buffer"], state["_post"]  # CasADi FunctionBuffers do not pickle
        state["_K"] = self._K.copy()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_buffers(state["_K"])

    def reset(self) -> None:
        """Forget every sample."""
        # Augmented information, weighted (K[0]) and unweighted (K[1]):
        # K = Σ λʲ [G | y]ᵀ Q [G | y] (5×5, Q = Σ_y⁻¹ resp. I), so H = K[:4, :4], f = K[:4, 4],
        # yᵀQy = K[4, 4], and the residual quadratic form at θ is θₐᵀ K θₐ with θₐ = [θ, −1].
        self._K[...] = 0.0
        self._count = 0.0
        self._last: tuple[Array, Array, float] | None = None  # latest (G (k,4), y (k,), ‖yₒ‖∞)

    @property
    def samples(self) -> float:
        """Effective number of samples in memory (Σ λ^k)."""
        return self._count

    def update(
        self,
        pose: npt.ArrayLike,
        tensions: npt.ArrayLike,
        acceleration: npt.ArrayLike | None = None,
        twist: npt.ArrayLike | None = None,
    ) -> PayloadEstimate:
        """Add one sample (pose (6,), tensions (m,), optional acceleration [p̈, ω̇] (6,) and twist
        [ṗ, ω] (6,), F_b) and re-estimate. A static sample is one compiled CasADi evaluation
        (FunctionBuffer) plus a 4×4 numpy solve; with a motion, the vectorised numpy path."""
        lam = self.forgetting
        single = None
        if acceleration is None and twist is None:
            single = _single_or_none(self.robot, pose, tensions)
        if single is not None and self._buffer(single[0], single[1]):
            out = self._buffer.out
            new = out[_O_K:_O_G3].reshape(2, 5, 5)
            self._last = (out[_O_G3:_O_Y].reshape(3, 4).copy(), out[_O_Y + 2 : _O_Y + 5].copy(),
                          float(out[_O_YO]))
            n_new = 1.0
        elif single is not None:  # numpy fallback (singular model-II geometry in the compiled path)
            new = np.empty((2, 5, 5))
            st = _static_sample(self._kernel, single[0], single[1], self._s2, self._nis2)
            y = st.y
            R = st.R
            g = GRAVITY
            mu0, mu1, mu2 = st.mu.tolist()
            Ga = np.array(((-g, 0.0, 0.0, 0.0, mu0), (0.0, -g * R[3], -g * R[4], -g * R[5], mu1),
                           (0.0, g * R[0], g * R[1], g * R[2], mu2)))
            GaT = Ga.T
            np.matmul(GaT, _spd_solve(st.C, Ga), out=new[0])
            new[0, 4, 4] += st.wrss
            Gy = Ga.copy()
            Gy[:, 4] = y3 = y[2:5]
            np.matmul(Gy.T, Gy, out=new[1])
            yo0, yo1, yo5 = float(y[0]), float(y[1]), float(y[5])
            new[1, 4, 4] += yo0 * yo0 + yo1 * yo1 + yo5 * yo5
            self._last = (Gy[:, :4], y3, max(abs(yo0), abs(yo1), abs(yo5)))
            n_new = 1.0
        else:
            new = np.empty((2, 5, 5))
            X, t = _validate(self.robot, pose, tensions)
            acc = _motion(acceleration, X.shape[0], "acceleration")
            tw = _motion(twist, X.shape[0], "twist")
            info = _information(self.robot, X, t, self.model, self._sigma_t, acc, tw)
            for q, (H, f, S) in enumerate(((info.H, info.f, info.S),
                                           (info.Hu, info.fu, info.Su))):
                new[q, :4, :4] = H.sum(axis=0)
                new[q, :4, 4] = new[q, 4, :4] = f.sum(axis=0)
                new[q, 4, 4] = S.sum()
            self._last = (info.G.reshape(-1, 4), info.y.reshape(-1), 0.0)
            n_new = float(X.shape[0])
        if lam != 1.0:
            self._K *= lam
        self._K += new
        self._count = lam * self._count + n_new
        return self.estimate()

    def estimate(self) -> PayloadEstimate:
        """Current estimate without adding a sample (residuals as in the class docstring)."""
        if self._count == 0.0 or self._last is None:
            nan3 = np.full(3, np.nan)
            return PayloadEstimate(
                mass=float("nan"), com=nan3, std_mass=float("inf"), std_com=np.full(3, np.inf),
                covariance=np.full((4, 4), np.inf), observable=np.zeros(3, dtype=bool),
                com_status=(Observability.UNOBSERVABLE,) * 3,  # type: ignore[arg-type]
                status=PayloadStatus.NO_DATA, residual=float("nan"), sigma=float("nan"),
                samples=0.0, residual_rms=float("nan"),
            )
        fast = self._estimate_compiled()
        if fast is not None:
            return fast
        K = self._K[0]
        solved = _solve_information(K[:4, :4], K[:4, 4], self._prior, self._box, self.min_mass)
        th = np.concatenate((solved.theta, _MINUS_ONE))
        rss, uss = ((self._K @ th) @ th).tolist()
        dof = 6 * self._count - solved.rank
        G, y, yo = self._last
        res = max(max(map(abs, (y - G @ solved.theta).tolist())), yo)
        return _finish(solved, _sigma2(max(rss, 0.0), dof, self._known), res, self._count,
                       math.sqrt(max(uss, 0.0) / self._count))

    def _estimate_compiled(self) -> PayloadEstimate | None:
        """estimate() through LAPACK dsyevd + one compiled evaluation; None when a bound is
        violated (the generic path has the bounded QP)."""
        pb = self._post
        H = self._K[0, :4, :4]
        c = float(H[0, 0])
        if not c > 1e-300:
            c = 1.0
        lam, V = _eigh(H * (1.0 / c))
        lam_l = lam.tolist()
        thr = _OBS_TOL * max(lam_l[3], 1e-300)
        keep = [v > thr for v in lam_l]
        pb.V[...] = V
        pb.w[:] = [1.0 / (v * c) if k else 0.0 for v, k in zip(lam_l, keep, strict=True)]
        pb.eval()
        out = pb.out
        theta = out[:4].copy()
        if self._box is not None and not _inside(theta, self._box, self.min_mass):
            return None
        rank = sum(keep)
        rss, uss = float(out[20]), float(out[21])
        dof = 6 * self._count - rank
        sigma2 = _sigma2(max(rss, 0.0), dof, self._known)
        cov = out[4:20].reshape(4, 4) * sigma2
        if rank == 4:
            obs_l = [True, True, True]
        else:
            null = [j for j, k in enumerate(keep) if not k]
            tol2 = _COMPONENT_TOL * _COMPONENT_TOL
            unobs = [sum(row[j] * row[j] for j in null) for row in V.tolist()]
            obs_l = [unobs[0] < tol2 and v < tol2 for v in unobs[1:]]
        status, com_status = _mask_unobservable(
            cov, obs_l, PayloadStatus.OK if rank == 4 else PayloadStatus.PARTIALLY_OBSERVABLE)
        std = np.sqrt(np.maximum(cov.diagonal(), 0.0))
        assert self._last is not None
        G, y, yo = self._last
        res = max(max(map(abs, (y - G @ theta).tolist())), yo)
        m = float(theta[0])
        mi = 1.0 / m if abs(m) > 1e-12 else 1e12
        return PayloadEstimate(
            mass=m, com=theta[1:] * mi, std_mass=float(std[0]), std_com=std[1:],
            covariance=cov, observable=np.array(obs_l), com_status=com_status, status=status,
            residual=res, sigma=math.sqrt(sigma2), samples=self._count,
            residual_rms=math.sqrt(max(uss, 0.0) / self._count),
        )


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

