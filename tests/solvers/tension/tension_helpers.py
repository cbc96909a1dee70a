"""Helpers for the tension tests (imported by the test modules)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from models.presets import preset
from models.robot import Robot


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
