"""The lean entry of :func:`solvers.tension.distribute` for the kernel methods (barycenter,
sotda_corners, intermediate with the corner form) at redundancy 2.

A control cycle is one kernel call; what the Python around it used to cost (argument
validation in numpy, the wrench built in Python, the 22 positional kernel arguments, the
Polygon and details built eagerly, a frozen dataclass's __init__) is replaced by:

- the inputs copied into one request record (pose | wrench | controller force,
  :mod:`solvers.tension.kernel_records`; the context's buffer) whose finiteness and range the
  kernel checks;
- the robot constants, bounds and probe taken from the context's :class:`KernelData`;
- the (method, model) pair looked up once per context (``KernelData.plans``) and the
  compiled entry point called directly (``KernelData.call_own``);
- a :class:`KernelDistribution` over the output record: tensions, status and action set at
  once, the other fields on first access.

:func:`distribute_lean` answers only what it can answer exactly as the full path does (same
kernel, same numbers, same status rule; tests/solvers/tension/test_kernel_golden.py checks it
bit for bit); for everything else — an argument that is not a plain 6-vector or fails the
kernel's range check, bounds or twist / acceleration given, a rate limit, an empty polygon,
the kernel's fallback — it returns None and ``distribute`` takes its full
path, which validates and raises as before. A singular pose (a cable of ~zero length) is
answered here by ``fast.singular_distribution``, the full path's own answer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot
from solvers.tension import _kernel as K
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import (
    KernelData,
    kernel_data,
    kernel_distribution,
    singular_distribution,
)
from solvers.tension.result import Distribution, Method

Array = npt.NDArray[np.float64]

#: method (a Method or its name: a StrEnum member hashes as its value) -> (Method, mode)
LEAN_METHODS: dict[str, tuple[Method, int]] = {
    Method.BARYCENTER: (Method.BARYCENTER, K.MODE_BM),
    Method.SOTDA_CORNERS: (Method.SOTDA_CORNERS, K.MODE_SO),
    Method.INTERMEDIATE: (Method.INTERMEDIATE, K.MODE_IS),
}
_F8 = np.dtype(np.float64)
_empty, _OK, _UNSTABLE, _SINGULAR = np.empty, K.OK, K.UNSTABLE, K.SINGULAR
_BM, _IS = K.MODE_BM, K.MODE_IS
_SIX = (6,)
_NDARRAY = np.ndarray


def plain_vector(a: Any) -> bool:
    """a is a (6,) writable C-contiguous float64 array: the kernel takes it as it is (any
    other array type would compile a new specialisation)."""
    return (type(a) is np.ndarray and a.shape == _SIX and a.dtype is _F8
            and a.flags.c_contiguous and a.flags.writeable)


def lean_plan(kd: KernelData, method: Any, model: Any) -> tuple[Method, int, bool] | None:
    """(Method, kernel mode, kernel point model) for a kernel method and geometric model,
    stored in ``kd.plans`` for the next calls (None: not a lean pair; stored as such)."""
    lean = LEAN_METHODS.get(method) if isinstance(method, str) else None
    plan = None
    if lean is not None and type(model) is str and (model == "I" or model == "II"):
        plan = (lean[0], lean[1], model == "I" or kd.point)
    try:
        if len(kd.plans) < 64:
            kd.plans[method, model] = plan
    except TypeError:  # an unhashable argument: the full path names it
        pass
    return plan


def declines(ctx: DistributionContext, mode: int, nu: float) -> bool:
    """The lean path leaves this cycle to the full path: intermediate with ν outside [0, 1)
    or another SOTDA form than the corners, or a rate-limited context with previous tensions
    (``fast.polygon_fast`` applies the continuity rule)."""
    if mode == _IS and not (ctx.so_form == "corners" and 0.0 <= nu < 1.0):
        return True
    return ctx.previous is not None and (ctx.max_step is not None
                                         or ctx.max_deviation is not None)


def distribute_lean(
    robot: Robot, pose: Any, wrench: Any, external_wrench: Any, controller_force: Any,
    method: Any, nu: Any, direction: Any, model: Any, ctx: DistributionContext,
) -> Distribution | None:
    """``distribute(robot, pose, ...)`` without twist / acceleration / bounds / reference
    (module doc); None: not answered here. The stream's solver calls it too
    (``stream_solver.StreamSolver``), with lists for the pose and the wrenches."""
    if ctx.robot is not robot or not ctx.use_kernel:
        return None
    kd = ctx._kernel_data
    if kd is None:
        kd = kernel_data(ctx)
        if kd is None:
            return None
    try:
        plan = kd.plans[method, model]
    except (KeyError, TypeError):  # a first call, or an unhashable argument
        plan = lean_plan(kd, method, model)
    if plan is None:
        return None
    meth, mode, point = plan
    if type(nu) is not float:
        if type(nu) is not int:
            return None
        nu = float(nu)
    if declines(ctx, mode, nu):
        return None
    if mode == _BM:
        probe_d = kd.default_probe
    elif direction is kd._last_dir:  # KernelData.probe, its identity cache checked here
        probe_d = kd._last_probe
    else:
        try:
            probe_d = kd.probe(direction)
        except InvalidInputError:  # the full path reports it, after the other inputs
            return None
    gravity = 1 if wrench is None else 0
    part = external_wrench if gravity else wrench
    if controller_force is None and type(pose) is _NDARRAY and type(part) is _NDARRAY \
            and pose.shape == _SIX and part.shape == _SIX:  # fill_request, inline
        pose_part, wrench_part, _ = kd.parts
        try:
            pose_part[...] = pose
            wrench_part[...] = part
        except (TypeError, ValueError):  # as fill_request: the full path reports it
            return None
        request = kd.request12
        own = True
    elif part is None and controller_force is None and plain_vector(pose):
        request = pose
        own = False
    else:
        request = kd.fill_request(pose, part, controller_force)
        if request is None:
            return None
        own = True
    lo, hi = ctx.t_min, ctx.t_max
    cached = kd._bounds  # KernelData.bounds, its cache checked here
    if cached is not None and cached[0] is lo and cached[1] is hi:
        bounds, fixed = cached[2], cached[3]
    else:
        bounds, fixed = kd.bounds(lo, hi)
    direct = kd.direct[point] if own else None
    if direct is not None:  # KernelData.call_own, inline
        out = _empty(kd.size)
        code = direct(kd.robot, request, bounds, probe_d, mode, nu, gravity, fixed, out)
    elif own:  # every argument of the types KernelData.call_own takes
        out, code = kd.call_own(point, request, bounds, probe_d, mode, nu, gravity, fixed)
    else:
        out, code = kd.call(point, request, bounds, probe_d, mode, nu, gravity, fixed)
    if code != _OK and code != _UNSTABLE:
        if code == _SINGULAR:
            return singular_distribution(robot, ctx, kd, meth, out, lo, hi)
        return None
    return kernel_distribution(ctx, kd, meth, out, code, None, mode, nu)


__all__ = ["LEAN_METHODS", "declines", "distribute_lean", "lean_plan", "plain_vector"]
