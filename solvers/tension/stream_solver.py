"""Lean per-stream solver for the control stream's hot path.

:class:`StreamSolver` answers one control cycle with only what a stream reply needs
(:class:`StreamResult`: tensions, motor torques, status, feasible, action) through
:func:`solvers.tension.hot_path.distribute_lean`, the same lean entry as
:func:`solvers.tension.distribute` (one kernel call, the same request record, arguments and
status rule, so the same numbers), for the redundancy-2 polygon methods (barycenter,
sotda_corners, intermediate with the corner form) when the wrench is gravity + external
wrench − controller force; the reply's two lists come from the output record in one
``tolist``.

Every other case returns None and the caller uses :func:`solvers.tension.distribute`: another
method, a robot without redundancy 2, rate limiting on the context (``max_step`` /
``max_deviation``), the kernel's fallback (ill-conditioned partition), an input the kernel
refuses, or an empty polygon. A cable of ~zero length (the kernel's SINGULAR) and an
elastically unstable choice (UNSTABLE) are answered here, with ``emergency_stop``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import KernelDistribution, kernel_data
from solvers.tension.hot_path import distribute_lean
from solvers.tension.result import Status


class StreamResult(NamedTuple):
    """One stream reply's solver fields (a tuple: ``r[0]`` … ``r[4]`` work as well)."""

    tensions: list[float]  # (m,) [N]
    motor_torques: list[float]  # (m,) [N·m]
    status: str  # a Status value
    feasible: bool  # the tensions may be applied (feasible / degenerate)
    action: str  # "none" | "emergency_stop"


class StreamSolver:
    """Per-stream kernel caller (robot record, bounds and probe cached on the context).

    Args:
        robot: the robot (must be ``context.robot``).
        context: the stream's :class:`DistributionContext`; its ``previous`` tensions are
            updated as :func:`distribute` does.
    """

    def __init__(self, robot: Robot, context: DistributionContext) -> None:
        self.robot = robot
        self.context = context
        kd = kernel_data(context) if context.use_kernel else None
        self.kd = kd
        if kd is not None:
            lay, m = kd.layout, kd.m
            assert lay.torques == lay.tensions + m  # adjacent: one tolist for both
            self.reply_at = slice(lay.tensions, lay.tensions + 2 * m)
            self.m = m

    def solve(
        self, pose: Any, external_wrench: Any, controller_force: Any, method: Any,
        nu: float, direction: Any, model: GeometricModel,
    ) -> StreamResult | None:
        """One cycle; pose (6,) [m, rad], wrenches (6,) [N, N·m] or None (lists or arrays).
        None: not handled here, use :func:`distribute`."""
        if self.kd is None:
            return None
        d = distribute_lean(self.robot, pose, None, external_wrench, controller_force, method,
                            nu, direction, model, self.context)
        if d is None:
            return None
        status = d.status
        feasible = status is _FEASIBLE or status is _DEGENERATE
        if type(d) is not KernelDistribution:  # a singular pose: t_min, emergency_stop
            return StreamResult(d.tensions.tolist(), d.motor_torques.tolist(), status.value,
                                feasible, d.action)
        both, m = d._record[0][self.reply_at].tolist(), self.m  # tensions then motor torques
        return StreamResult(both[:m], both[m:], status.value, feasible, d.action)


_FEASIBLE, _DEGENERATE = Status.FEASIBLE, Status.DEGENERATE

__all__ = ["StreamResult", "StreamSolver"]
