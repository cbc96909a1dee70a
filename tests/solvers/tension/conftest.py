from __future__ import annotations

import sys
from pathlib import Path

import pytest

from models.presets import preset
from models.robot import Robot

sys.path.insert(0, str(Path(__file__).parent))  # tension_helpers


@pytest.fixture(scope="session")
def rowc() -> Robot:
    return preset("rowc")


@pytest.fixture(scope="session")
def romp() -> Robot:
    return preset("romp")


