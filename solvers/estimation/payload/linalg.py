"""Small dense linear algebra for the per-cycle paths (LAPACK directly: ~1 µs per call)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack

Array = npt.NDArray[np.float64]


def spd_solve(A: Array, B: Array) -> Array:
    """A⁻¹ B for a small symmetric positive definite A (n, n) and B (n, k) (LAPACK dposv: ~1 µs,
    a quarter of numpy.linalg.solve's call overhead); general solve if A is not positive
    definite."""
    _, x, info = lapack.dposv(A, B)
    if info != 0:
        return np.asarray(np.linalg.solve(A, B), dtype=float)
    return np.asarray(x, dtype=float)


def eigh(A: Array) -> tuple[Array, Array]:
    """Eigenvalues (n,) ascending and eigenvectors (n, n) (columns) of a small symmetric matrix
    (LAPACK dsyevd)."""
    w, v, info = lapack.dsyevd(A)
    if info != 0:
        w, v = np.linalg.eigh(A)
    return np.asarray(w, dtype=float), np.asarray(v, dtype=float)
