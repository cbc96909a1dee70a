"""The kernel entered from C: the compiled cycles as C functions, and the C entry of the
control cycle (``_entry``, built from ``_entry.c`` at install) wired to them.

A control cycle through :func:`solvers.tension.distribute` spends most of its time around the
kernel when the kernel is entered from CPython: argument unboxing in numba's dispatcher, the
request copy, the output record's reference check and the result's fields cost ≈ 4 µs around
a 2-5 µs kernel. ``_entry.lean`` does that work in C for the control cycle's common case and
calls the kernel through a numba ``cfunc`` (a C function over raw pointers, compiled from the
same ``compiled.cycle_point`` / ``compiled.cycle_pulleys``, so the numbers are the same);
everything else it hands to the Python entry (``kernel.lean``), which stays the reference.

- :func:`cycle_address` compiles (or loads from numba's on-disk cache) the cfunc on first use
  and returns its address; :class:`solvers.tension.kernel.data.KernelData` publishes it to its
  C state when its own first call compiles the kernel.
- :func:`available` is False where the extension was not built (no C compiler at install), the
  checks of :func:`configure` failed, or ``CDPR_KERNEL_ENTRY=python`` is set: then every call
  takes the Python entry.
- A result the C entry built is kept beside its output record; when the caller has dropped
  it (nothing but the entry refers to it, no weak reference, its details never read, the
  record's arrays held by it alone) the next answer into that record is written into it
  instead of a new object, and a stream's last reply likewise (``_entry.reuses()`` says
  whether this interpreter's object layout allows it; else every answer is a new object).
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba import carray, types  # type: ignore[attr-defined]

from solvers.tension.kernel import compiled, records

log = logging.getLogger("cdpr.kernel")

try:  # built at install from _entry.c; optional
    from solvers.tension.kernel import _entry
except ImportError:  # pragma: no cover - a build without a C compiler
    _entry = None  # type: ignore[assignment]

_P = types.CPointer(types.float64)
_PI = types.CPointer(types.int64)
_I = types.int64
#: point model (1: model I), robot record, its length, request, its length, bounds (2, m), m,
#: probe_d (2, 6), mode, ν, gravity, fixed, output record, its length, float scratch, its
#: length, int scratch, its length -> the kernel's code
CYCLE_SIGNATURE = types.int64(
    _I, _P, _I, _P, _I, _P, _I, _P, _I, types.float64, _I, _I, _P, _I, _P, _I, _PI, _I
)

_request_ok, _point_cycle, _pulley_cycle = (
    compiled.request_ok,
    compiled.point_cycle,
    compiled.pulley_cycle,
)
_O_CODE, _INVALID = records.O_CODE, compiled.INVALID


def c_cycle(
    point: int,
    robot: Any,
    robot_n: int,
    request: Any,
    request_n: int,
    bounds: Any,
    m: int,
    probe: Any,
    mode: int,
    nu: float,
    gravity: int,
    fixed: int,
    out: Any,
    out_n: int,
    scratch_f: Any,
    nf: int,
    scratch_i: Any,
    ni: int,
) -> int:  # pragma: no cover - compiled
    """``compiled.cycle_point`` (point = 1) or ``compiled.cycle_pulleys`` over raw pointers,
    its scratch given (the C state's, sized by ``compiled.cycle_scratch``: the cycle allocates
    nothing)."""
    req = carray(request, (request_n,))
    rec = carray(out, (out_n,))
    if not _request_ok(req):
        rec[_O_CODE] = _INVALID
        return _INVALID
    R, B, P = carray(robot, (robot_n,)), carray(bounds, (2, m)), carray(probe, (2, 6))
    F, N = carray(scratch_f, (nf,)), carray(scratch_i, (ni,))
    if point:
        return _point_cycle(R, req, B, P, mode, nu, gravity, fixed, rec, F, N)
    return _pulley_cycle(R, req, B, P, mode, nu, gravity, fixed, rec, F, N)


_CFUNCS: dict[str, Any] = {}


def cycle_address() -> int:
    """The address of the kernel cycle's cfunc (both point models), compiled or loaded from the
    cache on first use (once per process)."""
    cf: Any = _CFUNCS.get("cycle")
    if cf is None:
        cf = numba.cfunc(CYCLE_SIGNATURE, cache=True)(c_cycle)
        _CFUNCS["cycle"] = cf
    return int(cf.address)


_STATE: dict[str, bool] = {"on": False}


def available() -> bool:
    """The C entry serves calls (built, configured, not switched off)."""
    return _STATE["on"]


def configure(
    fallback: Callable[..., Any],
    tail: Callable[..., Any],
    take_record: Callable[..., Any],
    result_type: type,
    verdicts: tuple[tuple[Any, str], ...],
    field_names: tuple[str, ...],
    offsets: tuple[int, int, int, int, int],
    make_record: Callable[[], Any],
    plain: tuple[tuple[type, tuple[str, ...]], ...] = (),
) -> Callable[..., Any]:
    """Configure the C entry (``kernel.lean`` calls this once) and return the entry the
    control cycle calls: ``_entry.lean`` when :func:`available`, else ``fallback``.

    ``verdicts``: (status, action) by verdict code; ``offsets``: the output header's verdict,
    residual, scale, margin_min and margin_max slots; ``make_record``: a fresh output record
    (its reference counts, read by C, are those of a free record); ``plain``: (type, the
    attribute names C reads of it) pairs (DistributionContext, KernelData) whose attributes C
    may read from the instance dict, taken only where no class of the type defines one of
    those names (a property or slot would be bypassed)."""
    _STATE["on"] = False
    if _entry is None or os.environ.get("CDPR_KERNEL_ENTRY", "").lower() == "python":
        return fallback
    applies = tuple((s, a, a == "none") for s, a in verdicts)
    modes = (compiled.MODE_BM, compiled.MODE_IS, compiled.OK)
    probe = np.zeros((2, 6))
    try:
        rec = make_record()
        free = _entry.refcounts(rec)
        if free[1] != free[2] or free[1] != free[3]:
            raise RuntimeError(f"unequal view counts of a free record: {free}")
        _entry.configure(
            np.ndarray,
            np.dtype(np.float64),
            fallback,
            tail,
            take_record,
            result_type,
            applies,
            field_names,
            offsets,
            modes,
            (free[0], free[1]),
            tuple(plain_type(t, names) for t, names in plain[:2]) + (None,) * (2 - len(plain[:2])),
        )
        address, nd, shape, f8, flags = _entry.probe_array(probe)
        seen = (address, nd, shape, f8, flags & 0x0501)
        expected = (probe.ctypes.data, 2, (2, 6), True, 0x0501)
        if seen != expected:
            raise RuntimeError(f"ndarray fields read as {seen}, expected {expected}")
    except (RuntimeError, TypeError, ValueError) as exc:  # pragma: no cover - a foreign ABI
        log.warning("the kernel's C entry is off (%s): the Python entry serves", exc)
        return fallback
    _STATE["on"] = True
    return _entry.lean


def plain_type(t: type, names: tuple[str, ...]) -> type | None:
    """t when none of its classes defines one of ``names`` (each is then a plain instance
    attribute), else None."""
    return None if any(n in vars(c) for c in t.__mro__ for n in names) else t


def new_state(robot: Any, request: Any, default_probe: Any, m: int, size: int) -> Any:
    """The C state of one KernelData (None when the C entry is off), with the kernel's
    scratch for m cables (``compiled.cycle_scratch``)."""
    if not _STATE["on"]:
        return None
    nf, ni = compiled.cycle_scratch(m)
    return _entry.State(
        robot, request, default_probe, m, size, np.empty(nf), np.empty(ni, dtype=np.int64)
    )


def front_door(
    distribute: Callable[..., Any], finish: Callable[..., Any], distribution: type
) -> Callable[..., Any]:
    """``distribute`` behind the C front door where the C entry is on, else ``distribute``.

    The front door takes a call of the control cycle's shape (robot and pose positional; any
    of ``wrench``, ``external_wrench``, ``controller_force``, ``method``, ``nu``,
    ``direction``, ``model``, ``context`` by keyword, with a context) to the C entry; a
    KernelOutcome of its kernel run goes to ``finish(robot, pose, outcome, **keywords)``; every
    other call to ``distribute`` itself. It carries ``distribute``'s name, doc and signature
    (``__wrapped__``) and pickles by name."""
    if not _STATE["on"]:
        return distribute
    kw = distribute.__kwdefaults__ or {}
    door = _entry.Front(
        distribute,
        finish,
        distribution,
        (kw["method"], kw["nu"], kw["direction"], kw["model"]),
    )
    functools.update_wrapper(door, distribute)
    return door


def stream_front(
    solve: Callable[..., Any],
    answer: Callable[..., Any],
    robot: Any,
    ctx: Any,
    kd: Any,
    result_type: type,
    replies: tuple[tuple[str, bool, str, bool], ...],
) -> Any:
    """The C front of a :class:`solvers.tension.kernel.stream.StreamSolver`'s ``solve``
    (``_entry.StreamFront``; the C entry must be on): a prepared stream's plain messages run
    the kernel in C, every other call goes to ``solve``, every kernel code but OK to
    ``answer``."""
    return _entry.StreamFront(solve, answer, robot, ctx, kd, result_type, replies)


__all__ = [
    "CYCLE_SIGNATURE",
    "available",
    "configure",
    "cycle_address",
    "front_door",
    "new_state",
    "stream_front",
]
