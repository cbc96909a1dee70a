"""A robot whose cables sag is served only where sag is modelled; elsewhere the capability table
refuses it (never an answer computed with straight cables)."""

from __future__ import annotations

import pytest

from models.presets import preset, sagging_preset
from solvers.capabilities import CAPABILITIES, SAG_SERVED, refusal


@pytest.mark.parametrize("key", sorted(CAPABILITIES))
def test_sagging_robots_are_served_only_where_sag_is_modelled(key: str) -> None:
    straight, sagging = preset("romp"), sagging_preset("romp")
    assert sagging.sags
    assert not straight.sags
    if key in SAG_SERVED:
        assert refusal(key, sagging) == refusal(key, straight)
    else:
        reason = refusal(key, sagging)
        assert reason is not None
        assert reason.startswith("cable_model catenary")
