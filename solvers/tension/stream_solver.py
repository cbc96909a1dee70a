"""Lean per-stream solver for the control stream's hot path.

:class:`StreamSolver` answers one control cycle with only what a stream reply needs (tensions,
motor torques, status, feasible, action), calling the compiled cycle of
:mod:`solvers.tension._kernel` directly with preallocated buffers for the redundancy-2 polygon
methods (barycenter, sotda_corners, intermediate with the corner form) when the wrench is
gravity + external wrench − controller force. Same kernel, same arguments, same status rule as
:func:`solvers.tension.fast.polygon_fast` (so the same numbers as :func:`distribute`); it skips
the :class:`Distribution`, :class:`Polygon` and details objects.

Every other case returns None and the caller uses :func:`solvers.tension.distribute`: another
method, a robot without redundancy 2, twist / acceleration given, rate limiting on the context
(``max_step`` / ``max_deviation``), the kernel's fallback (ill-conditioned partition) or an
empty polygon. A cable of ~zero length (the kernel's SINGULAR) and an elastically unstable
choice (UNSTABLE) are answered here, with ``emergency_stop``: the status comes from
:func:`solvers.tension.verdict.verdict` on the kernel's numbers, as in ``fast.polygon_fast``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from models.robot import GRAVITY, Robot
from solvers.tension import _kernel as K
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import FD_STEP, MODES, KernelData, kernel_array, kernel_data
from solvers.tension.result import Method, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION
from solvers.tension.verdict import VERDICTS, has_fixed_cable, verdict_code

Array = npt.NDArray[np.float64]


# (tensions (m,) [N], motor torques (m,) [N·m], status, feasible, action)
StreamResult = tuple[list[float], list[float], str, bool, str]


class StreamSolver:
    """Per-stream kernel caller with preallocated buffers (robot constants from the context).

    Args:
        robot: the robot (must be ``context.robot``).
        context: the stream's :class:`DistributionContext`; its ``previous`` tensions are
            updated as :func:`distribute` does.
    """

    def __init__(self, robot: Robot, context: DistributionContext) -> None:
        self.robot = robot
        self.context = context
        self.m = robot.m
        self.kd: KernelData | None = None
        if robot.dof == 6 and robot.redundancy == 2 and context.use_kernel:
            self.kd = kernel_data(context)
        kd = self.kd
        self.point_robot = not robot.has_pulleys
        if kd is not None:
            self.out = np.empty(kd.size)
            self.iout = np.empty(kd.isize, dtype=np.int64)
            self.ot, self.otq = kd.ot, kd.otq
        self.X = np.empty(6)
        self.w = np.empty(6)
        self.lo = kernel_array(context.t_min)
        self.hi = kernel_array(context.t_max)
        self.hi_max = float(self.hi.max())
        self.fixed = has_fixed_cable(self.lo, self.hi)

    def solve(
        self, pose: Any, external_wrench: Any, controller_force: Any, method: Method,
        nu: float, direction: Any, model: str,
    ) -> StreamResult | None:
        """One cycle; pose (6,) [m, rad], wrenches (6,) [N, N·m] or None, all already checked
        finite and in range. None: not handled here, use :func:`distribute`."""
        kd = self.kd
        ctx = self.context
        mode = MODES.get(method)
        if kd is None or mode is None or ctx.robot is not self.robot:
            return None
        if mode == K.MODE_IS and ctx.so_form != "corners":
            return None
        if ctx.previous is not None and (ctx.max_step is not None
                                         or ctx.max_deviation is not None):
            return None
        if method is Method.INTERMEDIATE and not 0.0 <= nu < 1.0:
            return None
        X = self.X
        X[:] = pose
        w = self.w
        if external_wrench is None:
            w.fill(0.0)
        else:
            w[:] = external_wrench
        if controller_force is not None:
            w -= np.asarray(controller_force, dtype=np.float64)
        probe, d = kd.direction(DEFAULT_DIRECTION if mode == K.MODE_BM else direction)
        out, iout, lo, hi = self.out, self.iout, self.lo, self.hi
        if model == "I" or self.point_robot:
            code = K.cycle_point(X, w, True, kd.mg, kd.A, kd.Bp, kd.ES, kd.dead, lo, hi, kd.j1,
                                 kd.j2, kd.basic, mode, float(nu), probe, d, kd.mcom, GRAVITY,
                                 kd.torque, out, iout)
        else:
            code = K.cycle_pulleys(X, w, True, kd.mg, kd.A, kd.Bp, kd.axis, kd.radius, kd.Rh,
                                   FD_STEP, kd.ES, kd.dead, lo, hi, kd.j1, kd.j2, kd.basic, mode,
                                   float(nu), probe, d, kd.mcom, GRAVITY, kd.torque, out, iout)
        m = self.m
        if code == K.SINGULAR:  # a cable of ~zero length: stop (t_min as the tensions)
            return (self.lo.tolist(), (self.lo * kd.torque).tolist(), Status.SINGULAR.value,
                    False, "emergency_stop")
        if code != K.OK and code != K.UNSTABLE:  # FALLBACK or EMPTY: the full path decides
            return None
        t = out[self.ot:self.ot + m]
        if code == K.UNSTABLE:
            status = Status.UNSTABLE
        else:
            status = VERDICTS[verdict_code(
                float(out[K.O_RESIDUAL]), float(out[K.O_SCALE]), float(out[K.O_MARGIN_MIN]),
                float(out[K.O_MARGIN_MAX]), self.hi_max,
                self.fixed or int(iout[K.I_KIND]) != K.KIND_POLYGON, math.nan)]
        feasible = status is Status.FEASIBLE or status is Status.DEGENERATE
        if feasible:
            ctx.previous = t.copy()
        return (t.tolist(), out[self.otq:self.otq + m].tolist(), status.value, feasible,
                "none" if feasible else "emergency_stop")


__all__ = ["StreamResult", "StreamSolver"]
