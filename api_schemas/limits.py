"""Physical bounds: THE one place for the magnitudes the product accepts, in SI units.

The wire schemas (``api_schemas/*``), the stream's fast path (service/stream/endpoint.py, which
checks a plain message without pydantic) and the robot definition loader (models/definition.py)
import these constants instead of repeating literals. A value outside them is refused with 422
naming the field before any solver sees it (a 1e308 tension would otherwise overflow inside the
linear algebra). This module imports nothing of the project (and the package's ``__init__``
nothing at all), so the domain may read it without depending on the wire types.

The bounds are generous (orders of magnitude beyond any cable robot) and finite: they exist to
keep products and squares of inputs far from float overflow (1e7² · 64 cables ≪ 1e308).
"""

from __future__ import annotations

import math

MAX_POSITION = 1e4  # |x|, |y|, |z| of a pose, cable lengths, coordinates [m]
MAX_ANGLE = 2 * math.pi  # |φx|, |φy|, |φz| of a pose (XYZ Euler) [rad]
MAX_WRENCH = 1e7  # |f| [N], |m| [N·m] of a wrench or controller force
MAX_TWIST = 1e3  # |ṗ| [m/s], |ω| [rad/s]
MAX_ACCELERATION = 1e5  # |p̈| [m/s²], |ω̇| [rad/s²]
MAX_TENSION = 1e7  # |t| of a cable tension, also a tension bound [N]
MAX_TORQUE = 1e6  # |τ| of a motor torque [N·m]
MAX_CABLE_RATE = 1e3  # |l̇| of a cable rate [m/s]
MAX_CABLES = 64  # cables per robot (per-cable lists)
MAX_STIFFNESS = 1e12  # |K_ij| of a stiffness matrix, k_i of a cable [N/m, N, N·m/rad]
MAX_MATRIX_ROWS = 6  # rows of a raw wrench matrix W (d ≤ 6)
MAX_MASS = 1e6  # a payload or platform mass [kg]
MAX_INERTIA = 1e9  # |J_ij| of an inertia matrix [kg·m²]
#: any other number a robot definition stores (moduli, stiffnesses, friction, …): finite and
#: below this, so a stored definition never holds a magnitude near float overflow
MAX_NUMBER = 1e15
MAX_BARRIER_WEIGHT = 1e3  # barrier weight of a cable (analytic centre, smooth slack) [-]
MIN_BARRIER_WEIGHT = 1e-3  # (a weight ratio within 1e6 keeps the centre ≥ 1e-6 of a range
# from its bounds, far above the float resolution)
MAX_STIFFNESS_GAIN = 1e3  # γ of the stiffness-weighted analytic centre [-]
MAX_PENALTY = 1e16  # ρ of smooth_slack (dimensionless: ρ ‖W t + w‖² / max(1, t_max)²) [-]

__all__ = [
    "MAX_ACCELERATION",
    "MAX_ANGLE",
    "MAX_BARRIER_WEIGHT",
    "MAX_CABLES",
    "MAX_CABLE_RATE",
    "MAX_INERTIA",
    "MAX_MASS",
    "MAX_MATRIX_ROWS",
    "MAX_NUMBER",
    "MAX_PENALTY",
    "MAX_POSITION",
    "MAX_STIFFNESS",
    "MAX_STIFFNESS_GAIN",
    "MAX_TENSION",
    "MAX_TORQUE",
    "MAX_TWIST",
    "MAX_WRENCH",
    "MIN_BARRIER_WEIGHT",
]
