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
- the output record reused (:func:`take_record`): each plan keeps a few records
  (:class:`OutputRecord`) with the views a result hands out (tensions, motor torques, wrench)
  made once, and the kernel writes into one that nothing refers to any more. Reference counts
  decide: a result, any array of it or view of those arrays, its details and the context's
  previous tensions each hold a reference, so a record is reused only when no caller can
  see it change; a loop that drops its last-but-one answer alternates between two records;
- a :class:`KernelDistribution` over the output record: every field set at once (the arrays
  the record's views, the numbers read through its memoryview), ``details`` on first access.

The control cycle's common case is taken by the C entry (:mod:`solvers.tension.kernel.centry`),
which answers the same; this module is its reference and serves every other case.

A context is used by one thread at a time (its request buffer and records are shared by its
calls).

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

import sys
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Robot
from solvers.tension.continuity import DistributionContext
from solvers.tension.kernel import centry, compiled, records
from solvers.tension.kernel.data import KernelData
from solvers.tension.kernel.plan import KernelPlan, kernel_plan
from solvers.tension.kernel.polygon import KernelDistribution, kernel_answer
from solvers.tension.result import Distribution, Method, Status
from solvers.tension.verdict import VERDICT_ACTIONS, VERDICTS, stability_verdict

Array = npt.NDArray[np.float64]

_IS, _OK, _UNSTABLE = compiled.MODE_IS, compiled.OK, compiled.UNSTABLE


class KernelOutcome(NamedTuple):
    """A kernel run the lean entry could not answer: its plan, output record and code
    (FALLBACK or INVALID), for the full path to finish without running the kernel again."""

    plan: KernelPlan
    out: Array
    code: int


class OutputRecord(NamedTuple):
    """An output record (``records.output_layout``) kept for reuse, with the views of it a
    result hands out, made once: reusing the record saves its allocation and those views."""

    out: Array  # the record (size,)
    tensions: Array  # t (m,) [N]
    torques: Array  # motor torques (m,) [N·m]
    wrench: Array  # the wrench balanced (6,) [N, N·m]
    header: memoryview  # the record's numbers by index (one float per read)
    tension_numbers: memoryview  # t as a memoryview (its tolist is a stream reply's list)
    torque_numbers: memoryview  # the motor torques, likewise


#: output records a plan keeps (a loop that keeps its last result and the context's previous
#: tensions needs two)
MAX_RECORDS = 3


def _make_record(size: int, fields: tuple[slice, slice, slice]) -> OutputRecord:
    out = np.empty(size)
    numbers = out.data
    return OutputRecord(
        out,
        out[fields[0]],
        out[fields[1]],
        out[fields[2]],
        numbers,
        numbers[fields[0]],
        numbers[fields[1]],
    )


def _counts(rec: OutputRecord) -> tuple[int, int, int, int]:
    """The reference counts :func:`take_record` reads (record, tensions, torques, wrench)."""
    return (
        sys.getrefcount(rec.out),
        sys.getrefcount(rec.tensions),
        sys.getrefcount(rec.torques),
        sys.getrefcount(rec.wrench),
    )


#: the reference counts of a free record (nothing but its OutputRecord refers to it) and of
#: a free view of it, as :func:`take_record` reads them (measured here, not assumed)
FREE_RECORD_COUNT, FREE_VIEW_COUNT, _, _ = _counts(
    _make_record(20, (slice(0, 2), slice(2, 4), slice(4, 10)))
)


def take_record(plan: KernelPlan, kd: KernelData) -> OutputRecord:
    """An output record of ``plan`` that no result, view of it or context refers to any
    more (reference counts: a kept result, a kept ``tensions`` array, the context's previous
    tensions, details built from it all hold one), else a new one (kept while fewer than
    :data:`MAX_RECORDS`). The kernel writes the next call's answer into it, so a result the
    caller keeps never shares its arrays with a later call."""
    pool = plan.records
    rc = sys.getrefcount
    for rec in pool:
        if (
            rc(rec.out) == FREE_RECORD_COUNT
            and rc(rec.tensions) == FREE_VIEW_COUNT
            and rc(rec.torques) == FREE_VIEW_COUNT
            and rc(rec.wrench) == FREE_VIEW_COUNT
        ):
            return rec
    rec = _make_record(kd.size, kd.fields)
    if len(pool) < MAX_RECORDS:
        pool.append(rec)
    return rec


def declines(ctx: DistributionContext, mode: int, nu: float) -> bool:
    """The lean entries leave this cycle to the full path: intermediate with ν outside
    [0, 1) (the full path names it), or a rate-limited context with previous tensions (the
    continuity rule, ``kernel.polygon.rate_limited_answer``)."""
    if mode == _IS and not 0.0 <= nu < 1.0:
        return True
    return ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None)


