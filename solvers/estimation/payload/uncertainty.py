"""Uncertainty of a payload estimate: observability, noise scale and the delta method.

cov θ = σ² H⁺ (H⁺ on the observable eigen-directions of H); the covariance of [m, s] follows by
the delta method through s = h / m. A CoM component that the null space of H touches is
UNOBSERVABLE: kept at the prior, variance inf, covariances 0 (:func:`mask_unobservable`, the one
place that rule lives). A vanishing mass is guarded in one place (:func:`guarded_mass`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, overload

import numpy as np
import numpy.typing as npt

from solvers.estimation.payload.model import (
    ComStatus,
    Observability,
    PayloadEstimate,
    PayloadStatus,
)

Array = npt.NDArray[np.float64]

OBS_TOL = 1e-10  # relative eigenvalue threshold of H for the observable subspace
#: an information scale or largest eigenvalue below this counts as none (no division by ~0)
INFORMATION_FLOOR = 1e-300
COMPONENT_TOL = 1e-6  # a component is unobservable if the null space has more than this on it
#: |m| below this [kg] is taken as this in 1 / m (so s = h / m stays finite).
MASS_GUARD = 1e-12

ALL_OBSERVABLE = np.ones(3, dtype=bool)
ALL_OBSERVABLE.flags.writeable = False
_STATUS_ALL: ComStatus = (Observability.OBSERVABLE,) * 3
_NO_STATUS: ComStatus = (Observability.UNOBSERVABLE,) * 3


@overload
def guarded_mass(mass: float) -> float: ...
@overload
def guarded_mass(mass: Array) -> Array: ...
def guarded_mass(mass: float | Array) -> float | Array:
    """m [kg] as a divisor (scalar or elementwise): |m| ≤ MASS_GUARD is taken as MASS_GUARD,
    so that s = h / m stays finite for a vanishing mass."""
    if isinstance(mass, np.ndarray):
        return np.where(np.abs(mass) > MASS_GUARD, mass, MASS_GUARD)
    return mass if abs(mass) > MASS_GUARD else MASS_GUARD


def inverse_mass(mass: float) -> float:
    """1 / m [1/kg] with the mass guarded (:func:`guarded_mass`)."""
    return 1.0 / guarded_mass(mass)


def information_scale(h00: float) -> float:
    """The scale c = H[0, 0] that makes H / c commensurate with 1 (1 without information)."""
    return h00 if h00 > INFORMATION_FLOOR else 1.0


def observable_directions(eigenvalues: list[float]) -> list[bool]:
    """Which eigen-directions of H / c (eigenvalues ascending) carry information: those above
    OBS_TOL times the largest."""
    threshold = OBS_TOL * max(eigenvalues[-1], INFORMATION_FLOOR)
    return [v > threshold for v in eigenvalues]


def observable_components(V: Array, keep: Sequence[bool]) -> list[bool]:
    """Per CoM component (3,): observable when the null space V[:, ~keep] of H (V (4, 4)
    eigenvectors, keep (4,) the observable eigen-directions) has less than COMPONENT_TOL on it
    and on the mass."""
    null = [j for j, k in enumerate(keep) if not k]
    if not null:
        return [True, True, True]
    tol2 = COMPONENT_TOL * COMPONENT_TOL
    unobs = [sum(row[j] * row[j] for j in null) for row in V.tolist()]
    return [unobs[0] < tol2 and v < tol2 for v in unobs[1:]]


def observability_status(full: bool) -> PayloadStatus:
    """OK when everything is observable (``full``), else PARTIALLY_OBSERVABLE."""
    return PayloadStatus.OK if full else PayloadStatus.PARTIALLY_OBSERVABLE


def mask_unobservable(cov: Array, observable: Sequence[bool]) -> ComStatus:
    """Give the unobservable CoM components infinite variance (and no covariance) in ``cov``
    (4, 4) of [m, s], in place; returns the per-component observability."""
    if all(observable):
        return _STATUS_ALL
    for k in range(3):
        if not observable[k]:
            cov[1 + k, :] = 0.0
            cov[:, 1 + k] = 0.0
            cov[1 + k, 1 + k] = np.inf
    x, y, z = (Observability.OBSERVABLE if o else Observability.UNOBSERVABLE for o in observable)
    return x, y, z


def noise_variance(rss: float, dof: float, known: bool) -> float:
    """σ² scaling cov θ = σ² H⁺: 1 when σ_t is known, else rss / dof (0 without redundancy)."""
    if known:
        return 1.0
    return float(rss / dof) if dof > 0 else 0.0


class Solved(NamedTuple):
    """One solved information set (before the noise scale and the delta method)."""

    theta: Array  # (4,) [m, h]
    cov_theta: Array  # (4, 4) H⁺ (σ = 1); unobservable components are masked afterwards
    observable: Array  # (3,) bool
    status: PayloadStatus
    rank: int  # rank of H (observable directions of θ)


def estimate_from_covariance(
    mass: float,
    com: Array,
    cov: Array,
    observable: Array,
    status: PayloadStatus,
    *,
    residual: float,
    sigma2: float,
    samples: float,
    residual_rms: float,
) -> PayloadEstimate:
    """A PayloadEstimate from cov (4, 4) of [m, s] (σ² included; masked here, in place)."""
    com_status = mask_unobservable(cov, observable.tolist())
    std = np.sqrt(np.maximum(cov.diagonal(), 0.0))
    return PayloadEstimate(
        mass=mass,
        com=com,
        std_mass=float(std[0]),
        std_com=std[1:],
        covariance=cov,
        observable=observable,
        com_status=com_status,
        status=status,
        residual=residual,
        sigma=math.sqrt(sigma2),
        samples=samples,
        residual_rms=residual_rms,
    )


def finish(
    solved: Solved,
    sigma2: float,
    residual: float,
    samples: float,
    residual_rms: float = float("nan"),
) -> PayloadEstimate:
    """The estimate of a solved information set: [m, s] = φ(θ) and its covariance
    σ² (dφ/dθ) H⁺ (dφ/dθ)ᵀ (delta method)."""
    m, hx, hy, hz = solved.theta.tolist()
    mi = inverse_mass(m)
    sx, sy, sz = hx * mi, hy * mi, hz * mi
    J = np.array(
        (
            (1.0, 0.0, 0.0, 0.0),
            (-sx * mi, mi, 0.0, 0.0),
            (-sy * mi, 0.0, mi, 0.0),
            (-sz * mi, 0.0, 0.0, mi),
        )
    )
    cov = (sigma2 * J) @ solved.cov_theta @ J.T
    return estimate_from_covariance(
        m,
        np.array((sx, sy, sz)),
        cov,
        solved.observable,
        solved.status,
        residual=residual,
        sigma2=sigma2,
        samples=samples,
        residual_rms=residual_rms,
    )


def no_data_estimate() -> PayloadEstimate:
    """The estimate before any information (status NO_DATA: NaN values, infinite std)."""
    return PayloadEstimate(
        mass=float("nan"),
        com=np.full(3, np.nan),
        std_mass=float("inf"),
        std_com=np.full(3, np.inf),
        covariance=np.full((4, 4), np.inf),
        observable=np.zeros(3, dtype=bool),
        com_status=_NO_STATUS,
        status=PayloadStatus.NO_DATA,
        residual=float("nan"),
        sigma=float("nan"),
        samples=0.0,
        residual_rms=float("nan"),
    )
