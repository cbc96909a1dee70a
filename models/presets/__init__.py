"""Built-in robot definitions: ROMP and ROWC (design §4), and two illustrative 3-DoF robots:
``camera4`` (a 4-cable point-mass camera robot over a stadium) and ``planar4`` (a horizontal
planar 4-cable robot, x, y, θ). Each file states its provenance."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from models.definition import load_definition, robot_from_dict
from models.robot import Robot

PRESET_DIR = Path(__file__).parent
PRESET_NAMES = ("romp", "rowc", "camera4", "planar4")


@cache
def preset(name: str) -> Robot:
    """A built-in robot by name (one of PRESET_NAMES); cached, immutable."""
    if name not in PRESET_NAMES:
        raise KeyError(f"unknown preset '{name}', expected one of {PRESET_NAMES}")
    return load_definition(PRESET_DIR / f"{name}.json")


#: illustrative linear masses [kg/m] of the presets' cables for the catenary model: a solid
#: section of their material, ρ S (ROMP: steel 7850 kg/m³ × 7.1675e-6 m²; camera4: aramid
#: 1440 kg/m³ × 5e-5 m²); the presets themselves keep straight cables
LINEAR_MASS = {"romp": 7850.0 * 7.1675e-6, "camera4": 1440.0 * 5e-5}


def sagging_definition(name: str, linear_mass: float | None = None) -> dict[str, Any]:
    """The preset ``name``'s definition (a fresh mapping) with the catenary cable model and a
    linear mass [kg/m] on every cable (default :data:`LINEAR_MASS`; required for the
    others)."""
    if name not in PRESET_NAMES:
        raise KeyError(f"unknown preset '{name}', expected one of {PRESET_NAMES}")
    d: dict[str, Any] = json.loads(preset_path(name).read_text(encoding="utf-8"))
    mu = LINEAR_MASS.get(name) if linear_mass is None else linear_mass
    if mu is None:
        raise KeyError(f"no illustrative linear mass for '{name}': give one")
    d["cable_model"] = "catenary"
    d["cable_material"]["linear_mass"] = float(mu)
    return d


@cache
def sagging_preset(name: str) -> Robot:
    """The preset ``name`` with catenary cables of its :data:`LINEAR_MASS` (cached)."""
    return robot_from_dict(sagging_definition(name))


def preset_path(name: str) -> Path:
    return PRESET_DIR / f"{name}.json"
