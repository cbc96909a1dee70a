"""Thesis scenarios (ch. 4–5) as ready-to-run closed loops, and their references.

* ROMP pick-and-place (§1.4.1, §4.5): A→B→C→D→E in 30 s and back in 30 s; loads MPNC 266 kg,
  MP 366 kg, MPM1 488 kg, MPM2 615 kg (Tab. 4.3); architectures PC1/PC2/PC2+/PC3/PCE with PD or
  SML. The reference is ``solvers.trajectory``'s (ruckig, A = [−0.3, −1.4, 1.0] m, BC+CD one
  vertical circular arc through C = [0, 0, 1.5] m); :func:`romp_reference` is our own sampler
  of the same path (rest-to-rest quintic sections AB, BD, DE of 4 s, 22 s, 4 s), used for other
  durations or when the trajectory package is absent.
* ROWC line (§1.4.2, §4.7.2): x from 1.0 m to 2.0 m and back at 0.1 m/s, 0.2 m/s², through
  p = [1.5, 0.35, 0.59] m, with the 30 N water jet along y; TC2-PD with BM, SO, IS(ν).
* Emergency stops (§5.3): ROMP MPNC (266 kg) along −y at 0.4 m/s from P_0 = [0, 0.5, 1] m; stop
  request at t = 1 s: immediate (brakes) or constant-jerk deceleration in 500 ms (jerk
  6.4 m/s³ ≤ 10, deceleration 1.6 m/s² ≤ 10: ≈ 100 mm), then the brakes.
* Hand push (§5.4): ROWC at p = [1.5, 0.35, 1.2] m, TC2-SO ν = 0.9, a force along −y ramping up
  from t = 1 s until the distribution is infeasible (emergency stop).

Model assumptions for the simulated ROMP (documented in docs/simulation.md): dead cable
lengths 5 m (winches at the foot of the 3.2 m posts; the thesis gives none), which puts the
elastic sag spread between 366 and 615 kg at ≈ 15 mm as in §4.5.6; payload CoM at P.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from api_schemas.stream import Encoding
from models.drives import motor_positions
from models.errors import UnsupportedError
from models.kinematics import GeometricModel, cable_lengths
from models.presets import preset
from models.robot import Robot
from simulation import statistics
from simulation.architectures import Architecture, Reference, make_controller
from simulation.controllers import PD
from simulation.loop import Event, Record, StreamSource, run
from simulation.simulator import PlantParameters, SensorNoise, Simulator
from simulation.sources import InProcessSource, TensionQuery, TensionSource

Array = npt.NDArray[np.float64]
PERIOD = 2e-3
LOADS = {"MPNC": 266.0, "MP": 366.0, "MPM1": 488.0, "MPM2": 615.0}
ROMP_DEAD_LENGTH = 5.0  # [m] assumption
ROMP_A = np.array([-0.3, -1.4, 1.0])
ROWC_REFERENCE = np.array([1.5, 0.35, 0.59])
JET = np.array([0.0, 30.0, 0.0, 0.0, 0.0, 0.0])  # water jet w_e (§4.6, Tab. 4.6) [N]
JET_RAMP = 0.2  # [s] the jet builds up over 0.2 s (our choice; a step excites the cables)
TC2_MAX_STEP = 0.5  # [N per cycle] internal-tension rate limit of the in-process TDA (sources)


def romp_robot(dead_length: float = ROMP_DEAD_LENGTH) -> Robot:
    """ROMP preset with the simulation's dead lengths."""
    r = preset("romp")
    return dataclasses.replace(r, dead_lengths=np.full(r.m, float(dead_length)))


def rowc_robot() -> Robot:
    return preset("rowc")


# ------------------------------------------------------------------ references
def _quintic(n: int) -> tuple[Array, Array, Array]:
    """s, ds/dτ, d²s/dτ² of 10τ³ − 15τ⁴ + 6τ⁵ on n samples τ ∈ [0, 1]."""
    tau = np.linspace(0.0, 1.0, n)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds


def _line(a: Array, b: Array, duration: float, period: float) -> tuple[Array, Array, Array]:
    n = int(round(duration / period)) + 1
    s, ds, dds = _quintic(n)
    d = b - a
    return (a + s[:, None] * d, (ds / duration)[:, None] * d, (dds / duration**2)[:, None] * d)


