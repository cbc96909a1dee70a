"""Built-in robot definitions: ROMP and ROWC (SPEC §4)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from models.definition import load_definition
from models.robot import Robot

PRESET_DIR = Path(__file__).parent
PRESET_NAMES = ("romp", "rowc")


@cache
def preset(name: str) -> Robot:
    """A built-in robot by name ('romp' or 'rowc'); cached, immutable."""
    if name not in PRESET_NAMES:
        raise KeyError(f"unknown preset '{name}', expected one of {PRESET_NAMES}")
    return load_definition(PRESET_DIR / f"{name}.json")


def preset_path(name: str) -> Path:
    return PRESET_DIR / f"{name}.json"
