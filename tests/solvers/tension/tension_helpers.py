"""Helpers for the tension tests (imported by the test modules)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from models.presets import preset
from models.robot import PER_CABLE_FIELDS, Robot


def random_robot(seed: int, m: int = 8) -> Robot:
    """A fully constrained random robot built from ROWC with perturbed attachment points."""
    base = preset("rowc")
    rng = np.random.default_rng(seed)
    A = base.exit_points + rng.normal(0.0, 0.15, (8, 3))
    B = base.anchor_points + rng.normal(0.0, 0.04, (8, 3))
    r = replace(base, exit_points=A, anchor_points=B, name=f"random-{seed}")
    while r.m > m:
        r = r.without_cable(r.m - 1)
    return r


def extended_robot(base: Robot, m: int, seed: int, name: str) -> Robot:
    """A user robot with m cables: the base's cables plus perturbed copies (exit points
    ±0.2 m, anchors ±0.03 m, normal)."""
    rng = np.random.default_rng(seed)
    idx = [i % base.m for i in range(m)]
    changes: dict[str, Any] = {
        f: np.asarray(getattr(base, f))[idx].copy() for f in PER_CABLE_FIELDS
    }
    changes["exit_points"] = changes["exit_points"] + rng.normal(0.0, 0.2, (m, 3))
    changes["anchor_points"] = changes["anchor_points"] + rng.normal(0.0, 0.03, (m, 3))
    return replace(base, name=name, **changes)


def redundancy_robots() -> dict[str, Robot]:
    """User robots for the polytope methods, each feasible at its home pose:
    rigid platforms with 7, 9, 10 cables (redundancy 1, 3, 4; ROWC-based) and 3-DoF point
    masses with 4 and 6 cables (redundancy 1, 3)."""
    from models.definition import robot_from_dict
    from tests.robots_testlib import FRAME_CORNERS, point_mass_definition

    rowc = preset("rowc")
    return {
        "rigid7": extended_robot(rowc, 7, 1, "rigid7"),
        "rigid9": extended_robot(rowc, 9, 0, "rigid9"),
        "rigid10": extended_robot(rowc, 10, 0, "rigid10"),
        "mass4": robot_from_dict(point_mass_definition(FRAME_CORNERS, name="mass4")),
        "mass6": robot_from_dict(
            point_mass_definition([*FRAME_CORNERS, [2, 1.5, 3.5], [2, 0, 3.2]], name="mass6")
        ),
    }
