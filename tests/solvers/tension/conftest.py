from __future__ import annotations

import pytest

from models.presets import preset
from models.robot import Robot


@pytest.fixture(scope="session")
def rowc() -> Robot:
    return preset("rowc")


@pytest.fixture(scope="session")
def romp() -> Robot:
    return preset("romp")
