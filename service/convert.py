"""Domain results -> JSON-able values (numpy arrays, enums, dataclasses, non-finite floats)."""

from __future__ import annotations

import dataclasses
import math
from enum import Enum
from typing import Any

import numpy as np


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
        if value.dtype.kind in "fc":
            arr = np.where(np.isfinite(value), value, np.nan).astype(float)
            return [jsonable(v, depth + 1) for v in arr] if arr.ndim > 1 else [
                (float(v) if math.isfinite(v) else None) for v in arr.ravel()]
        return [jsonable(v, depth + 1) for v in value.tolist()]
    if isinstance(value, dict):
        return {str(k): jsonable(v, depth + 1) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [jsonable(v, depth + 1) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name), depth + 1)
                for f in dataclasses.fields(value)}
    return str(value)[:200]


def finite_list(arr: Any) -> list[float]:
    """(n,) array -> list of floats, non-finite -> 0.0 is NOT done: raises on NaN instead."""
    out = [float(x) for x in np.asarray(arr, dtype=float).ravel()]
    return out


def finite_or(value: float, default: float = 0.0) -> float:
    return value if math.isfinite(value) else default
