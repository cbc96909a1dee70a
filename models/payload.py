"""A payload carried by the platform: rigid-body addition of mass, CoM and inertia.

The robot's ``platform`` is the nominal (empty) moving body; a payload (mass m_l [kg], CoM s_l
in F_p (3,) [m], inertia I_l about its own CoM in F_p (3, 3) [kg·m²], default a point mass) is
rigidly attached. The body the cables carry is then

    m = m_p + m_l,   s = (m_p s_p + m_l s_l) / m,
    I = Σ_k I_k + m_k (|d_k|² 𝟙 − d_k d_kᵀ),   d_k = s_k − s   (parallel-axis theorem),

which :func:`with_payload` returns as a robot with that platform. An estimator measures the
*total* (m, s) (solvers.estimation); :func:`payload_from_total` turns such an estimate back into
the payload that, added to the nominal platform, gives it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.robot import Platform, Robot

Array = npt.NDArray[np.float64]
#: [kg] payloads beyond this are not physical for a cable robot (also the schema's bound)
MAX_PAYLOAD_MASS = 1e6
#: [kg·m²] bound on every inertia entry of a payload (the schema's ``MAX_INERTIA``)
MAX_PAYLOAD_INERTIA = 1e9


@dataclass(frozen=True, eq=False)
class Payload:
    """mass [kg] ≥ 0, com (3,) in F_p [m], inertia (3, 3) about its CoM in F_p [kg·m²]."""

    mass: float
    com: Array
    inertia: Array


def payload(
    mass: float, com: npt.ArrayLike = (0.0, 0.0, 0.0), inertia: npt.ArrayLike | None = None
) -> Payload:
    """A validated :class:`Payload` (InvalidInputError naming the field otherwise)."""
    if not np.isfinite(mass) or not 0.0 <= mass <= MAX_PAYLOAD_MASS:
        raise InvalidInputError(
            f"payload mass must be in [0, {MAX_PAYLOAD_MASS:g}] kg", field="mass"
        )
    c = np.asarray(com, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.max(np.abs(c)) > 1e3:
        raise InvalidInputError("com must be 3 finite values within ±1000 m", field="com")
    try:
        J = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
    except (TypeError, ValueError):  # ragged rows, non-numbers
        raise InvalidInputError(
            "inertia must be a 3×3 matrix of numbers", field="inertia"
        ) from None
    if (
        J.shape != (3, 3)
        or not np.all(np.isfinite(J))
        or float(np.abs(J).max()) > MAX_PAYLOAD_INERTIA
    ):
        raise InvalidInputError(
            f"inertia must be a finite 3×3 matrix, |J_ij| ≤ {MAX_PAYLOAD_INERTIA:g} kg·m²",
            field="inertia",
        )
    if not np.allclose(J, J.T, atol=1e-9 * max(1.0, float(np.abs(J).max()))) or np.linalg.eigvalsh(
        0.5 * (J + J.T)
    ).min() < -1e-9 * max(1.0, float(np.abs(J).max())):
        raise InvalidInputError("inertia must be symmetric positive semi-definite", field="inertia")
    return Payload(float(mass), c, 0.5 * (J + J.T))


def _shifted(inertia: Array, mass: float, d: Array) -> Array:
    """Inertia about a point offset by −d from the body's CoM (parallel-axis theorem)."""
    return inertia + mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def combined_platform(platform: Platform, load: Payload) -> Platform:
    """The rigid body platform + payload (module doc); the box is the platform's."""
    m = platform.mass + load.mass
    if m <= 0.0:
        raise InvalidInputError("platform and payload have no mass", field="mass")
    s = (platform.mass * np.asarray(platform.com) + load.mass * load.com) / m
    inertia = _shifted(
        np.asarray(platform.inertia, dtype=float), platform.mass, np.asarray(platform.com) - s
    ) + _shifted(load.inertia, load.mass, load.com - s)
    return Platform(mass=float(m), com=s, inertia=inertia, box=platform.box)


def with_payload(robot: Robot, load: Payload) -> Robot:
    """``robot`` carrying ``load`` (its platform replaced by the combined body)."""
    return robot.with_platform(combined_platform(robot.platform, load))


def payload_from_total(robot: Robot, total_mass: float, total_com: npt.ArrayLike) -> Payload:
    """The point-mass payload that makes the nominal platform weigh ``total_mass`` [kg] with its
    CoM at ``total_com`` (3,) in F_p [m] (an estimator's output)."""
    m_p = float(robot.platform.mass)
    m_l = float(total_mass) - m_p
    if not np.isfinite(m_l) or m_l < -1e-9 * max(1.0, m_p):
        raise InvalidInputError(
            f"an estimated total mass of {total_mass:g} kg is below the empty platform's "
            f"{m_p:g} kg: no payload gives it",
            field="estimate.mass",
        )
    m_l = max(0.0, m_l)
    s = np.asarray(total_com, dtype=float)
    s_l = (
        np.zeros(3)
        if m_l == 0.0
        else (float(total_mass) * s - m_p * np.asarray(robot.platform.com)) / m_l
    )
    return payload(m_l, s_l)


__all__ = [
    "MAX_PAYLOAD_MASS",
    "Payload",
    "combined_platform",
    "payload",
    "payload_from_total",
    "with_payload",
]