def _arc(
    b: Array, d: Array, rise: float, duration: float, period: float
) -> tuple[Array, Array, Array]:
    """Circular arc in the vertical plane from b to d (same height), apex ``rise`` above the
    midpoint, rest-to-rest quintic in the arc angle."""
    n = int(round(duration / period)) + 1
    s, ds, dds = _quintic(n)
    hvec = (d - b) * np.array([1.0, 1.0, 0.0])
    H = float(np.linalg.norm(hvec))
    h = hvec / H
    z = np.array([0.0, 0.0, 1.0])
    rho = (H * H / 4 + rise * rise) / (2 * rise)
    centre = 0.5 * (b + d) - (rho - rise) * z
    th0 = math.asin(H / 2 / rho)
    th = -th0 + 2 * th0 * s
    thd = 2 * th0 * ds / duration
    thdd = 2 * th0 * dds / duration**2
    radial = np.sin(th)[:, None] * h + np.cos(th)[:, None] * z
    tangent = np.cos(th)[:, None] * h - np.sin(th)[:, None] * z
    pos = centre + rho * radial
    vel = (rho * thd)[:, None] * tangent
    acc = (rho * thdd)[:, None] * tangent - (rho * thd**2)[:, None] * radial
    return pos, vel, acc


def _assemble(parts: list[tuple[Array, Array, Array]], period: float) -> Reference:
    pos = np.concatenate([p[0][:-1] if i < len(parts) - 1 else p[0] for i, p in enumerate(parts)])
    vel = np.concatenate([p[1][:-1] if i < len(parts) - 1 else p[1] for i, p in enumerate(parts)])
    acc = np.concatenate([p[2][:-1] if i < len(parts) - 1 else p[2] for i, p in enumerate(parts)])
    n = pos.shape[0]
    poses = np.zeros((n, 6))
    poses[:, :3] = pos
    twists = np.zeros((n, 6))
    twists[:, :3] = vel
    accs = np.zeros((n, 6))
    accs[:, :3] = acc
    return Reference(np.arange(n, dtype=np.float64) * float(period), poses, twists, accs)


def solver_reference(name: str, robot: Robot, period: float = PERIOD) -> Reference | None:
    """A thesis reference path from ``solvers.trajectory`` (ruckig time scaling of
    ``reference_path(name)``, sampled at ``period``), or None if that package is unavailable.
    Names: "romp_pick_and_place", "romp_pick_and_place_one_way", "rowc_line"."""
    try:
        from solvers.trajectory import plan_path, reference_limits, reference_path, sample  # noqa: PLC0415 - loads casadi, ruckig on first use
    except ImportError:
        return None
    limits, duration = reference_limits(name)
    traj = plan_path(robot, reference_path(name), limits, duration=duration)
    smp = sample(robot, traj, period, model="II" if robot.has_pulleys else "I", feasibility=False)
    return Reference(
        np.asarray(smp.time, dtype=np.float64),
        np.asarray(smp.pose),
        np.asarray(smp.twist),
        np.asarray(smp.acceleration),
    )


def romp_reference(
    each_way: float = 30.0,
    period: float = PERIOD,
    *,
    back: bool = True,
    start: npt.ArrayLike = ROMP_A,
) -> Reference:
    """ROMP pick-and-place reference A→E (and back), sampled at ``period``: our own sampler
    (rest-to-rest quintic sections AB 4 s, BD 22 s, DE 4 s per 30 s), see the module doc."""
    A = np.asarray(start, dtype=float)
    B = A + [0.0, 0.0, 0.2]
    D = A + [0.6, 2.8, 0.2]
    E = A + [0.6, 2.8, 0.0]
    f = each_way / 30.0
    parts = [
        _line(A, B, 4.0 * f, period),
        _arc(B, D, 0.3, 22.0 * f, period),
        _line(D, E, 4.0 * f, period),
    ]
    if back:
        parts += [
            _line(E, D, 4.0 * f, period),
            _arc(D, B, 0.3, 22.0 * f, period),
            _line(B, A, 4.0 * f, period),
        ]
    return _assemble(parts, period)


