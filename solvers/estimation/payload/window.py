"""Per-sample or sliding-window estimates along a trajectory, vectorised over the samples."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.estimation.casadi_models import check_model
from solvers.estimation.payload.inputs import (
    check_robot,
    motion,
    noise_std,
    platform_box,
    validate,
)
from solvers.estimation.payload.model import (
    PayloadSeries,
    fitted_tensions,
    information,
    nominal_theta,
)
from solvers.estimation.payload.solve import bound, outside
from solvers.estimation.payload.uncertainty import (
    COMPONENT_TOL,
    INFORMATION_FLOOR,
    OBS_TOL,
    guarded_mass,
    observability_status,
)
from solvers.estimation.sag import check_tension_at

Array = npt.NDArray[np.float64]

RELATIVE_SERIES_PASSES = 4  # re-weightings with the predicted tensions (relative noise)


def estimate_payload_series(
    robot: Robot,
    poses: npt.ArrayLike,
    tensions: npt.ArrayLike,
    *,
    window: int = 1,
    model: GeometricModel = "I",
    accelerations: npt.ArrayLike | None = None,
    bounds: bool = True,
    tension_std: float | npt.ArrayLike | None = None,
    min_mass: float = 1e-3,
    prior_com: npt.ArrayLike | None = None,
    twists: npt.ArrayLike | None = None,
    tension_noise: str = "absolute",
    tension_at: str = "exit",
) -> PayloadSeries:
    """Per-sample (window = 1) or sliding-window estimates along N samples, vectorised.

    Sample k's estimate uses samples max(0, k − window + 1) … k (a causal window). Args as in
    :func:`~solvers.estimation.payload.one_shot.estimate_payload` (nominal rotational inertia).
    The std uses σ_t when given, else the residual scale of the window. Relative noise: the
    weights are re-built from predicted tensions, as in ``estimate_payload`` (a fixed number of
    passes, ``RELATIVE_SERIES_PASSES``); sample j's come from the last window that contains it
    (ending at min(j + window − 1, N − 1)), the one with the most information about it, so a
    weight may use up to window − 1 later samples (this is a batch over stored samples; the
    on-line estimator is :class:`~.recursive.RecursivePayloadEstimator`). ``tension_at``:
    where a sagging robot's tensions are measured (``estimate_payload``).
    """
    model = check_model(model)  # at run time a caller may pass any string
    check_robot(robot)
    check_tension_at(tension_at)
    if window < 1:
        raise InvalidInputError("must be ≥ 1", "window")
    X, t = validate(robot, poses, tensions)
    n = X.shape[0]
    sigma_t, known = noise_std(robot, tension_std, tension_noise, t)
    acc = motion(accelerations, n, "accelerations")
    twist = motion(twists, n, "twists")
    info = information(robot, X, t, model, sigma_t, acc, twist, tension_at=tension_at)

    def windowed(a: Array) -> Array:
        c = np.cumsum(a, axis=0)
        out = c.copy()
        out[window:] = c[window:] - c[:-window]
        return out

    counts = np.minimum(np.arange(1, n + 1), window).astype(float)
    prior, box = nominal_theta(robot, prior_com), platform_box(robot, bounds)
    series = _solve_series(
        windowed(info.H),
        windowed(info.f),
        windowed(info.S),
        counts,
        prior,
        box,
        min_mass,
        known,
        window,
    )
    for _ in range(RELATIVE_SERIES_PASSES if tension_noise == "relative" else 0):
        last = np.minimum(np.arange(n) + window - 1, n - 1)
        theta = np.c_[series.mass, series.mass[:, None] * series.com][last]
        t_hat = fitted_tensions(robot, X, t, model, sigma_t, info, theta, tension_at)
        sigma_t, _ = noise_std(robot, tension_std, tension_noise, t_hat)
        info = information(robot, X, t, model, sigma_t, acc, twist, tension_at=tension_at)
        series = _solve_series(
            windowed(info.H),
            windowed(info.f),
            windowed(info.S),
            counts,
            prior,
            box,
            min_mass,
            known,
            window,
        )
    return series


def _solve_series(
    H: Array,
    f: Array,
    S: Array,
    counts: Array,
    prior: Array,
    box: Array | None,
    min_mass: float,
    known: bool,
    window: int,
) -> PayloadSeries:
    """Batched :func:`~.solve.solve_information` + delta method over N information sets
    (H (N, 4, 4), f (N, 4), S (N,), counts (N,) samples in each)."""
    n = H.shape[0]
    c = np.where(H[:, 0, 0] > INFORMATION_FLOOR, H[:, 0, 0], 1.0)  # information_scale, batched
    lam, V = np.linalg.eigh(H / c[:, None, None])
    keep = lam > OBS_TOL * np.maximum(lam[:, -1:], INFORMATION_FLOOR)  # observable_directions
    inv_l = np.where(keep, 1.0 / np.where(keep, lam, 1.0), 0.0)
    cov = (V * inv_l[:, None, :]) @ np.swapaxes(V, -1, -2) / c[:, None, None]
    theta = prior + np.einsum("nij,nj->ni", cov, f - H @ prior)
    unobs = np.sqrt(np.einsum("nik,nk->ni", V**2, (~keep).astype(float)))
    obs_theta = unobs < COMPONENT_TOL
    obs = obs_theta[:, 1:] & obs_theta[:, :1]
    rank = keep.sum(axis=1)
    status = [observability_status(bool(o.all())) for o in obs]
    if box is not None:
        for k in np.flatnonzero(outside(theta, box, min_mass)):
            solved = bound(
                H[k], f[k], theta[k], cov[k], V[k], keep[k].tolist(), prior, box, min_mass
            )
            theta[k] = solved.theta
            status[k] = solved.status
    rss = np.maximum(
        S - 2 * np.einsum("ni,ni->n", theta, f) + np.einsum("ni,nij,nj->n", theta, H, theta), 0.0
    )
    dof = 6 * counts - rank
    sigma2 = np.ones(n) if known else np.where(dof > 0, rss / np.maximum(dof, 1), 0.0)
    mass = theta[:, 0]
    m_safe = guarded_mass(mass)
    com = theta[:, 1:] / m_safe[:, None]
    J = np.zeros((n, 4, 4))
    J[:, 0, 0] = 1.0
    J[:, 1:, 0] = -com / m_safe[:, None]
    J[:, 1:, 1:] = np.eye(3) / m_safe[:, None, None]
    cov_ms = sigma2[:, None, None] * (J @ cov @ np.swapaxes(J, -1, -2))
    std = np.sqrt(np.maximum(np.diagonal(cov_ms, axis1=1, axis2=2), 0.0))
    std_com = np.where(obs, std[:, 1:], np.inf)
    return PayloadSeries(mass, com, std[:, 0], std_com, obs, tuple(status), window)
