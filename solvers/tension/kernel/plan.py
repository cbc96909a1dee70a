"""The one gate to the compiled kernel: which calls it serves, and in which mode.

Every entry that can use the kernel — :func:`solvers.tension.distribute` (its lean entry and
its full path), :func:`solvers.tension.distribute_batch`, :class:`solvers.tension.kernel.stream.
StreamSolver` and the warm-up — asks :func:`kernel_plan`, which decides from one table
(:data:`KERNEL_MODES`, method → kernel selection mode) and one rule:

    the context serves the kernel (``use_kernel``), the robot is spatial (dof 6) at
    redundancy 2 (the context has a free pair, :func:`solvers.tension.kernel.data.kernel_data`),
    the method is in :data:`KERNEL_MODES`, the geometric model is "I" or "II", and the
    intermediate method uses the corner form of SOTDA (``so_form == "corners"``).

The table's part of the decision (method, mode, point model) of a (method, model) pair is
kept on the context's :class:`KernelData` (``plans``), so a control loop pays for it once; the
context's settings (``use_kernel``, ``so_form``) are read per call.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.kernel import compiled
from solvers.tension.kernel.data import KernelData, kernel_data
from solvers.tension.result import Method

#: the kernel's methods and their selection modes (the one table)
KERNEL_MODES: dict[Method, int] = {
    Method.BARYCENTER: compiled.MODE_BM,
    Method.SOTDA_CORNERS: compiled.MODE_SO,
    Method.INTERMEDIATE: compiled.MODE_IS,
}
KERNEL_METHODS = frozenset(KERNEL_MODES)


class KernelPlan(NamedTuple):
    """How the kernel serves a call: the method, its selection mode (``compiled.MODE_*``)
    and the kernel's geometric model (True: point exit points, model I or no pulleys);
    ``records``: the output records the calls of this plan reuse once no result refers to
    them (``kernel.lean.take_record``; filled on use)."""

    method: Method
    mode: int
    point: bool
    records: list[Any]


def _plan(kd: KernelData, method: Any, model: Any) -> KernelPlan | None:
    """The table part of the rule (module doc): method and model."""
    if not isinstance(method, str) or type(model) is not str or model not in ("I", "II"):
        return None
    try:
        meth = Method(method)
    except ValueError:
        return None
    mode = KERNEL_MODES.get(meth)
    return None if mode is None else KernelPlan(meth, mode, model == "I" or kd.point, [])


def kernel_plan(
    robot: Robot, method: Any, ctx: DistributionContext, model: Any = "I"
) -> KernelPlan | None:
    """The kernel's plan for ``method`` (a :class:`Method` or its name) and geometric
    ``model`` on ``robot`` with context ``ctx``, or None when the kernel does not serve the
    call (module doc). Cached per (method, model) on the context's kernel data."""
    if ctx.robot is not robot or not ctx.use_kernel:
        return None
    kd = ctx.kernel_data
    if kd is None:
        kd = kernel_data(ctx)
        if kd is None:
            return None
    plans = kd.plans
    try:
        plan = plans[method, model]
    except KeyError:
        plan = _plan(kd, method, model)
        if len(plans) < 64:
            plans[method, model] = plan
    except TypeError:  # an unhashable argument: not a kernel call (the full path names it)
        return None
    if plan is not None and plan.mode == _IS and ctx.so_form != "corners":
        return None  # the context's SOTDA form may change between calls: checked per call
    return plan


_IS = compiled.MODE_IS


__all__ = ["KERNEL_METHODS", "KERNEL_MODES", "KernelPlan", "kernel_plan"]
