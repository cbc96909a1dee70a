"""Shared test configuration: headless plotting, seeded hypothesis profile."""

from __future__ import annotations

import os

import matplotlib
from hypothesis import HealthCheck, settings

os.environ.setdefault("MPLBACKEND", "Agg")
# in-process apps are created by the dozen here: do not freeze each one's objects out of the GC
os.environ.setdefault("CDPR_GC_FREEZE", "false")
matplotlib.use("Agg")

settings.register_profile(
    "ci",
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile("ci")
