"""The lean entry of :func:`solvers.tension.distribute` for the kernel methods (barycenter,
sotda_corners, intermediate with the corner form) at redundancy 2.

A control cycle is one kernel run; what the Python around it used to cost (argument
validation in numpy, the wrench built in Python, the 22 positional kernel arguments, the
Polygon and details built eagerly, a frozen dataclass's __init__) is replaced by:

- the inputs copied into one request record (pose | wrench | controller force,
  :mod:`solvers.tension.kernel.records`; the context's buffer) whose finiteness and range the
  kernel checks;
- the robot constants, bounds and probe taken from the context's :class:`KernelData`;
- the plan of the (method, model) pair from the one gate (:func:`kernel_plan`, cached on the
  context) and one :meth:`KernelData.run`;
- a :class:`KernelDistribution` over the output record: tensions, status and action set at
  once, the other fields on first access.

:func:`distribute_lean` answers what it can answer exactly as the full path does (same
kernel, same numbers, same status rule, the same :func:`kernel_answer`;
tests/solvers/tension/test_kernel_golden.py checks it bit for bit). It returns None, without
running the kernel, when the full path must do everything: an argument that is not a plain
6-vector, a bad direction or ν, a rate-limited context, a call the gate does not give to the
kernel. When the kernel ran but cannot answer (FALLBACK: the reference path decides;
INVALID: an input out of range, which the full path's validation names), it returns the
:class:`KernelOutcome` it holds and the full path finishes from it: the kernel runs once per
call.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.kernel import compiled
from solvers.tension.kernel.plan import KernelPlan, kernel_plan
from solvers.tension.kernel.polygon import kernel_answer, kernel_distribution
from solvers.tension.result import Distribution

Array = npt.NDArray[np.float64]

_F8 = np.dtype(np.float64)
_IS, _OK, _UNSTABLE = compiled.MODE_IS, compiled.OK, compiled.UNSTABLE
_SIX = (6,)
_NDARRAY = np.ndarray


class KernelOutcome(NamedTuple):
    """A kernel run the lean entry could not answer: its plan, output record and code
    (FALLBACK or INVALID), for the full path to finish without running the kernel again."""

    plan: KernelPlan
    out: Array
    code: int


def plain_vector(a: Any) -> bool:
    """a is a (6,) writable C-contiguous float64 array: the kernel takes it as it is (any
    other array type would compile a new specialisation)."""
    return (
        type(a) is np.ndarray
        and a.shape == _SIX
        and a.dtype is _F8
        and a.flags.c_contiguous
        and a.flags.writeable
    )


def declines(ctx: DistributionContext, mode: int, nu: float) -> bool:
    """The lean entries leave this cycle to the full path: intermediate with ν outside
    [0, 1) (the full path names it), or a rate-limited context with previous tensions (the
    continuity rule, ``kernel.polygon.rate_limited_answer``)."""
    if mode == _IS and not 0.0 <= nu < 1.0:
        return True
    return ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None)


def distribute_lean(
    robot: Robot,
    pose: Any,
    wrench: Any,
    external_wrench: Any,
    controller_force: Any,
    method: Any,
    nu: Any,
    direction: Any,
    model: Any,
    ctx: DistributionContext,
) -> Distribution | KernelOutcome | None:
    """``distribute(robot, pose, ...)`` without twist / acceleration / bounds / reference
    (module doc): the answer, the outcome of a kernel run the full path finishes, or None
    (the kernel did not run)."""
    plan = kernel_plan(robot, method, ctx, model)
    if plan is None:
        return None
    if type(nu) is not float:
        if type(nu) is not int:
            return None
        nu = float(nu)
    mode = plan.mode
    if (mode == _IS and not 0.0 <= nu < 1.0) or (
        ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None)
    ):
        return None  # ``declines``, inline
    kd = ctx.kernel_data
    gravity = 1 if wrench is None else 0
    part = external_wrench if gravity else wrench
    if (
        controller_force is None
        and type(pose) is _NDARRAY
        and type(part) is _NDARRAY
        and pose.shape == _SIX
        and part.shape == _SIX
    ):  # fill_request, inline
        pose_part, wrench_part, _ = kd.parts
        try:
            pose_part[...] = pose
            wrench_part[...] = part
        except (TypeError, ValueError):  # as fill_request: the full path reports it
            return None
        request = kd.request12
    elif part is None and controller_force is None and plain_vector(pose):
        request = pose
    else:
        request = kd.fill_request(pose, part, controller_force)
        if request is None:
            return None
    lo, hi = ctx.t_min, ctx.t_max
    try:
        out, code, probe_d = kd.run(plan.point, request, mode, nu, gravity, lo, hi, direction)
    except InvalidInputError:  # a bad direction: the full path reports it, after the others
        return None
    if code in (_OK, _UNSTABLE):  # kernel_answer's first case (no rate limit here)
        return kernel_distribution(ctx, kd, plan.method, out, code, None, mode, nu)
    answer = kernel_answer(robot, ctx, kd, plan, out, code, lo, hi, nu, probe_d)
    return answer if answer is not None else KernelOutcome(plan, out, code)


__all__ = ["KernelOutcome", "declines", "distribute_lean", "plain_vector"]