def line_reference(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    *,
    speed: float,
    accel: float,
    period: float = PERIOD,
    back: bool = False,
    hold: float = 0.0,
) -> Reference:
    """Straight line a→b with a trapezoidal speed profile (and back), then ``hold`` s at rest."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = float(np.linalg.norm(b - a))
    ta = speed / accel
    if accel * ta * ta > L:  # triangular
        ta = math.sqrt(L / accel)
        speed = accel * ta
    T = 2 * ta + (L - accel * ta * ta) / speed
    t = np.arange(int(round(T / period)) + 1) * period
    s = np.where(
        t < ta,
        0.5 * accel * t**2,
        np.where(
            t < T - ta,
            0.5 * accel * ta**2 + speed * (t - ta),
            L - 0.5 * accel * np.maximum(T - t, 0) ** 2,
        ),
    )
    sd = np.where(t < ta, accel * t, np.where(t < T - ta, speed, accel * np.maximum(T - t, 0)))
    sdd = np.where(t < ta, accel, np.where(t < T - ta, 0.0, -accel))
    u = (b - a) / L
    seg = [(a + s[:, None] * u, sd[:, None] * u, sdd[:, None] * u)]
    if back:
        seg.append((b - s[:, None] * u, -sd[:, None] * u, -sdd[:, None] * u))
    if hold > 0:
        n = int(round(hold / period)) + 1
        end = seg[-1][0][-1]
        seg.append((np.tile(end, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))))
    return _assemble(seg, period)


def truncate(ref: Reference, horizon: float | None) -> Reference:
    """The first ``horizon`` seconds of a reference (all of it for None)."""
    if horizon is None:
        return ref
    n = int(round(horizon / PERIOD)) + 1
    return Reference(ref.times[:n], ref.poses[:n], ref.twists[:n], ref.accelerations[:n])


def hold_reference(pose: npt.ArrayLike, duration: float, period: float = PERIOD) -> Reference:
    """Constant pose for ``duration`` s."""
    n = int(round(duration / period)) + 1
    X = np.asarray(pose, dtype=float)
    times = np.arange(n, dtype=np.float64) * float(period)
    return Reference(times, np.tile(X, (n, 1)), np.zeros((n, 6)), np.zeros((n, 6)))


def rowc_line_reference(period: float = PERIOD) -> Reference:
    a = ROWC_REFERENCE + [-0.5, 0.0, 0.0]
    b = ROWC_REFERENCE + [0.5, 0.0, 0.0]
    return line_reference(a, b, speed=0.1, accel=0.2, period=period, back=True)


def estop_reference(
    strategy: str,
    *,
    speed: float = 0.4,
    request: float = 1.0,
    window: float = 0.5,
    accel_time: float = 0.5,
    after: float = 1.0,
    start: npt.ArrayLike = (0.0, 0.5, 1.0),
    period: float = PERIOD,
) -> Reference:
    """Motion along −y at ``speed``; at ``request`` s either stop immediately (the reference
    freezes; the loop brakes) or decelerate with constant-jerk phases within ``window`` s
    (triangular deceleration: peak 2 v / T, jerk 4 v / T²), then hold ``after`` s."""
    T_total = request + window + after
    t = np.arange(int(round(T_total / period)) + 1) * period
    v = np.zeros_like(t)
    a = np.zeros_like(t)
    ramp = t < accel_time  # quintic speed ramp to the cruise speed
    tau = np.clip(t / accel_time, 0, 1)
    v = speed * tau**3 * (10 - 15 * tau + 6 * tau**2)
    a = np.where(ramp, speed * 30 * tau**2 * (1 - tau) ** 2 / accel_time, 0.0)
    if strategy == "soft":
        T = window
        ap = 2 * speed / T
        jerk = 2 * ap / T
        s = t - request
        first = (s >= 0) & (s < T / 2)
        second = (s >= T / 2) & (s < T)
        a = np.where(first, -jerk * s, a)
        a = np.where(second, -ap + jerk * (s - T / 2), a)
        v = np.where(first, speed - 0.5 * jerk * s**2, v)
        v = np.where(
            second, speed - 0.5 * ap * T / 2 - ap * (s - T / 2) + 0.5 * jerk * (s - T / 2) ** 2, v
        )
        v = np.where(s >= T, 0.0, v)
        a = np.where(s >= T, 0.0, a)
    elif strategy == "immediate":
        v = np.where(t >= request, speed, v)
    else:
        raise UnsupportedError(f"unknown stop strategy '{strategy}'", field="strategy")
    y = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * period)])
    P0 = np.asarray(start, dtype=float)
    poses = np.zeros((t.size, 6))
    poses[:, :3] = P0
    poses[:, 1] -= y
    tw = np.zeros((t.size, 6))
    tw[:, 1] = -v
    acc = np.zeros((t.size, 6))
    acc[:, 1] = -a
    return Reference(np.asarray(t, dtype=np.float64), poses, tw, acc)


# ------------------------------------------------------------------ scenarios
def romp_pick_and_place(
    architecture: str,
    controller: str,
    load: str = "MP",
    *,
    each_way: float = 30.0,
    back: bool = True,
    reference: str = "solvers",
    source: TensionSource | None = None,
    noise: SensorNoise | None = None,
    params: PlantParameters | None = None,
    realtime: bool = False,
    horizon: float | None = None,
) -> Record:
    """ROMP along the pick-and-place reference with a load of Tab. 4.3 (``horizon``: stop
    after that many seconds). ``reference``: "solvers" (``solvers.trajectory``'s ruckig
    reference, 30 s each way, when available) or "internal" (:func:`romp_reference`)."""
    robot = romp_robot()
    total = LOADS[load]
    ref = None
    if reference == "solvers" and each_way == 30.0:
        name = "romp_pick_and_place" if back else "romp_pick_and_place_one_way"
        ref = solver_reference(name, robot)
    if ref is None:
        ref = romp_reference(each_way, back=back)
    ref = truncate(ref, horizon)
    platform_mass = 266.0 if load == "MPNC" else 366.0
    ff_mass = total if architecture in ("PC2+", "PCE") else platform_mass
    ctrl_robot = robot.with_platform(robot.platform.with_mass(platform_mass))
    ctrl = make_controller(controller, "romp", robot.m)
    arch = Architecture(
        architecture, ctrl_robot, ctrl, source=source, model="II", feedforward_mass=ff_mass
    )
    sim = Simulator(
        robot,
        pose=ref.poses[0],
        mass=total,
        noise=noise,
        params=params,
        motor_positions=initial_motor_positions(ctrl_robot, ref.poses[0]),
    )
    return run(sim, arch, ref, realtime=realtime, record_sml=(controller == "SML"))


def initial_motor_positions(robot: Robot, pose: npt.ArrayLike) -> Array:
    """q_d at ``pose`` (model II if pulleys): the robot waits there on its brakes, the platform
    hanging in elastic equilibrium below the pose (as before each thesis run)."""

    return motor_positions(robot, cable_lengths(robot, pose, "II" if robot.has_pulleys else "I"))


def rowc_jet(
    method: str = "barycenter",
    nu: float = 0.0,
    *,
    line: bool = True,
    jet: npt.ArrayLike = JET,
    jet_start: float = 0.0,
    duration: float | None = None,
    source: TensionSource | None = None,
    controller: str = "PD",
    t_max: float | None = None,
    realtime: bool = False,
) -> Record:
    """ROWC TC2 along the line (or holding the reference pose) under the water jet."""
    robot = rowc_robot()
    if t_max is not None:
        robot = robot.with_tension_limits(robot.t_min, t_max)
    if line:
        ref = truncate(rowc_line_reference(), duration)
    else:
        ref = hold_reference(np.r_[ROWC_REFERENCE, 0, 0, 0], 3.0 if duration is None else duration)
    ctrl = make_controller(controller, "rowc", robot.m)
    source = source or InProcessSource(robot, model="I", max_step=TC2_MAX_STEP)
    arch = Architecture("TC2", robot, ctrl, source=source, model="I", method=method, nu=nu)
    w = np.asarray(jet, dtype=float)

    def jet_fn(t: float, pose: Array) -> Array:
        return w * float(np.clip((t - jet_start) / JET_RAMP, 0.0, 1.0))

    sim = Simulator(
        robot,
        pose=ref.poses[0],
        external_wrench=jet_fn,
        tensions=_first_distribution(robot, ref, method, nu),
    )
    return run(sim, arch, ref, realtime=realtime)


#: planar4's PD gains per degree of motor angle (a light platform, like ROWC's Tab. 4.1 gains)
PLANAR_PD = (0.008, 0.0012)


def planar_line(
    robot_name: str = "planar4",
    *,
    method: str = "barycenter",
    duration: float | None = None,
    realtime: bool = False,
) -> Record:
    """A planar robot in TC2 with PD along a line and back in its plane (x −0.2 → +0.2 m,
    y 0 → 0.1 m at 0.1 m/s, 0.3 m/s², 0.5 s hold), turning by 0.1 rad on the way: the
    closed loop of a 3-DoF platform (the simulator moves it in x, y, θ only)."""

    robot = preset(robot_name)
    ref = truncate(
        line_reference(
            [-0.2, 0.0, robot.plane_height],
            [0.2, 0.1, robot.plane_height],
            speed=0.1,
            accel=0.3,
            back=True,
            hold=0.5,
        ),
        duration,
    )
    poses = ref.poses.copy()
    span = max(float(ref.times[-1]), PERIOD)
    poses[:, 5] = 0.1 * np.sin(np.pi * ref.times / span) ** 2  # θ(t), back to 0 at the end
    twists, accs = ref.twists.copy(), ref.accelerations.copy()
    w = np.pi / span
    twists[:, 5] = 0.1 * w * np.sin(2 * w * ref.times)
    accs[:, 5] = 0.2 * w * w * np.cos(2 * w * ref.times)
    ref = Reference(ref.times, poses, twists, accs)
    source = InProcessSource(robot, model="I")
    arch = Architecture("TC2", robot, PD(*PLANAR_PD), source=source, model="I", method=method)
    sim = Simulator(robot, pose=ref.poses[0], tensions=_first_distribution(robot, ref, method, 0.0))
    return run(sim, arch, ref, realtime=realtime)


def _first_distribution(robot: Robot, ref: Reference, method: str, nu: float) -> Array:
    """The TDA's tensions at the first reference sample (the robot waits there in TC2)."""
    src = InProcessSource(robot, model="I")
    return src.request(
        TensionQuery(ref.poses[0], ref.twists[0], ref.accelerations[0], method=method, nu=nu)
    ).tensions


