"""One estimate over N samples (:func:`estimate_payload`), and its single-sample fast paths.

Paths, fastest first: one static sample through the compiled Function
(:mod:`~solvers.estimation.payload.compiled`); the same algebra in numpy
(:func:`~solvers.estimation.payload.model.static_sample`) when the compiled geometry is not
finite or a bound is violated (the bounded QP); the vectorised information sum (any N, any
motion, inertia passes).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError
from models.fastpath import kernel
from models.kinematics import GeometricModel
from models.robot import GRAVITY, Robot
from solvers.estimation.payload.compiled import STATIC, thread_buffer
from solvers.estimation.payload.inputs import (
    absolute_noise_setup,
    check_robot,
    motion,
    noise_std,
    platform_box,
    single_or_none,
    validate,
)
from solvers.estimation.payload.model import (
    B_INV,
    Information,
    PayloadEstimate,
    fitted_tensions,
    information,
    nominal_theta,
    static_G3,
    static_sample,
)
from solvers.estimation.payload.solve import bound, inside, solve_information
from solvers.estimation.payload.uncertainty import (
    COMPONENT_TOL,
    estimate_from_covariance,
    finish,
    inverse_mass,
    noise_variance,
    observability_status,
)
from solvers.estimation.sag import check_tension_at

Array = npt.NDArray[np.float64]

#: Relative noise: at most this many re-weightings with the predicted tensions (they stop
#: earlier once θ moves by less than RELATIVE_TOL relative).
RELATIVE_PASSES = 8
RELATIVE_TOL = 1e-7


def estimate_payload(
    robot: Robot,
    poses: npt.ArrayLike,
    tensions: npt.ArrayLike,
    *,
    model: GeometricModel = "I",
    accelerations: npt.ArrayLike | None = None,
    bounds: bool = True,
    tension_std: float | npt.ArrayLike | None = None,
    min_mass: float = 1e-3,
    prior_com: npt.ArrayLike | None = None,
    twists: npt.ArrayLike | None = None,
    inertia_passes: int = 0,
    tension_noise: str = "absolute",
    tension_at: str = "exit",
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
            this many times (package docstring); 0 keeps the nominal platform's.
        tension_noise: "absolute" (σ_t in N, the same for every sample) or "relative"
            (σ_t = tension_std × |t| per sample and cable, tension_std a fraction such as 0.01;
            None: the scale from the residuals). With noise proportional to the tension the
            absolute model weights the cables wrongly and its std is optimistic (≈ 10 % at
            1 % noise and 5 poses); the relative model is exact. Its weights use the tensions
            the estimate predicts (:func:`~.model.fitted_tensions`), iterated from the
            measured ones: weights from the measured tensions correlate with their noise and
            bias the mass low (−0.1 kg at 1 %, −2.1 kg at 5 %, 615 kg, 5 poses).
        tension_at: for a robot with sagging cables (``cable_model: catenary``), where the
            tensions are measured: "exit" (default: the winch or a sensor at the exit point)
            or "anchor" (at the platform). Each cable's catenary from its tension and chord
            then gives its pull on the platform (:mod:`solvers.estimation.sag`); straight
            cables have one tension, and the option does not matter.
    Returns:
        PayloadEstimate (status, std, covariance, per-component observability).
    """
    model = argcheck.geometric_model(model)  # at run time a caller may pass any string
    check_robot(robot)
    check_tension_at(tension_at)
    if inertia_passes < 0:
        raise InvalidInputError("must be ≥ 0", "inertia_passes")
    static = accelerations is None and twists is None
    if robot.sags:  # the catenaries: the vectorised path (the compiled one is straight)
        X, t = validate(robot, poses, tensions)
        sigma_t, known = noise_std(robot, tension_std, tension_noise, t)
        prior, box = nominal_theta(robot, prior_com), platform_box(robot, bounds)
    elif tension_noise == "absolute":
        sigma_t, known, prior, box = absolute_noise_setup(robot, tension_std, prior_com, bounds)
        single = single_or_none(robot, poses, tensions) if static else None
        if single is not None:
            X1, t1 = single
            est = _single_compiled(robot, X1, t1, model, sigma_t, known, prior, box, min_mass)
            if est is not None:
                return est
            return _single_static(robot, X1, t1, model, sigma_t, known, prior, box, min_mass)
        X, t = validate(robot, poses, tensions)
    else:
        X, t = validate(robot, poses, tensions)
        sigma_t, known = noise_std(robot, tension_std, tension_noise, t)
        prior, box = nominal_theta(robot, prior_com), platform_box(robot, bounds)
        if static and X.shape[0] == 1 and not robot.sags:
            return _single_relative(
                robot, X, t, model, sigma_t, known, prior, box, min_mass, tension_std
            )
    acc = motion(accelerations, X.shape[0], "accelerations")
    twist = motion(twists, X.shape[0], "twists")
    info = information(robot, X, t, model, sigma_t, acc, twist, tension_at=tension_at)
    est, theta = _estimate_from(info, prior, box, min_mass, known)
    ref: Array | None = None
    for _ in range(0 if static else inertia_passes):
        if not theta[0] > 0:
            break
        ref = theta
        info = information(
            robot, X, t, model, sigma_t, acc, twist, theta_ref=ref, tension_at=tension_at
        )
        est, theta = _estimate_from(info, prior, box, min_mass, known)
    if tension_noise == "absolute":
        return est
    for _ in range(RELATIVE_PASSES):  # weights from the predicted tensions
        t_hat = fitted_tensions(robot, X, t, model, sigma_t, info, theta, tension_at)
        sigma_t, _ = noise_std(robot, tension_std, tension_noise, t_hat)
        info = information(
            robot,
            X,
            t,
            model,
            sigma_t,
            acc,
            twist,
            theta_ref=None if ref is None else theta,
            tension_at=tension_at,
        )
        est, new = _estimate_from(info, prior, box, min_mass, known)
        moved = float(np.abs(new - theta).max())
        theta = new
        if moved <= RELATIVE_TOL * (1.0 + float(np.abs(theta).max())):
            break
    return est


