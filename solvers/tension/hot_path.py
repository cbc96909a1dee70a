"""The lean entry of :func:`solvers.tension.distribute` for the kernel methods (barycenter,
sotda_corners, intermediate with the corner form) at redundancy 2 (issue 18.1).

A control cycle is one kernel call; what the Python around it used to cost (argument
validation in numpy, the wrench built in Python, the 22 positional kernel arguments, the
Polygon and details built eagerly, a frozen dataclass's __init__) is replaced by:

- the inputs joined into one request record (pose | wrench | controller force,
  :mod:`solvers.tension.kernel_records`) whose finiteness and range the kernel checks;
- the robot constants, bounds and probe taken from the context's :class:`KernelData`;
- a :class:`KernelDistribution` whose details are built on first access.

:func:`distribute_lean` answers only what it can answer exactly as the full path does (same
kernel, same numbers, same status rule; tests/solvers/tension/test_kernel_golden.py checks it
bit for bit); for everything else — an argument that is not a plain 6-vector or fails the
kernel's range check, bounds or twist / acceleration given, a rate limit, an empty polygon,
a singular pose, the kernel's fallback — it returns None and ``distribute`` takes its full
path, which validates and raises as before.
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
    UNSTABLE_MESSAGE,
    KernelData,
    kernel_data,
    kernel_distribution,
    kernel_status,
)
from solvers.tension.result import Distribution, Method, Status

Array = npt.NDArray[np.float64]

#: method (a Method or its name: a StrEnum member hashes as its value) -> (Method, mode)
LEAN_METHODS: dict[str, tuple[Method, int]] = {
    Method.BARYCENTER: (Method.BARYCENTER, K.MODE_BM),
    Method.SOTDA_CORNERS: (Method.SOTDA_CORNERS, K.MODE_SO),
    Method.INTERMEDIATE: (Method.INTERMEDIATE, K.MODE_IS),
}
_F8 = np.dtype(np.float64)
_SIX = (6,)
_ZERO6 = np.zeros(6)


def plain_vector(a: Any) -> bool:
    """a is a (6,) writable C-contiguous float64 array: the kernel takes it as it is (any
    other array type would compile a new specialisation)."""
    return (type(a) is np.ndarray and a.shape == _SIX and a.dtype is _F8
            and a.flags.c_contiguous and a.flags.writeable)


def request_record(pose: Any, wrench: Any, controller_force: Any) -> Array | None:
    """The kernel request pose | wrench | controller force (absent trailing parts left off),
    or None when a part is not a sequence of 6 numbers (the full validation decides)."""
    if wrench is None and controller_force is None:
        if plain_vector(pose):
            return pose  # type: ignore[no-any-return]
        parts: tuple[Any, ...] = (pose,)
    elif controller_force is None:
        parts = (pose, wrench)
    else:
        parts = (pose, _ZERO6 if wrench is None else wrench, controller_force)
    try:
        for p in parts:
            if len(p) != 6:
                return None
        request = np.concatenate(parts, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return request if request.shape == (6 * len(parts),) else None


def lean_kernel(ctx: DistributionContext, robot: Robot, method: Any) -> KernelData | None:
    """The context's kernel data if ``method`` is a kernel method this context serves."""
    if ctx.robot is not robot or not ctx.use_kernel:
        return None
    if ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None):
        return None  # rate limited: fast.polygon_fast (continuity) decides
    return kernel_data(ctx)


def distribute_lean(
    robot: Robot, pose: Any, wrench: Any, external_wrench: Any, controller_force: Any,
    method: Any, nu: Any, direction: Any, model: Any, ctx: DistributionContext,
) -> Distribution | None:
    """``distribute(robot, pose, ...)`` without twist / acceleration / bounds / reference
    (module doc); None: not answered here."""
    lean = LEAN_METHODS.get(method) if isinstance(method, str) else None
    if lean is None:
        return None
    meth, mode = lean
    if type(nu) is not float and type(nu) is not int:
        return None
    nu = float(nu)
    if mode == K.MODE_IS and not (ctx.so_form == "corners" and 0.0 <= nu < 1.0):
        return None
    if model == "I":
        point_model = True
    elif model == "II":
        point_model = False
    else:
        return None
    kd = lean_kernel(ctx, robot, meth)
    if kd is None:
        return None
    gravity = 1 if wrench is None else 0
    request = request_record(pose, external_wrench if gravity else wrench, controller_force)
    if request is None:
        return None
    if mode == K.MODE_BM:
        probe_d = kd.default_probe
    else:
        try:
            probe_d = kd.probe(direction)
        except InvalidInputError:  # the full path reports it, after the other inputs
            return None
    bounds, fixed = kd.bounds(ctx.t_min, ctx.t_max)
    out, code = kd.call(point_model, request, bounds, probe_d, mode, nu, gravity, fixed)
    if code != K.OK and code != K.UNSTABLE:
        return None
    status = kernel_status(out)
    return kernel_distribution(ctx, kd, meth, out, status,
                               UNSTABLE_MESSAGE if status is Status.UNSTABLE else "", None,
                               mode, nu)


__all__ = ["LEAN_METHODS", "distribute_lean", "lean_kernel", "plain_vector",
           "request_record"]
