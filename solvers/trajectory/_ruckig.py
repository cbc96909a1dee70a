"""Thin layer over the ruckig Python API: status mapping and profile extraction.

ruckig's ``Trajectory.profiles[section][dof]`` holds, per coordinate, an optional two-phase
brake pre-profile (``brake``: durations t[2], jerks j[2], states p, v, a at its phase starts)
followed by seven constant-jerk phases (durations t[7], jerks j[7], states p, v, a at the 8
phase boundaries). We copy them into a :class:`PiecewiseJerk` so evaluation is pure numpy,
vectorised, and the result is a plain picklable dataclass.
"""

from __future__ import annotations

from itertools import accumulate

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

from solvers.trajectory.types import Array, PiecewiseJerk, TrajectoryStatus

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
    inp.target_acceleration = (zeros if target_acceleration is None
                               else [float(x) for x in target_acceleration])
    inp.max_velocity = [float(x) for x in max_velocity]
    inp.max_acceleration = [float(x) for x in max_acceleration]
    inp.max_jerk = [float(x) for x in max_jerk]
    if minimum_duration is not None:
        inp.minimum_duration = float(minimum_duration)
    return inp


def calculate(inp: InputParameter) -> tuple[TrajectoryStatus, PiecewiseJerk | None, float]:
    """Run ruckig offline on ``inp``: (status, profile or None, duration [s])."""
    d = inp.degrees_of_freedom
    otg = Ruckig(d)
    traj = RuckigTrajectory(d)
    try:
        result = otg.calculate(inp, traj)
    except (RuckigError, RuntimeError):  # ruckig raises on invalid input instead of a code
        return TrajectoryStatus.INVALID_INPUT, None, 0.0
    status = map_result(result)
    if status is not TrajectoryStatus.OK:
        return status, None, 0.0
    return status, extract_profile(traj), float(traj.duration)


def extract_profile(traj: RuckigTrajectory) -> PiecewiseJerk:
    """Copy ruckig's per-dof profiles (single section, no waypoints) into a PiecewiseJerk.

    Each coordinate gets its brake phases (if any), its seven phases (zero-length ones kept:
    evaluation picks the last segment starting at or before t) and a final hold segment (final
    state, jerk 0); rows are padded to a common length with repeats of the hold segment.
    """
    sections = traj.profiles
    if len(sections) != 1:
        raise NotImplementedError("intermediate waypoints are not used by this package")
    cols: list[list[list[float]]] = [[], [], [], [], []]
    for prof in sections[0]:
        starts = [0.0, *accumulate(prof.t)]
        p, v, a = prof.p, prof.v, prof.a
        j = [*prof.j, 0.0]
        brake = prof.brake
        if brake.duration > 0.0:
            bd = brake.duration
            starts = [0.0, brake.t[0], *(x + bd for x in starts)]
            p, v, a = [*brake.p, *p], [*brake.v, *v], [*brake.a, *a]
            j = [*brake.j, *j]
        for c, row in enumerate((starts, p, v, a, j)):
            cols[c].append(row)
    K = max(len(r) for r in cols[0])
    out = []
    for col in cols:
        for row in col:
            row.extend([row[-1]] * (K - len(row)))
        arr = np.array(col, dtype=float)
        arr.setflags(write=False)
        out.append(arr)
    return PiecewiseJerk(*out)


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
