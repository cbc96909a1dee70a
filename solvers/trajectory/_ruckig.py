"""Thin layer over the ruckig Python API: status mapping and profile extraction.

ruckig's ``Trajectory.profiles[section][dof]`` holds, per coordinate, an optional two-phase
brake pre-profile (``brake``: durations t[2], jerks j[2], states p, v, a at its phase starts)
followed by seven constant-jerk phases (durations t[7], jerks j[7], states p, v, a at the 8
phase boundaries). We copy them into a :class:`PiecewiseJerk` so evaluation is pure numpy,
vectorised, and the result is a plain picklable dataclass.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np
from ruckig import (
    ControlInterface,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Synchronization,
)
from ruckig import Trajectory as RuckigTrajectory

from solvers.trajectory.types import (
    Array,
    CompactPiecewiseJerk,
    PhaseRow,
    PiecewiseJerk,
    TrajectoryStatus,
    phase_rows_to_arrays,
)

_STATUS = {
    Result.Working: TrajectoryStatus.OK,
    Result.Finished: TrajectoryStatus.OK,
    Result.ErrorInvalidInput: TrajectoryStatus.INVALID_INPUT,
    Result.ErrorPositionalLimits: TrajectoryStatus.POSITION_LIMITS,
    Result.ErrorExecutionTimeCalculation: TrajectoryStatus.EXECUTION_TIME,
    Result.ErrorSynchronizationCalculation: TrajectoryStatus.SYNCHRONIZATION,
}


def map_result(result: Result) -> TrajectoryStatus:
    """ruckig Result -> TrajectoryStatus."""
    return _STATUS.get(result, TrajectoryStatus.ERROR)


def make_input(
    current_position: Array,
    current_velocity: Array,
    current_acceleration: Array,
    max_velocity: Array,
    max_acceleration: Array,
    max_jerk: Array,
    *,
    target_position: Array | None = None,
    target_velocity: Array | None = None,
    target_acceleration: Array | None = None,
    interface: ControlInterface = ControlInterface.Position,
    synchronization: Synchronization = Synchronization.Time,
    minimum_duration: float | None = None,
) -> InputParameter:
    d = int(current_position.size)
    inp = InputParameter(d)
    inp.control_interface = interface
    inp.synchronization = synchronization
    inp.current_position = [float(x) for x in current_position]
    inp.current_velocity = [float(x) for x in current_velocity]
    inp.current_acceleration = [float(x) for x in current_acceleration]
    zeros = [0.0] * d
    inp.target_position = zeros if target_position is None else [float(x) for x in target_position]
    inp.target_velocity = zeros if target_velocity is None else [float(x) for x in target_velocity]
    inp.target_acceleration = (
        zeros if target_acceleration is None else [float(x) for x in target_acceleration]
    )
    inp.max_velocity = [float(x) for x in max_velocity]
    inp.max_acceleration = [float(x) for x in max_acceleration]
    inp.max_jerk = [float(x) for x in max_jerk]
    if minimum_duration is not None:
        inp.minimum_duration = float(minimum_duration)
    return inp


class _Engines(threading.local):
    """Per-thread cache of ruckig objects: Ruckig / Trajectory per dof count, and prepared
    InputParameters keyed by everything but the current state (limits, interface, ...)."""

    def __init__(self) -> None:
        self.engines: dict[int, tuple[Ruckig, RuckigTrajectory]] = {}
        self.inputs: dict[tuple[object, ...], InputParameter] = {}


_CACHE = _Engines()
_MAX_CACHED_INPUTS = 256


def engine(d: int) -> tuple[Ruckig, RuckigTrajectory]:
    """The calling thread's (Ruckig(d), ruckig.Trajectory(d)) pair (created once)."""
    pair = _CACHE.engines.get(d)
    if pair is None:
        pair = _CACHE.engines[d] = (Ruckig(d), RuckigTrajectory(d))
    return pair


def cached_input(key: tuple[object, ...], build: Callable[[], InputParameter]) -> InputParameter:
    """The calling thread's InputParameter for ``key`` (``build()`` on first use).

    The caller overwrites the current state before every calculate; everything else (limits,
    targets, interface, synchronization, minimum duration) must be encoded in ``key``.
    """
    inp = _CACHE.inputs.get(key)
    if inp is None:
        if len(_CACHE.inputs) >= _MAX_CACHED_INPUTS:
            _CACHE.inputs.clear()
        inp = _CACHE.inputs[key] = build()
    return inp


def calculate(inp: InputParameter) -> tuple[TrajectoryStatus, PiecewiseJerk | None, float]:
    """Run ruckig offline on ``inp``: (status, profile or None, duration [s]).

    The profile is a :class:`CompactPiecewiseJerk` (phase lists; arrays built on first use).
    """
    otg, traj = engine(inp.degrees_of_freedom)
    try:
        result = otg.calculate(inp, traj)
    except (RuckigError, RuntimeError):  # ruckig raises on invalid input instead of a code
        return TrajectoryStatus.INVALID_INPUT, None, 0.0
    except ValueError:  # a code the binding's Result enum does not know (e.g. -101 for extremes)
        return TrajectoryStatus.ERROR, None, 0.0
    status = _STATUS.get(result, TrajectoryStatus.ERROR)
    if status is not TrajectoryStatus.OK:
        return status, None, 0.0
    return status, compact_profile(traj), traj.duration


def compact_profile(traj: RuckigTrajectory) -> CompactPiecewiseJerk:
    """ruckig's per-dof phases (single section, no waypoints) as a CompactPiecewiseJerk."""
    sections = traj.profiles
    if len(sections) != 1:
        raise NotImplementedError("intermediate waypoints are not used by this package")
    rows: list[PhaseRow] = []
    for prof in sections[0]:
        brake = prof.brake
        b = None if brake.duration <= 0.0 else (brake.t, brake.j, brake.p, brake.v, brake.a)
        rows.append((prof.t, prof.j, prof.p, prof.v, prof.a, b))
    return CompactPiecewiseJerk(tuple(rows))


def extract_profile(traj: RuckigTrajectory) -> PiecewiseJerk:
    """Copy ruckig's per-dof profiles (single section, no waypoints) into a PiecewiseJerk
    (eager numpy arrays; see types.phase_rows_to_arrays for the layout)."""
    return PiecewiseJerk(*phase_rows_to_arrays(compact_profile(traj).phases))


def concatenate(parts: list[PiecewiseJerk], offsets: list[float]) -> PiecewiseJerk:
    """Chain 1-D profiles in time: part i starts at time offsets[i] (its own t = 0) and
    replaces the previous part's hold segment from then on."""
    cols: list[list[float]] = [[], [], [], [], []]
    for n, (part, off) in enumerate(zip(parts, offsets)):
        if part.dofs != 1:
            raise ValueError("concatenate expects 1-D profiles")
        K = part.starts.shape[1]
        last = n == len(parts) - 1
        for i in range(K if last else K - 1):
            if not last and i + 1 < K and part.starts[0, i + 1] <= part.starts[0, i]:
                continue
            for c, arr in enumerate((part.starts + off, part.p, part.v, part.a, part.j)):
                cols[c].append(float(arr[0, i]))
    return PiecewiseJerk(*(np.array([c]) for c in cols))