def emergency_stop(
    strategy: str, *, source: TensionSource | None = None, controller: str = "PD"
) -> tuple[Record, dict[str, float]]:
    """§5.3 test (MPNC, 0.4 m/s along −y, request at 1 s) with PC2+ and the chosen stop.

    Returns the record and figures: travel after the request along y [m], stop time [s]
    (speed below 1 mm/s), peak tension after the request relative to the nominal before it.
    """
    robot = romp_robot()
    ref = estop_reference(strategy)
    mass = LOADS["MPNC"]
    ctrl_robot = robot.with_platform(robot.platform.with_mass(mass))
    arch = Architecture(
        "PC2+",
        ctrl_robot,
        make_controller(controller, "romp", robot.m),
        source=source,
        model="II",
        feedforward_mass=mass,
    )
    sim = Simulator(
        robot,
        pose=ref.poses[0],
        mass=mass,
        motor_positions=initial_motor_positions(ctrl_robot, ref.poses[0]),
    )
    request = 1.0
    brake_at = request if strategy == "immediate" else request + 0.5
    events: list[Event] = [(brake_at, lambda s: s.brake())]
    rec = run(sim, arch, ref, events=events)
    k0 = int(round(request / PERIOD))
    y = rec.pose[:, 1]
    vy = np.gradient(y, PERIOD)
    stopped = np.nonzero(vy[k0:] >= 0.0)[0]  # the platform no longer moves along −y
    stop_k = k0 + (int(stopped[0]) if stopped.size else len(y) - 1 - k0)
    nominal = np.abs(rec.tensions[k0 - 50 : k0]).mean(axis=0)
    peak = np.max((rec.tensions[k0:] - nominal) / nominal)  # largest increase
    slack = bool(np.any(rec.tensions[k0:] <= 0.0))
    figures = {
        "travel": float(abs(y[stop_k] - y[k0])),
        "final_offset": float(abs(y[-1] - y[k0])),
        "stop_time": float((stop_k - k0) * PERIOD),
        "peak_tension_increase": float(peak),
        "max_tension": float(np.max(rec.tensions[k0:])),
        "min_tension": float(np.min(rec.tensions[k0:])),
        "slack": float(slack),
    }
    return rec, figures


