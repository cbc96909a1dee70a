"""Built-in robot definitions: ROMP and ROWC (design §4), and two illustrative 3-DoF robots:
``camera4`` (a 4-cable point-mass camera robot over a stadium) and ``planar4`` (a horizontal
planar 4-cable robot, x, y, θ). Each file states its provenance."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from models.definition import load_definition
from models.robot import Robot

PRESET_DIR = Path(__file__).parent
PRESET_NAMES = ("romp", "rowc", "camera4", "planar4")


@cache
def preset(name: str) -> Robot:
    """A built-in robot by name (one of PRESET_NAMES); cached, immutable."""
    if name not in PRESET_NAMES:
        raise KeyError(f"unknown preset '{name}', expected one of {PRESET_NAMES}")
    return load_definition(PRESET_DIR / f"{name}.json")


def preset_path(name: str) -> Path:
    return PRESET_DIR / f"{name}.json"
