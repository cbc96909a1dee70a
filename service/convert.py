"""Domain results -> JSON-able values (numpy arrays, enums, dataclasses, non-finite floats).

The rule for non-finite numbers (NaN, ±inf), which JSON cannot carry:

* :func:`jsonable` (free-form ``details`` dicts and fields typed ``float | None``): NaN/inf ->
  null; such fields say so in their schema.
* :func:`numbers` (fields whose schema requires numbers): never null; a non-finite value raises
  :class:`NonFinite`, which the route turns into a status (distributions: ``solver_error`` with
  ``action: "emergency_stop"``) or a 422 ``undefined_result`` naming the input
  (service/errors.py ``UndefinedResult``).
* :func:`safe_tensions` (tension vectors of a distribution, REST and stream): False for a
  non-finite vector, and the caller marks the answer not applicable (``solver_error``,
  ``emergency_stop``), so :func:`reply_tensions` sends no numbers for it.

The reply rule (design §9; docs/service.md "What a gateway may apply") is applied to every
tension answer on the wire — REST distribute, raw problems, the stream (JSON and msgpack, the
lean path included) — by :func:`reply_tensions` alone: when ``action`` is not "none",
``tensions`` and ``motor_torques`` are null and the informative solution of an infeasible,
out_of_bounds or unstable answer goes to ``diagnostic_tensions``.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from enum import Enum
from typing import Any

import numpy as np

from solvers.tension.result import DIAGNOSTIC_STATUSES

#: status values (wire) whose candidate tensions are sent as ``diagnostic_tensions``
_DIAGNOSTIC = frozenset(s.value for s in DIAGNOSTIC_STATUSES)

if typing.TYPE_CHECKING:
    import pydantic


def jsonable(value: Any, depth: int = 0) -> Any:
    """Recursively convert to JSON types; NaN/inf -> None; unknown objects -> a short repr."""
    if depth > 8:
        return None
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Enum):
        return jsonable(value.value, depth + 1)
    if isinstance(value, np.generic):
        return jsonable(value.item(), depth + 1)
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":  # the usual case: plain lists when every entry is finite
            out = value.tolist()
            if _finite_lists(out, value.ndim) or np.isfinite(value).all():
                return out
        if value.dtype.kind in "fc":
            arr = np.where(np.isfinite(value), value, np.nan).astype(float)
            return (
                [jsonable(v, depth + 1) for v in arr]
                if arr.ndim > 1
                else [(float(v) if math.isfinite(v) else None) for v in arr.ravel()]
            )
        return [jsonable(v, depth + 1) for v in value.tolist()]
    if isinstance(value, dict):
        return {str(k): jsonable(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [jsonable(v, depth + 1) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: jsonable(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)
        }
    return str(value)[:200]


def _finite_lists(values: Any, ndim: int) -> bool:
    """True when ``ndarray.tolist()`` output of ``ndim`` ≤ 2 holds only finite floats: a
    finite sum proves it (cheaper than numpy calls on the small arrays of an answer); False
    may also mean the sum overflowed or ``ndim`` > 2, so the caller checks each entry."""
    if ndim == 0:
        return math.isfinite(values)
    if ndim == 1:
        return math.isfinite(sum(values))
    return ndim == 2 and math.isfinite(sum(map(sum, values)))


class NonFinite(ValueError):
    """A value bound for a numbers-only wire field is NaN or infinite."""

    def __init__(self, what: str) -> None:
        super().__init__(f"{what} is not finite")
        self.what = what


def numbers(arr: Any, what: str = "value") -> Any:
    """Array (any shape) -> nested lists of finite floats; :class:`NonFinite` on NaN/inf."""
    a = np.asarray(arr, dtype=float)
    if not np.isfinite(a).all():
        raise NonFinite(what)
    return a.tolist()


def reply_tensions(
    status: str, action: str, tensions: list[float] | None, torques: list[float] | None
) -> tuple[list[float] | None, list[float] | None, list[float] | None]:
    """(tensions, motor_torques, diagnostic_tensions) for the wire: the one reply rule
    (module doc). ``tensions`` / ``torques`` must be finite (:func:`safe_tensions` decided)."""
    if action == "none":
        return tensions, torques, None
    return None, None, tensions if status in _DIAGNOSTIC else None


def safe_tensions(values: list[float], m: int) -> tuple[list[float], bool]:
    """(values, True) when every entry is finite, else (m zeros, False): an answer with a
    non-finite vector is a ``solver_error`` (never NaN on the wire; the zeros never reach
    ``tensions`` or ``motor_torques``, :func:`reply_tensions`)."""
    # sum() first: one C loop on the stream's hot path; a finite sum proves every entry finite
    if len(values) == m and (math.isfinite(sum(values)) or all(map(math.isfinite, values))):
        return values, True
    return [0.0] * m, False


def finite_or(value: float, default: float = 0.0) -> float:
    return value if math.isfinite(value) else default


M = typing.TypeVar("M", bound="pydantic.BaseModel")


def with_own_model(body: M, robot: Any) -> M:
    """``body`` with its ``model`` (geometric model) filled with the robot's own when the
    caller left it out (``Robot.own_model``: II when the definition has pulleys), so that what
    runs and what is stored say the model that computed the answer."""
    if getattr(body, "model", None) is not None:
        return body
    return body.model_copy(update={"model": robot.own_model})
