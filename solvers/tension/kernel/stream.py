"""Lean per-stream solver for the control stream's hot path.

:class:`StreamSolver` answers one control cycle with only what a stream reply needs
(:class:`StreamResult`: tensions, motor torques, status, feasible, action, diagnostic
tensions; the reply rule: no command numbers unless the action is "none"), with one kernel
run (:meth:`KernelData.run`) for the calls the gate gives to the kernel
(:func:`solvers.tension.kernel.plan.kernel_plan`: the redundancy-2 polygon methods) when the
wrench is gravity + external wrench − controller force. A stream's method, ν, direction and
model are fixed when it opens, so what they decide (the plan, the probe) is prepared once
(:meth:`StreamSolver.solve` checks that it is handed the same objects); per message it copies
the request (a list through a C array over the request buffer), runs the kernel into a reused
output record (``kernel.lean.take_record``) and reads the reply from it (lists from its
memoryviews), building no :class:`Distribution`. Same request record, kernel, arguments and rules as
:func:`solvers.tension.kernel.lean.distribute_lean` (the gate, ``declines``, the verdict
table), so the same numbers (tests/solvers/tension/test_kernel_golden.py, test_hot_path.py).

An elastically unstable choice (UNSTABLE), an empty polygon (INFEASIBLE, its particular
solution as the diagnostic tensions) and a cable of ~zero length (SINGULAR) are answered here,
with ``emergency_stop``; when the kernel falls back (an ill-conditioned partition) the
reference path finishes the cycle from the kernel's outcome (``dispatch.distribute_outcome``),
so the kernel runs once per message. Every other case returns None, without a kernel run, and
the caller uses :func:`solvers.tension.distribute`: another method, a robot without
redundancy 2, rate limiting on the context (``max_step`` / ``max_deviation``), or an input the
request record does not take.
"""

from __future__ import annotations

import ctypes
import types
from typing import Any, NamedTuple

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.dispatch import distribute_outcome
from solvers.tension.kernel import centry, compiled, records
from solvers.tension.kernel.data import kernel_data
from solvers.tension.kernel.lean import KernelOutcome, declines, take_record
from solvers.tension.kernel.plan import KernelPlan, kernel_plan
from solvers.tension.result import DIAGNOSTIC_STATUSES, Distribution, Status
from solvers.tension.verdict import VERDICT_ACTIONS, VERDICTS


class StreamResult(NamedTuple):
    """One stream reply's solver fields, read by name, under the reply rule of
    :class:`solvers.tension.Distribution`: ``tensions`` and ``motor_torques`` are None unless
    the action is "none" (then inside [t_min, t_max] exactly); ``diagnostic_tensions`` is
    ``Distribution.diagnostic_tensions``."""

    tensions: list[float] | None  # (m,) [N], the command
    motor_torques: list[float] | None  # (m,) [N·m], the command
    status: str  # a Status value
    feasible: bool  # the tensions may be applied (feasible / degenerate)
    action: str  # "none" | "emergency_stop"
    diagnostic_tensions: list[float] | None = None  # (m,) [N], never a command


#: per verdict code (verdict.VERDICTS): (status value, feasible, action)
_REPLY_BY_VERDICT: tuple[tuple[str, bool, str], ...] = tuple(
    (s.value, a == "none", str(a)) for s, a in zip(VERDICTS, VERDICT_ACTIONS, strict=True)
)
_UNSTABLE: tuple[str, bool, str] = (Status.UNSTABLE.value, False, "emergency_stop")
_INFEASIBLE: tuple[str, bool, str] = (Status.INFEASIBLE.value, False, "emergency_stop")
_OK, _CODE_UNSTABLE, _SINGULAR = compiled.OK, compiled.UNSTABLE, compiled.SINGULAR
_EMPTY, _FALLBACK = compiled.EMPTY, compiled.FALLBACK
_DIAGNOSTIC = frozenset(s.value for s in DIAGNOSTIC_STATUSES)
_SINGULAR_RESULT = StreamResult(None, None, Status.SINGULAR.value, False, "emergency_stop")
_O_VERDICT = records.O_VERDICT
_SIX_DOUBLES = ctypes.c_double * 6
_SEQUENCES = (list, tuple)
#: a StreamResult from its six fields (NamedTuple's own __new__ is a Python function)
_tuple_new = tuple.__new__
#: per verdict code: (status value, feasible, action, diagnostic tensions sent), for the C entry
_C_REPLIES = tuple((s, f, a, s in _DIAGNOSTIC) for s, f, a in _REPLY_BY_VERDICT)


class _Prepared(NamedTuple):
    """What a stream's (method, ν, direction, model) decides, as handed in and prepared."""

    method: Any
    nu: Any
    direction: Any
    model: Any
    plan: KernelPlan
    nu_value: float


