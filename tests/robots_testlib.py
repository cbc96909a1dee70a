"""Robot definitions the tests share (importable from every test package: tests/conftest.py
puts this folder on sys.path)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def point_mass_definition(corners: Sequence[Sequence[float]], name: str = "skycam",
                          mass: float = 5.0) -> dict[str, Any]:
    """A Skycam-like 3-DoF point mass (cable-robot definition, format ``cdpr-robot`` v1) with
    one cable per exit point in ``corners`` (m, 3) [m], tensions in [1, 500] N, a ``mass`` [kg]
    platform, home pose [2, 1.5, 1] m."""
    return {
        "name": name, "dof": 3, "kind": "suspended",
        "cables": [{"exit_point": list(c)} for c in corners],
        "cable_material": {"young_modulus": 1e11, "cross_section": 1e-6},
        "tension_limits": {"min": 1.0, "max": 500.0},
        "drives": {"winch_radius": 0.05, "gear_ratio": 10},
        "platform": {"mass": mass, "box": [0.1, 0.1, 0.1]},
        "reference_poses": {"home": [2.0, 1.5, 1.0, 0, 0, 0]},
    }


#: the four top corners of a 4 m × 3 m × 3 m frame
FRAME_CORNERS = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3]]
