"""Which emergency-stop strategies end before a given obstacle.

    rows = stops_before_obstacle(robot, state, "column",
                                 strategies=("time_optimal", "shortest_feasible",
                                             ("window", 0.5)))
    rows[k].ends_before: the stop's cables and platform stay at least ``margin`` from the
    obstacle over the whole stop (proven: ``solvers.interference.motion``)

Each strategy is planned by ``solvers.trajectory.plan_emergency_stop`` with the same limits;
"immediate" (locked brakes, an elasto-dynamic prediction without a planned trajectory) is not
compared. A strategy given as ``("window", seconds)`` plans a stop of that duration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.interference.clearance import check_margin
from solvers.interference.motion import MotionClearance, motion_clearance

StrategySpec = str | tuple[str, float]


@dataclass(frozen=True, eq=False)
class StopAgainstObstacle:
    """One strategy's stop against the obstacle: strategy, window [s] (None), the stop's
    status (tensions), stop_time [s], stop_distance [m], the obstacle's minimum clearance along
    it (``clearance``), and ``ends_before`` (that clearance proven ≥ margin)."""

    strategy: str
    window: float | None
    status: str
    stop_time: float
    stop_distance: float
    clearance: MotionClearance | None
    ends_before: bool


def stops_before_obstacle(
    robot: Robot,
    state: Any,
    obstacle: str,
    *,
    strategies: Sequence[StrategySpec] = ("time_optimal", "shortest_feasible"),
    margin: float = 0.0,
    model: GeometricModel = "II",
    max_jerk: float = 10.0,
    max_acceleration: float = 10.0,
    mass: float | None = None,
) -> list[StopAgainstObstacle]:
    """Plan each strategy's stop from ``state`` (pose, twist, acceleration; module doc) and
    measure it against ``obstacle`` (its name in the robot definition)."""
    from solvers.trajectory import plan_emergency_stop  # noqa: PLC0415 - loads casadi, ruckig, scipy on first use

    margin = check_margin(margin)
    if obstacle not in {o.name for o in robot.obstacles}:
        raise InvalidInputError(f"no obstacle named '{obstacle}'", field="obstacle")
    mdl: GeometricModel = model if robot.has_pulleys else "I"
    rows = []
    for k, spec in enumerate(strategies):
        name, window = (spec, None) if isinstance(spec, str) else (spec[0], float(spec[1]))
        if name == "immediate":
            raise InvalidInputError(
                "'immediate' has no planned trajectory to compare", field=f"strategies[{k}]"
            )
        plan = plan_emergency_stop(
            robot,
            state,
            name,
            max_jerk=max_jerk,
            max_acceleration=max_acceleration,
            window=window,
            model=mdl,
            mass=mass,
        )
        mc = None
        if plan.trajectory is not None and plan.trajectory.ok:
            mc = motion_clearance(
                robot, plan.trajectory, margin=margin, model=mdl, obstacle=obstacle, minimum=False
            )
        rows.append(
            StopAgainstObstacle(
                strategy=name,
                window=window,
                status=plan.status.value,
                stop_time=plan.stop_time,
                stop_distance=plan.stop_distance,
                clearance=mc,
                ends_before=bool(mc is not None and mc.clear),
            )
        )
    return rows


__all__ = ["StopAgainstObstacle", "stops_before_obstacle"]