def _single_relative(
    robot: Robot,
    X: Array,
    t: Array,
    model: GeometricModel,
    sigma_t: Array,
    known: bool,
    prior: Array,
    box: Array | None,
    min_mass: float,
    tension_std: float | npt.ArrayLike | None,
) -> PayloadEstimate:
    """One static sample (1, 6) / (1, m) with relative noise: :func:`_single_static`
    re-weighted with the tensions its estimate predicts until θ settles."""
    est = _single_static(robot, X[0], t[0], model, sigma_t[0], known, prior, box, min_mass)
    theta = np.r_[est.mass, est.mass * est.com]
    for _ in range(RELATIVE_PASSES):
        info = information(robot, X, t, model, sigma_t, None, None)
        sigma_t, _ = noise_std(
            robot,
            tension_std,
            "relative",
            fitted_tensions(robot, X, t, model, sigma_t, info, theta),
        )
        est = _single_static(robot, X[0], t[0], model, sigma_t[0], known, prior, box, min_mass)
        new = np.r_[est.mass, est.mass * est.com]
        moved = float(np.abs(new - theta).max())
        theta = new
        if moved <= RELATIVE_TOL * (1.0 + float(np.abs(theta).max())):
            break
    return est


def _estimate_from(
    info: Information, prior: Array, box: Array | None, min_mass: float, known: bool
) -> tuple[PayloadEstimate, Array]:
    """(estimate, θ (4,)) over all the samples of ``info``."""
    n = info.G.shape[0]
    H, f, S = info.H.sum(axis=0), info.f.sum(axis=0), float(info.S.sum())
    solved = solve_information(H, f, prior, box, min_mass)
    th = solved.theta
    r = info.y - info.G @ th
    rss = max(S - 2.0 * float(th @ f) + float(th @ H @ th), 0.0)
    dof = 6 * n - solved.rank
    rms = math.sqrt(float(np.sum(r * r)) / n)
    est = finish(solved, noise_variance(rss, dof, known), float(np.abs(r).max()), float(n), rms)
    return est, th


