"""Small dense solves with low call overhead for the hot path (6×6 systems).

numpy.linalg.solve spends most of its time on argument handling for 6×6 systems; LAPACK's dgesv
through scipy is several times cheaper per call. Singular systems raise
numpy.linalg.LinAlgError like numpy.linalg.solve.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack

Array = npt.NDArray[np.float64]


def solve(A: Array, b: Array) -> Array:
    """x with A x = b for one square A (n, n) and b (n,) or (n, k)."""
    _, _, x, info = lapack.dgesv(A, b)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return np.asarray(x, dtype=np.float64)


__all__ = ["solve"]
