"""Argument checks of the domain API: each shape and value rule stated once.

Every public function of ``models/`` and ``solvers/`` that takes arrays from a caller checks them
here and raises :class:`models.errors.InvalidInputError` naming the offending argument (``field``),
which the service answers as 422 with that field. The messages are the same everywhere:

    vector([1, 2], 3, "pose")          # InvalidInputError: pose: expected shape (3,), got (2,)
    rows(np.zeros((4, 6)), 6, "pose")  # (4, 6) float array; a NaN in row 2 names "pose[2]"
    geometric_model("III")             # InvalidInputError: model: unknown geometric model 'III'
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError

Array = npt.NDArray[np.float64]
GeometricModel = Literal["I", "II"]
GEOMETRIC_MODELS: tuple[GeometricModel, ...] = ("I", "II")

NOT_FINITE = "must be finite (no NaN or inf)"


def geometric_model(value: object, field: str = "model") -> GeometricModel:
    """``value`` if it is a geometric model ('I': exit points fixed, 'II': pulleys), else
    :class:`InvalidInputError` on ``field``."""
    if value not in GEOMETRIC_MODELS:
        raise InvalidInputError(
            f"unknown geometric model '{value}', expected 'I' or 'II'", field=field
        )
    return value


def _floats(value: npt.ArrayLike, field: str) -> Array:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"not a numeric array: {exc}", field=field) from None


def vector(value: npt.ArrayLike, size: int, field: str, *, limit: float | None = None) -> Array:
    """A finite float vector (size,); with ``limit``, every |entry| ≤ limit.

    A float64 array of the right shape is returned as is (no copy: the hot paths pass them)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        arr = value
    else:
        arr = _floats(value, field)
        if arr.shape != (size,):
            raise InvalidInputError(f"expected shape ({size},), got {arr.shape}", field=field)
    values = arr.tolist()
    if not all(map(math.isfinite, values)):
        raise InvalidInputError(NOT_FINITE, field=field)
    if limit is not None and max(map(abs, values), default=0.0) > limit:
        raise InvalidInputError(f"values beyond ±{limit:g} are not physical", field=field)
    return arr


def rows(value: npt.ArrayLike, width: int, field: str) -> Array:
    """A finite float array (width,) or (N, width); a non-finite row k of a batch is reported
    on ``field[k]``."""
    arr = _floats(value, field)
    if arr.shape[-1:] != (width,) or arr.ndim > 2:
        raise InvalidInputError(
            f"expected shape ({width},) or (N, {width}), got {arr.shape}", field=field
        )
    finite = np.all(np.isfinite(arr), axis=-1)
    if not np.all(finite):
        where = f"{field}[{int(np.argmax(~finite))}]" if arr.ndim == 2 else field
        raise InvalidInputError(NOT_FINITE, field=where)
    return arr


def positive(value: npt.ArrayLike, field: str, size: int | None = None) -> Array:
    """A finite float array with every entry > 0 (of shape (size,) when given)."""
    arr = _floats(value, field)
    if size is not None and arr.shape != (size,):
        raise InvalidInputError(f"expected shape ({size},), got {arr.shape}", field=field)
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(NOT_FINITE, field=field)
    if np.any(arr <= 0):
        raise InvalidInputError("must be > 0", field=field)
    return arr


__all__ = [
    "GEOMETRIC_MODELS",
    "NOT_FINITE",
    "GeometricModel",
    "geometric_model",
    "positive",
    "rows",
    "vector",
]