def _single_compiled(
    robot: Robot,
    X: Array,
    t: Array,
    model: GeometricModel,
    sigma_t: Array,
    known: bool,
    prior: Array,
    box: Array | None,
    min_mass: float,
) -> PayloadEstimate | None:
    """One static sample through the compiled function; None when the numpy path must take over
    (non-finite geometry, or a bound violated: the bounded QP lives there)."""
    b = thread_buffer(robot, model)
    b.s2[:] = sigma_t * sigma_t
    b.prior[:] = prior
    if not b(X, t):
        return None
    out = b.out
    theta = out[STATIC.theta].copy()
    if box is not None and not inside(theta, box, min_mass):
        return None
    obs_l = [abs(v) < COMPONENT_TOL for v in out[STATIC.R][6:9].tolist()]
    wrss, res, rsq = out[STATIC.fit].tolist()
    sigma2 = 1.0 if known else max(wrss, 0.0) / 3.0
    cov = out[STATIC.covms].reshape(4, 4) * sigma2
    m = float(theta[0])
    return estimate_from_covariance(
        m,
        theta[1:] * inverse_mass(m),
        cov,
        np.array(obs_l),
        observability_status(all(obs_l)),
        residual=res,
        sigma2=sigma2,
        samples=1.0,
        residual_rms=math.sqrt(max(rsq, 0.0)),
    )


def _single_static(
    robot: Robot,
    X: Array,
    t: Array,
    model: GeometricModel,
    sigma_t: Array,
    known: bool,
    prior: Array,
    box: Array | None,
    min_mass: float,
) -> PayloadEstimate:
    """One static sample (numpy): θ = J u + n (n·θ_prior) from μ̂; the bounded QP only when a
    bound is violated. Same result as the generic path (tested)."""
    s2 = sigma_t * sigma_t
    st = static_sample(kernel(robot, model), X, t, s2, -1.0 / s2)
    R = st.R
    mu0, mu1, mu2 = st.mu.tolist()
    g = GRAVITY
    m, u1, u2 = -mu0 / g, mu2 / g, -mu1 / g
    _, hx0, hy0, hz0 = prior.tolist()
    vz = R[6] * hx0 + R[7] * hy0 + R[8] * hz0  # (R h)_z kept at the prior
    theta = np.array(
        (
            m,
            R[0] * u1 + R[3] * u2 + R[6] * vz,
            R[1] * u1 + R[4] * u2 + R[7] * vz,
            R[2] * u1 + R[5] * u2 + R[8] * vz,
        )
    )
    obs = np.array(
        (abs(R[6]) < COMPONENT_TOL, abs(R[7]) < COMPONENT_TOL, abs(R[8]) < COMPONENT_TOL)
    )
    wrss, r3 = st.wrss, st.r3
    solved = None
    if box is not None and not inside(theta, box, min_mass):
        J = np.array(((1.0, 0.0, 0.0), (0.0, R[0], R[3]), (0.0, R[1], R[4]), (0.0, R[2], R[5])))
        JB = J @ B_INV
        G3 = static_G3(R)
        Ci = np.linalg.inv(st.C)
        H = G3.T @ Ci @ G3
        V = np.zeros((4, 4))
        V[1:, 3] = R[6:9]
        solved = bound(
            H,
            H @ theta,
            theta,
            JB @ st.C @ JB.T,
            V,
            [True, True, True, False],
            prior,
            box,
            min_mass,
        )
        r3 = st.y[2:5] - G3 @ solved.theta
        d = st.mu - st.y[2:5] + r3  # μ̂ − G₃ θ_b
        wrss = wrss + float(d @ Ci @ d)
    y = st.y
    ro = (float(y[0]), float(y[1]), float(y[5]))
    r3l = r3.tolist()
    res = max(abs(v) for v in ro + tuple(r3l))
    rms = math.sqrt(sum(v * v for v in ro) + sum(v * v for v in r3l))
    sigma2 = noise_variance(wrss, 3.0, known)
    if solved is not None:
        return finish(solved, sigma2, res, 1.0, rms)
    # covariance of [m, s] = σ² (D J B⁻¹) C (D J B⁻¹)ᵀ, D the delta-method Jacobian
    mi = inverse_mass(m)
    sx, sy, sz = theta[1] * mi, theta[2] * mi, theta[3] * mi
    M = (
        np.array(
            (
                (1.0, 0.0, 0.0),
                (-sx * mi, R[0] * mi, R[3] * mi),
                (-sy * mi, R[1] * mi, R[4] * mi),
                (-sz * mi, R[2] * mi, R[5] * mi),
            )
        )
        @ B_INV
    )
    cov = (sigma2 * M) @ st.C @ M.T
    return estimate_from_covariance(
        m,
        np.array((sx, sy, sz)),
        cov,
        obs,
        observability_status(bool(obs.all())),
        residual=res,
        sigma2=sigma2,
        samples=1.0,
        residual_rms=rms,
    )
