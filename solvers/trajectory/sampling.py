"""Sampling a planned trajectory at the control period, with joint-space outputs, feedforward
torques and tension feasibility (everything vectorised over the samples).

Per sample k at t_k = k·period (plus the final instant):
    X, Ẋ, Ẍ, X⃛ in pose coordinates -> twist v = [ṗ, ω], v̇ = [p̈, ω̇], jerk [p⃛, ω̈] (F_b);
    cable lengths l (IGM model I or II), rates l̇ = −Wᵀ v (IKM, Eq. 2.16);
    motor positions q = R l / r_w and speeds q̇ = R l̇ / r_w (models.drives);
    cable wrench b = 𝕀_p v̇ + C v − w_g − w_e (Eq. 2.18, models.dynamics.dynamic_wrench);
    tensions: W t = b with t_min ≤ t ≤ t_max (barycenter of the feasible polygon for redundancy 2,
    see ``_physics``), per-sample status and margin; the first infeasible sample is reported;
    feedforward τ_ff = r_w t / R + τ_fc(q̇) (Eq. 4.1 with the distributed tensions, as the thesis
    does when the TDA follows the feedforward, Fig. 4.7; Eq. 4.3 Model A friction). Without the
    feasibility scan (or where infeasible) t is the least-norm W⁺ b of Eq. 4.1.
The feasibility verdict is not limited to the control samples: every phase boundary of the
profile and a ≤ 0.5 ms grid wherever the margin may cross zero between two samples are checked
too (``checks.refine_margins``); ``min_margin``, ``worst_time`` and ``worst_cable`` describe the
worst instant checked. Point-mass robots (dof 3) use the force rows of W.
Torque sign: positive = producing tension (models.drives).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.drives import (
    friction_compensation,
    motor_positions,
    motor_velocities,
    tension_to_torque,
)
from models.dynamics import dynamic_wrench
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry, wrench_from_geometry
from models.robot import Robot
from solvers.tension import distribute_batch as tension_batch
from solvers.tension.sag import distribute_sag
from solvers.trajectory._euler import euler_to_body_rates
from solvers.trajectory._physics import distribute_batch_detailed, least_norm
from solvers.trajectory.checks import MAX_CHECK_STEP, refine_margins, sample_times
from solvers.trajectory.types import (
    Array,
    FeasibilityStatus,
    SampledTrajectory,
    SampleStatus,
    Trajectory,
)


def sample(
    robot: Robot,
    trajectory: Trajectory,
    period: float = 0.002,
    model: GeometricModel = "II",
    feasibility: bool = True,
    mass: float | None = None,
    *,
    com: npt.ArrayLike | None = None,
    external: npt.ArrayLike | None = None,
    friction: bool = True,
    times: npt.ArrayLike | None = None,
    tension_method: str = "barycenter",
    check_step: float | None = MAX_CHECK_STEP,
    check_everywhere: bool = False,
) -> SampledTrajectory:
    """Sample ``trajectory`` every ``period`` [s] (default 2 ms, 500 Hz).

    Args:
        model: "I" or "II" (swivel pulleys) for lengths, W and rates.
        feasibility: run the tension distribution at every sample.
        mass, com: the load for the dynamics and feedforward (default the robot's platform).
        external: constant external wrench w_e (6,) [N, N·m] on the platform.
        friction: add the Model A friction compensation to the feedforward.
        times: explicit sample times (N,) instead of the regular grid.
        tension_method: "barycenter" (built-in, vectorised, redundancy 2; LP max-margin point
            otherwise) or any other solvers.tension Method name (delegated to
            solvers.tension.distribute_batch, per-pose selection: slower). A robot with
            catenary cables: the sagging statics of that method at every sample
            (:func:`sag_tensions`, at most :data:`MAX_SAG_SAMPLES`; the feedforward from the
            exit tensions; the samples only are checked).
        check_step [s]: densest grid of the extra feasibility check between samples (phase
            boundaries + ≤ check_step where the margin may cross zero; barycenter only);
            None = the samples only. check_everywhere: the ≤ check_step grid on every
            control interval, not only where the margin may cross zero (stops use it).
    """
    if not (np.isfinite(period) and period > 0):
        raise InvalidInputError("must be finite and > 0", field="period")
    argcheck.geometric_model(model)
    if mass is not None and not (np.isfinite(mass) and 0 < mass <= 1e9):
        raise InvalidInputError("must be > 0 and ≤ 1e9 [kg]", field="mass")
    t = (
        sample_times(trajectory.duration, period)
        if times is None
        else np.asarray(times, dtype=float)
    )
    X, Xd, Xdd, Xddd = trajectory.euler_derivatives(t)
    twist, accel, jerk = euler_to_body_rates(X, Xd, Xdd, Xddd)
    geom = cable_geometry(robot, X, model)
    W6 = wrench_from_geometry(geom)
    rates = -np.einsum("nij,ni->nj", W6, twist)
    W = W6[:, robot.wrench_rows]  # a 3-DoF robot: its rows (models.robot.MOTION_ROWS)
    q = motor_positions(robot, geom.lengths)
    qd = motor_velocities(robot, rates)
    b = dynamic_wrench(robot, X, twist, accel, external, mass=mass, com=com)
    m = robot.m
    worst_time, worst_cable, n_checked = float("nan"), -1, 0
    sag_exit: Array | None = None
    if feasibility and robot.sags:  # catenary cables: the sagging statics per sample
        tens, status, margins, method, sag_exit = sag_tensions(robot, X, b, model, tension_method)
        check_step = None  # the samples only (the between-sample check is the straight one's)
    if feasibility:
        if robot.sags:
            cables = None
        elif tension_method == "barycenter":
            tens, status, margins, method, cables = distribute_batch_detailed(robot, W, b)
        else:
            tens, status, margins, method = _delegate(robot, X, b, model, tension_method)
            cables = None
        feasible = status == SampleStatus.FEASIBLE
        first = int(np.argmax(~feasible)) if not np.all(feasible) else -1
        min_margin = float(margins.min()) if margins.size else float("nan")
        n_checked = int(t.size)
        if margins.size:
            k = int(np.argmin(np.where(np.isnan(margins), -np.inf, margins)))
            worst_time = float(t[k])
            worst_cable = -1 if cables is None else int(cables[k])
        if check_step is not None and tension_method == "barycenter" and t.size:
            chk = refine_margins(
                robot,
                trajectory,
                t,
                margins,
                cables,
                model=model,
                mass=mass,
                com=com,
                external=external,
                max_step=float(check_step),
                full=check_everywhere,
            )
            n_checked = chk.n_checked
            if chk.worst_margin < min_margin or not np.isfinite(min_margin):
                min_margin, worst_time, worst_cable = (
                    chk.worst_margin,
                    chk.worst_time,
                    chk.worst_cable,
                )
            if not chk.feasible and first < 0:  # infeasible between two samples
                first = max(0, int(np.searchsorted(t, chk.first_infeasible_time)) - 1)
        feas = FeasibilityStatus.FEASIBLE if first < 0 else FeasibilityStatus.INFEASIBLE
        held = tens if sag_exit is None else sag_exit  # the winches hold the exit tensions
        if first >= 0:
            t_ff = np.where(feasible[:, None], held, least_norm(W, b))
        else:
            t_ff = held
    else:
        tens = np.full((t.size, m), np.nan)
        t_ff = least_norm(W, b)
        status = np.full(t.size, SampleStatus.NOT_CHECKED, dtype=np.int8)
        margins = np.full(t.size, np.nan)
        first, feas, min_margin, method = (
            -1,
            FeasibilityStatus.NOT_CHECKED,
            float("nan"),
            "pseudo_inverse",
        )
    tau = tension_to_torque(robot, t_ff)
    if friction:
        tau = tau + friction_compensation(robot, qd)
    if trajectory.path is not None:
        s, sd, _, _ = trajectory.profile.evaluate(t)
        s_pos, s_vel = s[:, 0], sd[:, 0]
    else:
        s_pos = s_vel = np.zeros(0)
    return SampledTrajectory(
        time=t,
        pose=X,
        euler_rates=Xd,
        twist=twist,
        acceleration=accel,
        jerk=jerk,
        path_position=s_pos,
        path_velocity=s_vel,
        cable_lengths=geom.lengths,
        cable_rates=rates,
        motor_positions=q,
        motor_velocities=qd,
        cable_wrench=b,
        tensions=tens,
        feedforward_torques=tau,
        sample_status=status,
        margins=margins,
        feasibility=feas,
        first_infeasible=first,
        min_margin=min_margin,
        model=model,
        mass=float(robot.platform.mass if mass is None else mass),
        tension_method=method,
        worst_time=worst_time,
        worst_cable=worst_cable,
        n_checked=n_checked,
    )


#: samples of one trajectory whose tensions the sagging statics checks (catenary cables: a
#: fixed point per sample, 2–4 ms at ROMP's and camera4's home poses, up to ~30 ms near
#: camera4's corners)
MAX_SAG_SAMPLES = 20_000
#: of those, the most a synchronous request may ask (the service's trajectory routes)
MAX_SAG_SYNC_SAMPLES = 300


def sag_tensions(
    robot: Robot, X: Array, b: Array, model: GeometricModel, method: str = "barycenter"
) -> tuple[Array, npt.NDArray[np.int8], Array, str, Array]:
    """Per-sample tensions of a robot with catenary cables (solvers.tension.sag): poses (N, 6),
    cable wrenches b (N, 6) (W t = b) -> (anchor tensions (N, m) [N], statuses (N,), margins
    (N,) [N] the answer's smallest distance to a bound at either end of a cable, the method,
    exit tensions (N, m) [N] the winches hold); NaN rows (and margins) where no applicable
    answer (the trajectory's min_margin is then NaN: infeasible). At most
    :data:`MAX_SAG_SAMPLES` samples (InvalidInputError naming ``period``)."""
    n, m = X.shape[0], robot.m
    if n > MAX_SAG_SAMPLES:
        raise InvalidInputError(
            f"{n} samples > {MAX_SAG_SAMPLES} with catenary cables (a sagging statics per "
            "sample, ms each): raise the period",
            field="period",
        )
    tens = np.full((n, m), np.nan)
    exit_t = np.full((n, m), np.nan)
    margins = np.full(n, np.nan)
    status = np.full(n, SampleStatus.INFEASIBLE, dtype=np.int8)
    name = method
    lo, hi = np.tile(robot.t_min, 2), np.tile(robot.t_max, 2)
    for k in range(n):
        s = distribute_sag(robot, X[k], wrench=-b[k], method=method, model=model)
        name = s.distribution.method.value
        if s.distribution.action != "none" or s.cables is None:
            continue
        c = s.cables.catenary
        ends = np.concatenate([c.tension_anchor, c.tension_exit])
        tens[k], exit_t[k] = c.tension_anchor, c.tension_exit
        margins[k] = float(min((ends - lo).min(), (hi - ends).min()))
        status[k] = SampleStatus.FEASIBLE
    return tens, status, margins, name, exit_t


def _delegate(
    robot: Robot, X: Array, b: Array, model: GeometricModel, method: str
) -> tuple[Array, npt.NDArray[np.int8], Array, str]:
    """Per-sample selection by solvers.tension (W t = −w with w = −b)."""
    try:
        pass
    except ImportError as exc:  # pragma: no cover - the tension package ships with the service
        raise InvalidInputError("solvers.tension is not available", field="tension_method") from exc
    try:
        res = tension_batch(robot, X, wrenches=-b, method=method, model=model)
    except ValueError as exc:
        raise InvalidInputError(str(exc), field="tension_method") from exc
    ok = np.array([getattr(s, "value", s) in ("feasible", "degenerate") for s in res.status])
    tens = np.where(ok[:, None], np.asarray(res.tensions, dtype=float), np.nan)
    status = np.where(ok, SampleStatus.FEASIBLE, SampleStatus.INFEASIBLE).astype(np.int8)
    return (
        tens,
        status,
        np.asarray(res.margin, dtype=float),
        str(getattr(res.method, "value", res.method)),
    )