def record_distribution(
    ctx: DistributionContext,
    kd: KernelData,
    meth: Method,
    rec: OutputRecord,
    code: int,
    mode: int,
    nu: float,
) -> KernelDistribution:
    """The :class:`KernelDistribution` of a kernel run with code OK or UNSTABLE (no rate
    limit) into ``rec``: ``kernel.polygon.kernel_distribution``'s fields (the same verdict
    table and stability rule on the same numbers), its arrays the record's views, the
    numbers read through the record's memoryview; ``details`` built on first access."""
    h = rec.header
    if code == _OK:
        status, action = _BY_VERDICT[int(h[_O_VERDICT])]
        message = ""
    else:
        unstable, message = stability_verdict(h[_O_STABLE] != 0.0, h[_O_STABLE_AT] != 0.0)
        status, action = unstable or Status.UNSTABLE, "emergency_stop"
    t = rec.tensions
    if action == "none":
        ctx.previous = t
    residual = h[_O_RESIDUAL]
    d = _new(KernelDistribution)  # the fields, without the frozen __init__'s cost
    fields = {
        "tensions": t,
        "motor_torques": rec.torques,
        "status": status,
        "action": action,
        "residual": residual,
        "scaled_residual": residual / h[_O_SCALE],
        "margin_min": h[_O_MARGIN_MIN],
        "margin_max": h[_O_MARGIN_MAX],
        "wrench": rec.wrench,
        "method": meth,
    }
    if message:  # else the class default ""
        fields["message"] = message
    _set_dict(d, fields)
    _set_record(d, (rec.out, kd, mode, nu))
    return d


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
    if declines(ctx, mode, nu):
        return None
    kd = ctx.kernel_data
    gravity = 1 if wrench is None else 0
    request = kd.fill_request(pose, external_wrench if gravity else wrench, controller_force)
    if request is None:
        return None
    lo, hi = ctx.t_min, ctx.t_max
    rec = take_record(plan, kd)
    try:
        _, code, probe_d = kd.run(
            plan.point, request, mode, nu, gravity, lo, hi, direction, rec.out
        )
    except InvalidInputError:  # a bad direction: the full path reports it, after the others
        return None
    if code == _OK:
        return record_distribution(ctx, kd, plan.method, rec, code, mode, nu)
    return lean_tail(robot, ctx, kd, plan, rec, code, mode, nu, probe_d, lo, hi)


def lean_tail(
    robot: Robot,
    ctx: DistributionContext,
    kd: KernelData,
    plan: KernelPlan,
    rec: OutputRecord,
    code: int,
    mode: int,
    nu: float,
    probe_d: Array,
    lo: Array,
    hi: Array,
) -> Distribution | KernelOutcome:
    """The answer of a kernel run into ``rec`` whose code is not OK (the lean entries share
    it: :func:`distribute_lean` and the C entry, ``kernel.centry``): UNSTABLE's, else
    :func:`kernel_answer`'s, else the :class:`KernelOutcome` the full path finishes."""
    if code == _UNSTABLE:  # kernel_answer's first case (no rate limit here)
        return record_distribution(ctx, kd, plan.method, rec, code, mode, nu)
    out = rec.out
    answer = kernel_answer(robot, ctx, kd, plan, out, code, lo, hi, nu, probe_d)
    return answer if answer is not None else KernelOutcome(plan, out, code)


_new = object.__new__
_O_VERDICT, _O_RESIDUAL = records.O_VERDICT, records.O_RESIDUAL
_O_SCALE, _O_MARGIN_MIN, _O_MARGIN_MAX = records.O_SCALE, records.O_MARGIN_MIN, records.O_MARGIN_MAX
_O_STABLE, _O_STABLE_AT = records.O_STABLE, records.O_STABLE_AT
_BY_VERDICT = tuple(zip(VERDICTS, VERDICT_ACTIONS, strict=True))  # verdict code -> both
#: sets the result's record slot and its whole __dict__ in one step each (the frozen
#: dataclass's __setattr__ refuses both)
_set_record = KernelDistribution._record.__set__  # type: ignore[attr-defined]
_set_dict = next(
    c.__dict__["__dict__"] for c in KernelDistribution.__mro__ if "__dict__" in c.__dict__
).__set__


#: the result fields the C entry sets, in the order it sets them (``message`` besides)
ENTRY_FIELDS = (
    "tensions",
    "motor_torques",
    "status",
    "action",
    "residual",
    "scaled_residual",
    "margin_min",
    "margin_max",
    "wrench",
    "method",
)


#: the control cycle's lean entry: the C entry (``kernel.centry``; the same answers, the
#: common case without CPython around the kernel) where it is built, else distribute_lean
lean_entry = centry.configure(
    distribute_lean,
    lean_tail,
    take_record,
    KernelDistribution,
    _BY_VERDICT,
    ENTRY_FIELDS,
    (_O_VERDICT, _O_RESIDUAL, _O_SCALE, _O_MARGIN_MIN, _O_MARGIN_MAX),
    lambda: _make_record(20, (slice(0, 2), slice(2, 4), slice(4, 10))),
    (
        (
            DistributionContext,
            (
                "robot",
                "use_kernel",
                "kernel_data",
                "so_form",
                "previous",
                "max_step",
                "max_deviation",
                "t_min",
                "t_max",
            ),
        ),
        (KernelData, ("c_entry", "plans", "_bounds", "_last_dir", "_last_probe")),
    ),
)


__all__ = [
    "FREE_RECORD_COUNT",
    "FREE_VIEW_COUNT",
    "MAX_RECORDS",
    "KernelOutcome",
    "OutputRecord",
    "declines",
    "distribute_lean",
    "lean_entry",
    "lean_tail",
    "record_distribution",
    "take_record",
]
