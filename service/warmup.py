"""Solver warm-up before ``/ready``: shared by the HTTP app and the stream plane."""

from __future__ import annotations

import logging
import time

from service.state import AppState
from service.stream.endpoint import warm_up as warm_up_stream
from solvers.interference import warmup as warm_up_clearances
from solvers.tension import warmup as warm_up_kernels

log = logging.getLogger("cdpr.app")


def warm_up_solvers(state: AppState) -> None:
    """Compile / load the solver kernels and solve once per preset, before /ready."""
    timings = warm_up_kernels()
    t0 = time.perf_counter()
    warm_up_clearances()
    timings = {**timings, "clearance": time.perf_counter() - t0}
    for rec in state.registry.list()[:2]:
        warm_up_stream(rec.robot, "intermediate", 0.5)
    log.info("solvers warm", extra={"warmup_s": timings})


__all__ = ["warm_up_solvers"]
