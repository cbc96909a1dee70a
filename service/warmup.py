"""Solver warm-up before ``/ready``: shared by the HTTP app and the stream plane."""

from __future__ import annotations

import logging
import time

import models.catenary
import solvers.interference
import solvers.tension
import solvers.workspace
from service.state import AppState
from service.stream.endpoint import warmup_stream

log = logging.getLogger("cdpr.app")


def warmup(state: AppState) -> None:
    """Compile or load every compiled kernel (tension, clearance, workspace map, catenary) and
    solve once per preset on the stream's path, before /ready."""
    timings = solvers.tension.warmup()
    for name, load in (
        ("clearance", solvers.interference.warmup),
        ("workspace", solvers.workspace.warmup),
        ("catenary", models.catenary.warmup),
    ):
        t0 = time.perf_counter()
        load()
        timings[name] = time.perf_counter() - t0
    for rec in state.registry.list()[:2]:
        warmup_stream(rec.robot, "intermediate", 0.5)
    log.info("solvers warm", extra={"warmup_s": timings})


__all__ = ["warmup"]