def hand_push(
    *,
    rate: float = 20.0,
    start: float = 1.0,
    duration: float = 12.0,
    nu: float = 0.9,
    source: TensionSource | None = None,
) -> Record:
    """§5.4: TC2-SO(ν) at p = [1.5, 0.35, 1.2] m, push along −y growing at ``rate`` N/s."""
    robot = rowc_robot()
    ref = hold_reference([1.5, 0.35, 1.2, 0, 0, 0], duration)
    source = source or InProcessSource(robot, model="I", max_step=TC2_MAX_STEP)
    arch = Architecture(
        "TC2",
        robot,
        make_controller("PD", "rowc", robot.m),
        source=source,
        model="I",
        method="intermediate",
        nu=nu,
    )

    def push(t: float, pose: Array) -> Array:
        return np.array([0.0, -rate * max(t - start, 0.0), 0, 0, 0, 0])

    sim = Simulator(
        robot,
        pose=ref.poses[0],
        external_wrench=push,
        tensions=_first_distribution(robot, ref, "intermediate", nu),
    )
    return run(sim, arch, ref)


# ------------------------------------------------------------------ demo (cdpr demo)
DEMOS: dict[str, str] = {
    "rowc_jet": "ROWC, TC2-PD, BM vs SO(ν=0.9) holding the reference pose under the 30 N jet",
    "romp_pc2": "ROMP, PC2+-PD, MPM1 load, first 10 s of the pick-and-place",
    "estop": "ROMP MPNC emergency stops at 0.4 m/s: immediate vs 500 ms",
}