def result_of(d: Distribution) -> StreamResult:
    """The stream reply fields of a :class:`Distribution` (the reply rule)."""
    if d.action == "none":
        return StreamResult(
            d.tensions.tolist(), d.motor_torques.tolist(), d.status.value, True, d.action
        )
    diagnostic = d.diagnostic_tensions
    return StreamResult(
        None,
        None,
        d.status.value,
        False,
        d.action,
        None if diagnostic is None else diagnostic.tolist(),
    )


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
        self._prepared: _Prepared | None = None
        if kd is not None:
            # the request's pose and wrench parts as C arrays: a list of 6 numbers is copied
            # into one in a single C loop (numpy's conversion of a list costs twice as much)
            self._pose_in, self._wrench_in = (
                _SIX_DOUBLES.from_buffer(p.data) for p in kd.parts[:2]
            )
        self._front: Any = None
        if kd is not None and kd.c_entry is not None:
            # the C entry in front of :meth:`solve` (kernel.centry): the same rules and answers
            # for a prepared stream's plain messages, the rest handed to the Python solve
            self._front = centry.stream_front(
                types.MethodType(StreamSolver.solve, self),
                self._answer,
                robot,
                context,
                kd,
                StreamResult,
                _C_REPLIES,
            )
            self.solve = self._front  # type: ignore[method-assign]

    def _prepare(self, method: Any, nu: Any, direction: Any, model: Any) -> _Prepared | None:
        """What a (method, ν, direction, model) decides, kept for the next calls (None: not
        a lean stream; the full path answers, and names a bad argument)."""
        assert self.kd is not None
        plan = kernel_plan(self.robot, method, self.context, model)
        if plan is None or type(nu) not in (float, int):
            return None
        try:
            probe = self.kd.mode_probe(plan.mode, direction)  # checked once (the run reuses it)
        except (InvalidInputError, TypeError, ValueError):  # the full path reports it
            return None
        prepared = _Prepared(method, nu, direction, model, plan, float(nu))
        # kept for the next calls when its arguments are immutable (their identity is their
        # value: a list direction could be changed in place)
        self._prepared = prepared if type(direction) is tuple else None
        if self._front is not None:
            if self._prepared is None:
                self._front.prepare(None)
            else:
                self._front.prepare(method, nu, direction, model, plan, float(nu), probe)
        return prepared

    def solve(
        self,
        pose: Any,
        external_wrench: Any,
        controller_force: Any,
        method: Any,
        nu: float,
        direction: Any,
        model: GeometricModel,
    ) -> StreamResult | None:
        """One cycle; pose (6,) [m, rad], wrenches (6,) [N, N·m] or None (lists or arrays).
        None: not handled here (the kernel did not run), use :func:`distribute`."""
        kd = self.kd
        if kd is None:
            return None
        ctx = self.context
        p = self._prepared
        if (
            p is None
            or p.method is not method
            or p.nu is not nu
            or p.direction is not direction
            or p.model is not model
        ):
            p = self._prepare(method, nu, direction, model)
            if p is None:
                return None
        plan, nu_f = p.plan, p.nu_value
        mode = plan.mode
        if ctx.robot is not self.robot or not ctx.use_kernel or declines(ctx, mode, nu_f):
            return None
        if (
            controller_force is None
            and type(pose) in _SEQUENCES
            and type(external_wrench) in _SEQUENCES
        ):  # the stream's message: lists (``KernelData.fill_request``'s rule, in C)
            try:
                self._pose_in[:] = pose
                self._wrench_in[:] = external_wrench
            except (TypeError, ValueError, OverflowError):  # the full path reports it
                return None
            request = kd.request12
        else:
            filled = kd.fill_request(pose, external_wrench, controller_force)
            if filled is None:
                return None
            request = filled
        rec = take_record(plan, kd)
        _, code, _ = kd.run(
            plan.point, request, mode, nu_f, 1, ctx.t_min, ctx.t_max, direction, rec.out
        )
        return self._answer(
            rec, code, pose, external_wrench, controller_force, plan, nu_f, direction, model
        )

    def _answer(
        self,
        rec: Any,
        code: int,
        pose: Any,
        external_wrench: Any,
        controller_force: Any,
        plan: KernelPlan,
        nu_f: float,
        direction: Any,
        model: GeometricModel,
    ) -> StreamResult | None:
        """The reply of a kernel run with ``code`` into the output record ``rec`` (the C
        entry hands every code but OK here)."""
        ctx = self.context
        out = rec.out
        if code == _OK:
            status, feasible, action = _REPLY_BY_VERDICT[int(rec.header[_O_VERDICT])]
        elif code == _CODE_UNSTABLE:
            status, feasible, action = _UNSTABLE
        elif code == _EMPTY:
            status, feasible, action = _INFEASIBLE
        elif code == _SINGULAR:  # a cable of ~zero length: stop, no tensions at all
            return _SINGULAR_RESULT
        elif code == _FALLBACK:  # the reference path decides, from this run
            return result_of(
                distribute_outcome(
                    self.robot,
                    pose,
                    external_wrench,
                    controller_force,
                    plan,
                    nu_f,
                    direction,
                    model,
                    ctx,
                    KernelOutcome(plan, out, code),
                )
            )
        else:  # INVALID: the full path names the input
            return None
        if feasible:
            ctx.previous = rec.tensions
            return _tuple_new(
                StreamResult,
                (
                    rec.tension_numbers.tolist(),
                    rec.torque_numbers.tolist(),
                    status,
                    True,
                    action,
                    None,
                ),
            )
        # infeasible / out_of_bounds / unstable (the kernel's clamp is for applicable answers)
        diagnostic = rec.tension_numbers.tolist() if status in _DIAGNOSTIC else None
        return _tuple_new(StreamResult, (None, None, status, False, action, diagnostic))


__all__ = ["StreamResult", "StreamSolver", "result_of"]
