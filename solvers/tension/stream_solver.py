"""Lean per-stream solver for the control stream's hot path.

:class:`StreamSolver` answers one control cycle with only what a stream reply needs
(:class:`StreamResult`: tensions, motor torques, status, feasible, action), with one kernel
call (:mod:`solvers.tension._kernel` through the context's :class:`KernelData`) for the
redundancy-2 polygon methods (barycenter, sotda_corners, intermediate with the corner form)
when the wrench is gravity + external wrench − controller force. Same request record, kernel,
arguments and status rule as :func:`solvers.tension.distribute` (so the same numbers); it
builds no :class:`Distribution`.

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
from solvers.tension import _kernel as K
from solvers.tension import kernel_records as R
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import kernel_data
from solvers.tension.hot_path import LEAN_METHODS, lean_request
from solvers.tension.result import Status
from solvers.tension.verdict import VERDICTS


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
        self.kd = kernel_data(context) if context.use_kernel else None
        if self.kd is not None:
            lay, m = self.kd.layout, self.kd.m
            assert lay.torques == lay.tensions + m  # adjacent: one tolist for both
            self.reply_at = slice(lay.tensions, lay.tensions + 2 * m)
            self.m = m

    def solve(
        self, pose: Any, external_wrench: Any, controller_force: Any, method: Any,
        nu: float, direction: Any, model: GeometricModel,
    ) -> StreamResult | None:
        """One cycle; pose (6,) [m, rad], wrenches (6,) [N, N·m] or None (lists or arrays).
        None: not handled here, use :func:`distribute`."""
        kd = self.kd
        ctx = self.context
        lean = LEAN_METHODS.get(method) if isinstance(method, str) else None
        if kd is None or lean is None or ctx.robot is not self.robot:
            return None
        mode = lean[1]
        if mode == K.MODE_IS and not (ctx.so_form == "corners" and 0.0 <= nu < 1.0):
            return None
        if ctx.previous is not None and (ctx.max_step is not None
                                         or ctx.max_deviation is not None):
            return None
        request = lean_request(kd, pose, external_wrench, controller_force)
        if request is None:
            return None
        probe_d = kd.default_probe if mode == K.MODE_BM else kd.probe(direction)
        bounds, fixed = kd.bounds(ctx.t_min, ctx.t_max)
        out, code = kd.call(model == "I", request, bounds, probe_d, mode, float(nu), 1, fixed)
        if code == K.SINGULAR:  # a cable of ~zero length: stop (t_min as the tensions)
            return StreamResult(bounds[0].tolist(), (bounds[0] * kd.torque).tolist(),
                                Status.SINGULAR.value, False, "emergency_stop")
        if code != K.OK and code != K.UNSTABLE:  # the full path decides
            return None
        status = Status.UNSTABLE if code == K.UNSTABLE else VERDICTS[int(out[R.O_VERDICT])]
        reply = out[self.reply_at]  # tensions (m,) then motor torques (m,)
        feasible = status is Status.FEASIBLE or status is Status.DEGENERATE
        if feasible:
            ctx.previous = reply[:self.m]
        both, m = reply.tolist(), self.m
        return StreamResult(both[:m], both[m:], status.value, feasible,
                            "none" if feasible else "emergency_stop")


__all__ = ["StreamResult", "StreamSolver"]
