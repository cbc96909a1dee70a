"""Closed-loop runner: plant + architecture + tension source, one cycle per control period.

:func:`run` steps a :class:`simulation.simulator.Simulator` with an
:class:`simulation.architectures.Architecture` along a :class:`Reference` and records
everything the thesis' figures need (:class:`Record`). Timed events (payload pick/drop, stop
requests, external-wrench changes) are callables run at their instant. When the architecture
reports ``action == "emergency_stop"`` (infeasible TC2 distribution) the loop engages the brakes
(immediate stop) and records the time (``Record.stop_time``).

The tension source is pluggable (:class:`simulation.sources.TensionSource`): the in-process
solver, or :class:`StreamSource` — the same queries over ``cdpr_client``'s websocket Stream to
the service (in-process ASGI transport or a real socket). ``realtime=True`` paces the loop at the
control period with a deadline per cycle and counts missed deadlines.

"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel
from models.robot import GRAVITY, Robot
from models.statics import gravity_wrench
from simulation.architectures import Architecture, Reference
from simulation.controllers import SML
from simulation.simulator import Simulator
from simulation.sources import TensionQuery, TensionReply

Array = npt.NDArray[np.float64]
Event = tuple[float, Callable[[Simulator], None]]


@dataclass(frozen=True, eq=False)
class Record:
    """Time series of one closed-loop run (N samples at the control period).

    times (N,); pose / pose_d (N, 6) true and desired; q, q_d, error (N, m) [rad];
    tensions (N, m) true [N]; measured (N, m) force-sensor tensions; torque, controller,
    feedforward (N, m) [N·m]; alpha (N, m) (SML, else NaN); mass_estimate (N,) [kg];
    feasible (N,) bool; compute_time (N,) [s] of the tension source; cycle_time (N,) [s]
    wall time per cycle (controller + plant simulation); command_time (N,) [s] controller time
    per cycle (architecture + tension source, e.g. the service round trip); stop_time [s] when the
    brakes were engaged (NaN: never); missed_deadlines (realtime runs: cycles whose controller
    time exceeded the control period); overruns (cycles where controller + plant
    simulation exceeded the slot; the loop then catches up); label, events.
    """

    times: Array
    pose: Array
    pose_d: Array
    q: Array
    q_d: Array
    error: Array
    tensions: Array
    measured: Array
    torque: Array
    controller: Array
    feedforward: Array
    alpha: Array
    mass_estimate: Array
    feasible: npt.NDArray[np.bool_]
    compute_time: Array
    cycle_time: Array
    stop_time: float
    missed_deadlines: int
    label: str
    sigma_dot: Array | None = None
    u_dot: Array | None = None
    distribution: Array | None = None
    events: list[str] = field(default_factory=list)
    command_time: Array | None = None
    overruns: int = 0

    @property
    def wall_time(self) -> float:
        return float(self.cycle_time.sum())


def run(
    sim: Simulator,
    arch: Architecture,
    reference: Reference,
    *,
    events: list[Event] | None = None,
    stop_on_action: bool = True,
    realtime: bool = False,
    record_sml: bool = False,
) -> Record:
    """Run the loop over the whole reference (see module docstring)."""
    arch.prepare(reference)
    n, m = len(reference), sim.robot.m
    period = sim.params.control_period
    buf = {
        k: np.full((n, m), np.nan)
        for k in (
            "q",
            "q_d",
            "error",
            "tensions",
            "measured",
            "torque",
            "controller",
            "feedforward",
            "alpha",
            "sd",
            "ud",
            "dist",
        )
    }
    pose = np.full((n, 6), np.nan)
    mass = np.full(n, np.nan)
    feasible = np.ones(n, dtype=bool)
    compute = np.zeros(n)
    cycle = np.zeros(n)
    command_time = np.zeros(n)
    pending = sorted(events or [], key=lambda ev: ev[0])
    meas = sim.measure()
    gc_was_enabled = gc.isenabled()
    if realtime:  # no collector pauses inside the paced loop (collect once before it)
        gc.collect()
        gc.disable()
    try:
        stop_time, missed, overruns = _cycles(
            sim,
            arch,
            reference,
            n,
            m,
            period,
            pending,
            realtime,
            record_sml,
            stop_on_action,
            meas,
            buf,
            pose,
            mass,
            feasible,
            compute,
            cycle,
            command_time,
        )
    finally:
        if realtime and gc_was_enabled:
            gc.enable()
    return Record(
        times=reference.times.copy(),
        pose=pose,
        pose_d=reference.poses.copy(),
        q=buf["q"],
        q_d=buf["q_d"],
        error=buf["error"],
        tensions=buf["tensions"],
        measured=buf["measured"],
        torque=buf["torque"],
        controller=buf["controller"],
        feedforward=buf["feedforward"],
        alpha=buf["alpha"],
        mass_estimate=mass,
        feasible=feasible,
        compute_time=compute,
        cycle_time=cycle,
        stop_time=stop_time,
        missed_deadlines=missed,
        label=arch.label,
        command_time=command_time,
        overruns=overruns,
        sigma_dot=buf["sd"] if record_sml else None,
        u_dot=buf["ud"] if record_sml else None,
        distribution=buf["dist"],
    )


def _cycles(
    sim: Simulator,
    arch: Architecture,
    reference: Reference,
    n: int,
    m: int,
    period: float,
    pending: list[Event],
    realtime: bool,
    record_sml: bool,
    stop_on_action: bool,
    meas: Any,
    buf: dict[str, Array],
    pose: Array,
    mass: Array,
    feasible: npt.NDArray[np.bool_],
    compute: Array,
    cycle: Array,
    command_time: Array,
) -> tuple[float, int, int]:
    stop_time = float("nan")
    missed = 0
    overruns = 0
    deadline = time.perf_counter()
    for k in range(n):
        c0 = time.perf_counter()
        while pending and pending[0][0] <= sim.time + 1e-9:
            pending.pop(0)[1](sim)
        if sim.braked:
            cmd_torque = np.zeros(m)
            ok = True
        else:
            cmd = arch.command(k, meas)
            command_time[k] = time.perf_counter() - c0
            cmd_torque = cmd.torque
            ok = cmd.feasible
            buf["q_d"][k], buf["error"][k] = cmd.q_d, cmd.error
            buf["controller"][k], buf["feedforward"][k] = cmd.controller, cmd.feedforward
            mass[k], compute[k] = cmd.mass_estimate, cmd.compute_time
            if cmd.distribution is not None:
                buf["dist"][k] = cmd.distribution
            ctrl = arch.controller
            alpha = ctrl.alpha
            if alpha is not None:
                buf["alpha"][k] = alpha
                if record_sml and isinstance(ctrl, SML):  # only SML has an alpha
                    buf["sd"][k] = ctrl.sigma_dot
                    buf["ud"][k] = ctrl.u_dot
            if cmd.action == "emergency_stop" and stop_on_action:
                sim.brake()
                stop_time = sim.time
                cmd_torque = np.zeros(m)
        feasible[k] = ok
        buf["q"][k], buf["measured"][k] = meas.q, meas.tensions
        buf["tensions"][k] = sim.tensions
        pose[k] = sim.pose
        buf["torque"][k] = cmd_torque
        meas = sim.step(cmd_torque)
        c1 = time.perf_counter()
        cycle[k] = c1 - c0
        if realtime:
            # the controller (architecture + tension source) must deliver the torque within
            # its 2 ms cycle (else: a missed deadline); the plant simulation uses the rest of
            # the slot (a cycle that does not fit is an overrun: the schedule restarts from now)
            if command_time[k] > period:
                missed += 1
            deadline += period
            if c1 > deadline:
                overruns += 1
                deadline = c1
            else:  # sleep (leave the CPU to the server), spin only the last 0.2 ms
                rest = deadline - time.perf_counter() - 2e-4
                if rest > 0:
                    time.sleep(rest)
                while time.perf_counter() < deadline:
                    pass
    return stop_time, missed, overruns


# ---------------------------------------------------------------------- service in the loop
class StreamSource:
    """:class:`simulation.sources.TensionSource` over ``cdpr_client``'s Stream.

    ``stream`` is an open stream object with ``step(state) -> reply`` (the client's
    synchronous Stream). The wire state has no mass field, so the query's whole wrench except
    gravity at the server's platform mass m_r is sent as the external wrench:
    w_e,wire = −(𝕀(m) v̇ + C v − w_g(m) − w_e + f_c) − w_g(m_r); the server then balances exactly
    the query's wrench (``robot`` must be the server's robot). Twist and acceleration are thus
    not sent (one formula on both sides, and the message stays small). A reply later than the
    stream's deadline (``StreamTimeout``) is counted in ``timeouts`` and the previous tensions
    are held for that cycle (status "late"), as a real-time controller would.
    """

    def __init__(
        self,
        stream: Any,
        robot: Robot,
        *,
        model: GeometricModel | None = None,
        close: Callable[[], None] | None = None,
    ) -> None:
        self.stream = stream
        self.robot = robot
        self.model = model
        self._close = close
        self.round_trips: list[float] = []
        self.timeouts = 0
        self._last: TensionReply | None = None

    def _gravity(self, pose: Array) -> Array:
        """w_g (6,) of the server's platform at ``pose`` (fast path for a CoM at P)."""
        plat = self.robot.platform
        if not np.any(plat.com):
            return np.array([0.0, 0.0, -plat.mass * GRAVITY, 0.0, 0.0, 0.0])
        return np.asarray(gravity_wrench(self.robot, pose), dtype=float)

    def close(self) -> None:
        if self._close is not None:
            self._close()
            self._close = None

    def request(self, query: TensionQuery) -> TensionReply:
        pose = np.asarray(query.pose, dtype=float)
        # everything but gravity at the server's mass goes into the wire's external wrench:
        # the server balances −(w_g(m_r) + w_e) = dynamic_wrench(m) + f_c  ⇔
        # w_e = −(dynamic_wrench(m) + f_c) − w_g(m_r)
        if query.wrench is not None:
            w = np.asarray(query.wrench, dtype=float)
        else:
            target = dynamic_wrench(
                self.robot,
                pose,
                query.twist,
                query.acceleration,
                query.external_wrench,
                mass=query.mass,
                com=query.com,
            )
            if query.controller_force is not None:
                target = target + np.asarray(query.controller_force, dtype=float)
            w = -target
        extra = w - self._gravity(pose)
        state: dict[str, Any] = {
            "pose": pose.tolist(),
            "external_wrench": extra.tolist(),
            "method": query.method,
            "nu": query.nu,
            "direction": list(query.direction),
            "model": self.model,
        }
        t0 = time.perf_counter()
        try:
            reply = self.stream.step(state)
        except Exception as exc:  # a late reply (StreamTimeout): hold the last tensions
            if type(exc).__name__ != "StreamTimeout" or self._last is None:
                raise
            self.timeouts += 1
            self.round_trips.append(time.perf_counter() - t0)
            last = self._last
            return TensionReply(
                last.tensions,
                last.motor_torques,
                "late",
                last.feasible,
                last.action,
                0.0,
                {"late": True},
            )
        self.round_trips.append(time.perf_counter() - t0)
        if not isinstance(reply, dict):
            reply = reply.model_dump() if hasattr(reply, "model_dump") else vars(reply)
        get = reply.get
        raw_t, raw_tau = get("tensions"), get("motor_torques")
        if raw_t is None or raw_tau is None:  # a stop (the reply rule): nothing to apply;
            # the record keeps the diagnostic tensions (NaN when the reply has none), as the
            # in-process source keeps Distribution.tensions
            diag = get("diagnostic_tensions")
            t = np.full(self.robot.m, np.nan) if diag is None else np.asarray(diag, dtype=float)
            tau = t * (self.robot.winch_radius / self.robot.gear_ratio)
        else:
            t = np.asarray(raw_t, dtype=float)
            tau = np.asarray(raw_tau, dtype=float)
        out = TensionReply(
            t,
            tau,
            str(get("status", "")),
            bool(get("feasible", True)),
            str(get("action", "none")),
            float(get("compute_us", 0.0)) * 1e-6,
        )
        self._last = out
        return out


__all__ = ["Event", "Record", "StreamSource", "run"]
