"""Payload estimation for the 3-DoF robots: a point mass and a planar platform.

The cables produce W t = 𝕀_p v̇ + C v − w_g in the robot's own rows (``robot.wrench_rows``,
:func:`models.dynamics.dynamic_wrench`); with a = p̈ − g (g the robot's gravity vector,
``robot.gravity``) that wrench is linear in the unknowns:

* point mass (rows fx fy fz): W t = m a, θ = [m]. The CoM of a point is not a parameter.
* planar platform (rows fx fy mz, R = R_z(θ), r = R h the first moment in F_b, h = m s,
  α = θ̈ the angular acceleration, the twist taken as zero):

      f_x = m a_x − α r_y,     f_y = m a_y + α r_x,     m_z = r_x a_y − r_y a_x + J α,

  θ = [m, h_x, h_y, J], J = I_zz about P (the inertia about the plane's normal through the
  platform origin: the CoM's inertia plus m (s_x² + s_y²)). The CoM component along the normal,
  s_z, never enters the in-plane rows: it is not identifiable on a planar robot.

Each sample k gives y_k = W_k t_k = G_k θ (dof equations); the estimate is the generalised
least squares over the samples with Σ_y = W diag(σ_t²) Wᵀ, the information H = Σ Gᵀ Σ_y⁻¹ G.
Directions of θ that the data do not excite (eigenvalues of H below 1e-10 of the largest: e.g.
the mass of a horizontal planar robot at rest, whose weight the plane carries; J without an
angular acceleration; the CoM of a vertical planar robot seen at one orientation only) keep the
prior (the robot's nominal platform) and are reported unobservable with an infinite std. The
covariance of θ is H⁺ (σ_t given) or σ̂² H⁺ with σ̂² = rss / (dof N − rank H) (σ_t estimated
from the residuals); the CoM's std follows by the delta method s = h / m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel, check_planar_rates, on_plane, wrench_matrix
from models.robot import GRAVITY, Robot
from solvers.estimation.payload.inputs import validate
from solvers.estimation.payload.model import Observability, PayloadStatus
from solvers.estimation.sag import check_tension_at, measured_cables

Array = npt.NDArray[np.float64]
#: relative eigenvalue of H below which a direction of θ is not identified
REL_TOL = 1e-10


@dataclass(frozen=True, eq=False)
class ReducedPayloadEstimate:
    """The 3-DoF estimate.

    parameters (p,) names of θ ("mass", "first_moment_x", "first_moment_y", "inertia_normal");
    theta (p,) [kg, kg·m, kg·m, kg·m²]; covariance (p, p) of θ (inf rows where unobservable);
    observable (p,) bool per parameter; mass [kg], std_mass [kg] (inf: unobservable);
    com (3,) in F_p [m] and std_com (3,) [m]: planar x, y from h / m (z: None, never
    identifiable), a point mass None; inertia_normal (planar J about P) [kg·m²] and its std;
    status; residual ‖G θ − y‖_∞ [N, N·m]; sigma the noise scale used [N]; samples N.
    """

    parameters: tuple[str, ...]
    theta: Array
    covariance: Array
    observable: Array
    mass: float
    std_mass: float
    com: tuple[float | None, float | None, float | None]
    std_com: tuple[float | None, float | None, float | None]
    com_observable: tuple[bool, bool, bool]
    inertia_normal: float | None
    std_inertia_normal: float | None
    status: PayloadStatus
    residual: float
    sigma: float
    samples: int

    @property
    def com_status(self) -> tuple[Observability, Observability, Observability]:
        o, u = Observability.OBSERVABLE, Observability.UNOBSERVABLE
        return (
            o if self.com_observable[0] else u,
            o if self.com_observable[1] else u,
            o if self.com_observable[2] else u,
        )


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """Names of θ for this robot (module doc)."""
    if robot.motion == "point_mass":
        return ("mass",)
    if robot.motion == "planar":
        return ("mass", "first_moment_x", "first_moment_y", "inertia_normal")
    raise UnsupportedError(
        "the 3-DoF payload model serves point-mass and planar robots; a "
        "spatial platform has its own estimator",
        "robot",
    )


def reduced_regressor(robot: Robot, poses: Array, accelerations: Array | None) -> Array:
    """G (N, dof, p) with W t = G θ at poses (N, 6) and accelerations (N, 6) or None (rest)."""
    n = poses.shape[0]
    acc = np.zeros((n, 6)) if accelerations is None else accelerations
    g = np.asarray(robot.gravity if robot.planar else [0.0, 0.0, -GRAVITY], dtype=float)
    a = acc[:, :3] - g  # p̈ − g (N, 3)
    if robot.motion == "point_mass":
        return a[:, :, None]
    theta, alpha = poses[:, 5], acc[:, 5]
    c, s = np.cos(theta), np.sin(theta)
    G = np.zeros((n, 3, 4))
    # r = R h: r_x = c h_x − s h_y, r_y = s h_x + c h_y
    G[:, 0, 0], G[:, 1, 0] = a[:, 0], a[:, 1]
    G[:, 0, 1], G[:, 0, 2] = -alpha * s, -alpha * c  # − α r_y
    G[:, 1, 1], G[:, 1, 2] = alpha * c, -alpha * s  # + α r_x
    G[:, 2, 1] = c * a[:, 1] - s * a[:, 0]  # r_x a_y − r_y a_x, the h_x part
    G[:, 2, 2] = -s * a[:, 1] - c * a[:, 0]  # … the h_y part
    G[:, 2, 3] = alpha
    return G


def prior_theta(robot: Robot) -> Array:
    """θ of the nominal platform: its mass (1 kg if unknown), first moment and J about P."""
    m = robot.platform.mass if robot.platform.mass > 0 else 1.0
    if robot.motion == "point_mass":
        return np.array([m])
    sx, sy = float(robot.platform.com[0]), float(robot.platform.com[1])
    J = float(robot.platform.inertia[2, 2]) * (
        m / robot.platform.mass if robot.platform.mass > 0 else 1.0
    )
    return np.array([m, m * sx, m * sy, J + m * (sx * sx + sy * sy)])


def estimate_payload_reduced(
    robot: Robot,
    poses: npt.ArrayLike,
    tensions: npt.ArrayLike,
    *,
    model: GeometricModel = "I",
    accelerations: npt.ArrayLike | None = None,
    tension_std: float | None = None,
    tension_at: str = "exit",
) -> ReducedPayloadEstimate:
    """Mass (and for a planar robot the in-plane CoM and J) from N samples (module doc).

    Args:
        poses (N, 6) [m, rad] (planar: on the plane); tensions (N, m) [N] measured;
        accelerations (N, 6) [m/s², rad/s²] in F_b or None (static samples);
        tension_std σ_t [N] (None: the scale is estimated from the residuals);
        tension_at where a sagging robot's tensions are measured, "exit" or "anchor": each
        cable's catenary then gives its pull on the platform, y the sum of those pulls and
        W their Jacobian in the measured tensions (:mod:`solvers.estimation.sag`).
    Raises:
        UnsupportedError: a spatial robot; InvalidInputError: shapes, non-finite values.
    """
    names = parameter_names(robot)
    X, t = validate(robot, poses, tensions)
    n = X.shape[0]
    acc = None
    if accelerations is not None:
        acc = np.asarray(accelerations, dtype=float).reshape(-1, 6)
        if acc.shape[0] != n or not np.all(np.isfinite(acc)):
            raise InvalidInputError(f"expected finite shape ({n}, 6)", "accelerations")
        check_planar_rates(robot, acc, "accelerations")
    if tension_std is not None and not (np.isfinite(tension_std) and tension_std > 0):
        raise InvalidInputError("must be finite and > 0 [N]", "tension_std")
    on_plane(robot, X, "poses")
    check_tension_at(tension_at)
    if robot.sags:
        mc = measured_cables(robot, X, t, model, tension_at)
        W = robot.rows_of(mc.jacobian, axis=-2)
        y = robot.rows_of(mc.wrench)
    else:
        W = np.asarray(wrench_matrix(robot, X, model)).reshape(n, robot.dof, robot.m)
        y = np.einsum("kdm,km->kd", W, t)
    G = reduced_regressor(robot, X, acc)
    Sy = np.einsum("kdm,kem->kde", W, W)  # Σ_y / σ² (unit cable noise)
    Si = np.linalg.pinv(Sy, hermitian=True)
    H = np.einsum("kdp,kde,keq->pq", G, Si, G)
    f = np.einsum("kdp,kde,ke->p", G, Si, y)
    prior = prior_theta(robot)
    lam, V = np.linalg.eigh(H)
    keep = lam > REL_TOL * max(float(lam.max(initial=0.0)), 1e-300)
    Vo = V[:, keep]
    theta = prior.copy()
    if Vo.shape[1]:
        theta = prior + Vo @ ((Vo.T @ (f - H @ prior)) / lam[keep])
    resid = np.einsum("kdp,p->kd", G, theta) - y
    rss = float(np.einsum("kd,kde,ke->", resid, Si, resid))
    rank = int(keep.sum())
    dof = G.shape[1] * n - rank
    if tension_std is not None:
        sigma2 = float(tension_std) ** 2
    else:
        sigma2 = rss / dof if dof > 0 else 0.0
    Hplus = (Vo / lam[keep]) @ Vo.T
    cov = sigma2 * Hplus
    # a parameter is observable when it has no component along the unexcited directions
    Vn = V[:, ~keep]
    observable = np.all(np.abs(Vn) < 1e-8, axis=1) if Vn.size else np.ones(len(names), bool)
    std = np.where(observable, np.sqrt(np.maximum(np.diag(cov), 0.0)), np.inf)
    cov = np.where(np.outer(observable, observable), cov, np.inf)
    mass = float(theta[0])
    com: tuple[float | None, float | None, float | None] = (None, None, None)
    std_com: tuple[float | None, float | None, float | None] = (None, None, None)
    com_obs = (False, False, False)
    inertia = std_inertia = None
    if robot.planar:
        sx, sy = theta[1] / mass, theta[2] / mass
        # delta method: s = h / m, ∂s/∂m = −h/m², ∂s/∂h = 1/m
        out_std = []
        for i in (1, 2):
            if observable[0] and observable[i]:
                jac = np.zeros(len(names))
                jac[0], jac[i] = -theta[i] / mass**2, 1.0 / mass
                out_std.append(float(np.sqrt(max(jac @ (sigma2 * Hplus) @ jac, 0.0))))
            else:
                out_std.append(float("inf"))
        com, std_com = (float(sx), float(sy), None), (out_std[0], out_std[1], None)
        com_obs = (
            bool(observable[0] and observable[1]),
            bool(observable[0] and observable[2]),
            False,
        )
        inertia, std_inertia = float(theta[3]), float(std[3])
    status = PayloadStatus.OK if bool(observable.all()) else PayloadStatus.PARTIALLY_OBSERVABLE
    return ReducedPayloadEstimate(
        parameters=names,
        theta=theta,
        covariance=cov,
        observable=observable,
        mass=mass,
        std_mass=float(std[0]),
        com=com,
        std_com=std_com,
        com_observable=com_obs,
        inertia_normal=inertia,
        std_inertia_normal=std_inertia,
        status=status,
        residual=float(np.abs(resid).max(initial=0.0)),
        sigma=float(np.sqrt(sigma2)),
        samples=n,
    )


__all__ = [
    "ReducedPayloadEstimate",
    "estimate_payload_reduced",
    "parameter_names",
    "prior_theta",
    "reduced_regressor",
]
