"""Input checks of the tension entry points (:func:`solvers.tension.distribute`,
:func:`solvers.tension.distribute_batch`, :func:`solvers.tension.problem.solve_problem`):
each rule once, raising :class:`models.errors.InvalidInputError` (or ``UnsupportedError`` for
an unknown method) naming the field.

    parse_method   a Method or its name
    check_nu       ν a number, in [0, 1) for the intermediate method
    vector         n finite numbers within ±MAX_MAGNITUDE
    tension_bounds (t_min, t_max) as (m,) arrays, finite, 0 < t_min ≤ t_max ≤ MAX_MAGNITUDE
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.errors import InvalidInputError, UnsupportedError
from models.robot import Robot
from solvers.tension.kernel.records import MAX_MAGNITUDE
from solvers.tension.result import Method

Array = npt.NDArray[np.float64]

#: methods that select by the platform stiffness along a probe direction
SO_METHODS = frozenset(
    {Method.SOTDA_GRID, Method.SOTDA_CORNERS, Method.SOTDA_EXACT, Method.INTERMEDIATE}
)


def check_nu(meth: Method, nu: Any) -> float:
    """ν as a float; for the intermediate method a real number in [0, 1) (else
    InvalidInputError on field "nu"): the one ν rule of every entry point."""
    if isinstance(nu, bool) or not isinstance(nu, (int, float, np.integer, np.floating)):
        raise InvalidInputError(f"ν must be a number, got {type(nu).__name__}", field="nu")
    value = float(nu)
    if meth is Method.INTERMEDIATE and not 0.0 <= value < 1.0:
        raise InvalidInputError("ν must be in [0, 1)", field="nu")
    return value


def parse_method(method: Method | str) -> Method:
    """The :class:`Method` of ``method`` (a Method or its name), else UnsupportedError
    naming the known ones."""
    try:
        return Method(method)
    except ValueError:
        names = ", ".join(m.value for m in Method)
        raise UnsupportedError(
            f"unknown method '{method}', expected one of: {names}", field="method"
        ) from None


def robot_bounds(robot: Robot, t_min: Any, t_max: Any) -> tuple[Array, Array]:
    """:func:`tension_bounds` with the robot's bounds where ``t_min`` / ``t_max`` is None."""
    return tension_bounds(
        robot.t_min if t_min is None else t_min, robot.t_max if t_max is None else t_max, robot.m
    )


def tension_bounds(t_min: Any, t_max: Any, m: int) -> tuple[Array, Array]:
    """(t_min, t_max) as (m,) arrays [N] from scalars or (m,).

    InvalidInputError unless every bound is finite and 0 < t_min ≤ t_max ≤ MAX_MAGNITUDE: a
    cable's lower bound must be positive to keep it taut (design §3, the bounds of the robot
    definition and of the wire). The error's field names the bound that breaks the rule,
    ``t_min`` / ``t_max`` for a scalar and ``t_min[i]`` for entry i of a per-cable bound.
    """
    lo = _bound_array(t_min, m, "t_min")
    hi = _bound_array(t_max, m, "t_max")
    for arr, raw, name in ((lo, t_min, "t_min"), (hi, t_max, "t_max")):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise InvalidInputError(
                "tension bounds must be finite", field=_bound_field(name, raw, int(bad[0]))
            )
    for bad, name, raw, message in (
        (
            np.flatnonzero(lo <= 0.0),
            "t_min",
            t_min,
            "t_min must be > 0 (a cable's lower bound keeps it taut)",
        ),
        (np.flatnonzero(lo > hi), "t_min", t_min, "need t_min ≤ t_max"),
        (
            np.flatnonzero(hi > MAX_MAGNITUDE),
            "t_max",
            t_max,
            f"bounds beyond {MAX_MAGNITUDE:g} N are not physical",
        ),
    ):
        if bad.size:
            raise InvalidInputError(message, field=_bound_field(name, raw, int(bad[0])))
    return lo.astype(float), hi.astype(float)


def _bound_array(value: Any, m: int, name: str) -> Array:
    """A bound (scalar or (m,)) broadcast to (m,), or InvalidInputError on ``name``."""
    try:
        return np.broadcast_to(np.asarray(value, float), (m,))
    except (TypeError, ValueError):
        raise InvalidInputError(f"tension bounds must be scalars or ({m},)", field=name) from None


def _bound_field(name: str, raw: Any, index: int) -> str:
    """``name`` for a scalar bound, ``name[index]`` for an entry of a per-cable one."""
    return name if np.ndim(raw) == 0 else f"{name}[{index}]"


def vector(value: Any, n: int, name: str) -> Array:
    """value as n finite numbers within ±MAX_MAGNITUDE (n,), else InvalidInputError on
    ``name``."""
    return argcheck.vector(value, n, name, limit=MAX_MAGNITUDE)


__all__ = [
    "MAX_MAGNITUDE",
    "SO_METHODS",
    "check_nu",
    "parse_method",
    "robot_bounds",
    "tension_bounds",
    "vector",
]