def stream_source(
    url: str,
    token: str | None,
    robot_id: str,
    *,
    encoding: Encoding = "msgpack",
    deadline: float | None = 0.05,
) -> StreamSource:
    """Open ``cdpr_client.Client(url).stream(robot_id)`` and wrap it as a TensionSource
    (:class:`simulation.loop.StreamSource`; model II for ROMP). Close it with ``.close()``."""
    from cdpr_client import Client  # noqa: PLC0415 - loads httpx, msgpack, orjson on first use

    client = Client(url, token=token)
    model: GeometricModel = "II" if robot_id == "romp" else "I"
    stream = client.stream(robot_id, encoding=encoding, deadline=deadline, model=model)

    def close() -> None:
        stream.close()
        client.close()

    robot = preset(robot_id)
    return StreamSource(stream, robot, model=model, close=close)


def demo(
    name: str = "rowc_jet",
    *,
    url: str | None = None,
    token: str | None = None,
    duration: float | None = None,
) -> dict[str, Any]:
    """``cdpr demo``: run a demo scenario (see :data:`DEMOS`) and return a report dict.

    url: the service base URL (tensions over cdpr_client's websocket Stream; ``token`` for
    authenticated deployments) or None (in-process tension solver)."""
    if name not in DEMOS:
        raise UnsupportedError(
            f"unknown demo '{name}', expected one of {sorted(DEMOS)}", field="scenario"
        )
    report: dict[str, Any] = {
        "scenario": name,
        "description": DEMOS[name],
        "source": "in-process" if url is None else url,
    }
    sources: list[Any] = []

    def source(robot_id: str) -> TensionSource | None:
        if url is None:
            return None
        s = stream_source(url, token, robot_id)
        sources.append(s)
        return s

    try:
        if name == "rowc_jet":
            for label, method, nu in (("BM", "barycenter", 0.0), ("SO-0.9", "intermediate", 0.9)):
                rec = rowc_jet(
                    method,
                    nu,
                    line=False,
                    duration=duration or 2.0,
                    source=source("rowc"),
                    jet_start=0.5,
                )
                report[label] = statistics.jet_summary(rec, settle=0.5)
        elif name == "romp_pc2":
            rec = romp_pick_and_place(
                "PC2+",
                "PD",
                "MPM1",
                each_way=30.0,
                back=False,
                source=source("romp"),
                horizon=duration or 10.0,
            )
            report["PC2+-PD"] = statistics.summary(rec, window=(0.5 * rec.times[-1], rec.times[-1]))
        else:
            for strategy in ("immediate", "soft"):
                _, fig = emergency_stop(strategy, source=source("romp"))
                report[strategy] = fig
    finally:
        for s in sources:
            s.close()
    return report


EventFactory = Callable[[Simulator], None]

__all__ = [
    "DEMOS",
    "JET",
    "LOADS",
    "ROMP_A",
    "ROMP_DEAD_LENGTH",
    "ROWC_REFERENCE",
    "demo",
    "emergency_stop",
    "estop_reference",
    "hand_push",
    "hold_reference",
    "line_reference",
    "romp_pick_and_place",
    "romp_reference",
    "romp_robot",
    "rowc_jet",
    "rowc_line_reference",
    "rowc_robot",
]
