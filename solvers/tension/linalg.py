"""Guarded linear algebra for the tension solvers: every call checks its input is finite.

numpy's SVD never returns on inf / NaN input (LAPACK loops), and singular or non-finite
systems otherwise surface as ``LinAlgError`` / ``ValueError`` far from their cause. Every
linear-algebra call of :mod:`solvers.tension` (svd, pinv, lstsq, solve, eig, eigvalsh, and the
data handed to proxsuite and cvxpy) goes through :func:`require_finite` or one of the wrappers
here, which raise :class:`NonFiniteError` (a ``LinAlgError``) *before* the call; the public
entry points turn it into a status with ``action == "emergency_stop"``.

:func:`solve` is also the low-overhead 6×6 solve of the hot path: numpy.linalg.solve spends most
of its time on argument handling for 6×6 systems, LAPACK's dgesv through scipy is several times
cheaper per call. Singular systems raise numpy.linalg.LinAlgError like numpy.linalg.solve.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.linalg import lapack

Array = npt.NDArray[np.float64]


#: relative singular-value threshold of the numerical rank of W [-] (times the largest)
RANK_TOL = 1e-10


def numerical_rank(s: npt.ArrayLike) -> Any:
    """The rank rule: the number of singular values s (..., k) (descending) above
    RANK_TOL times the largest (0 when the largest is 0); an int for one
    vector, an (...,) int array for a stack."""
    sv = np.asarray(s, dtype=float)
    if sv.shape[-1] == 0:
        return 0 if sv.ndim == 1 else np.zeros(sv.shape[:-1], dtype=np.int64)
    top = sv[..., :1]
    with np.errstate(invalid="ignore"):
        counts = np.sum((sv > RANK_TOL * top) & (top > 0.0), axis=-1)
    return int(counts) if sv.ndim == 1 else counts.astype(np.int64)


class NonFiniteError(np.linalg.LinAlgError):
    """A linear-algebra call was about to receive inf or NaN."""


def is_finite(*arrays: npt.ArrayLike) -> bool:
    """All entries of all arrays finite (one C loop per array)."""
    for a in arrays:
        arr = a if isinstance(a, np.ndarray) else np.asarray(a)
        # elementwise: a sum would be one loop cheaper, but inf − inf in it raises numpy's
        # "invalid value" RuntimeWarning (an anchor on its exit point gives ±inf in W)
        if not bool(np.isfinite(arr).all()):
            return False
    return True


def require_finite(*arrays: npt.ArrayLike, what: str = "linear-algebra input") -> None:
    """Raise :class:`NonFiniteError` unless every entry is finite."""
    if not is_finite(*arrays):
        raise NonFiniteError(f"{what} is not finite (inf or NaN)")


def solve(A: Array, b: Array) -> Array:
    """x with A x = b for one square A (n, n) and b (n,) or (n, k)."""
    require_finite(A, b)
    _, _, x, info = lapack.dgesv(A, b)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return np.asarray(x, dtype=np.float64)


def solve_many(A: npt.NDArray[Any], b: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """numpy.linalg.solve over a stack A (..., n, n), b (..., n, k) (real or complex)."""
    require_finite(A, b)
    return np.asarray(np.linalg.solve(A, b))


def svd(A: Array, full_matrices: bool = True) -> tuple[Array, Array, Array]:
    """numpy.linalg.svd (also stacked (..., n, m)) after the finiteness check."""
    require_finite(A)
    U, s, Vt = np.linalg.svd(A, full_matrices=full_matrices)
    return U, s, Vt


def singular_values(A: Array) -> Array:
    """Singular values (descending) of A (n, m) (or a stack) after the finiteness check."""
    require_finite(A)
    return np.asarray(np.linalg.svd(A, compute_uv=False), dtype=np.float64)


def pinv(A: Array) -> Array:
    """numpy.linalg.pinv (also stacked) after the finiteness check."""
    require_finite(A)
    return np.asarray(np.linalg.pinv(A), dtype=np.float64)


def lstsq(A: Array, b: Array) -> Array:
    """Least-squares x of A x ≈ b (rcond None) after the finiteness check."""
    require_finite(A, b)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    return np.asarray(x, dtype=np.float64)


def eig(A: Array) -> tuple[npt.NDArray[np.complex128], npt.NDArray[np.complex128]]:
    """numpy.linalg.eig after the finiteness check."""
    require_finite(A)
    mu, V = np.linalg.eig(A)
    return np.asarray(mu, dtype=np.complex128), np.asarray(V, dtype=np.complex128)


def eigvalsh(A: Array) -> Array:
    """numpy.linalg.eigvalsh (also stacked) after the finiteness check."""
    require_finite(A)
    return np.asarray(np.linalg.eigvalsh(A), dtype=np.float64)


def cond(A: Array) -> float:
    """2-norm condition number (inf for a non-finite or singular A)."""
    if not is_finite(A):
        return math.inf
    return float(np.linalg.cond(A))


__all__ = [
    "RANK_TOL",
    "NonFiniteError",
    "cond",
    "eig",
    "eigvalsh",
    "is_finite",
    "lstsq",
    "numerical_rank",
    "pinv",
    "require_finite",
    "singular_values",
    "solve",
    "solve_many",
    "svd",
]
