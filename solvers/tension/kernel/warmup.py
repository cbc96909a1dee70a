"""Compile (or load from the on-disk cache) every kernel signature: :func:`warmup`."""

from __future__ import annotations

import time

import numpy as np

from solvers.tension.continuity import DistributionContext
from solvers.tension.kernel import compiled
from solvers.tension.kernel.plan import kernel_plan
from solvers.tension.kernel.polygon import polygon_fast
from solvers.tension.result import Method
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION

_WARM: dict[str, float] = {}


def warmup(parallel: bool = False) -> dict[str, float]:
    """Compile (or load from the on-disk cache) the kernels; returns seconds per step.

    Idempotent and cheap after the first call; the service calls it at start-up so the first
    control cycle does not pay the compile time (≈ 10–40 s uncached by machine, < 1 s cached)."""
    if _WARM and (not parallel or "batch_parallel" in _WARM):
        return dict(_WARM)
    from models.presets import preset  # noqa: PLC0415 (start-up: preset files only here)

    steps = (("cycle_point", "rowc", "I"), ("cycle_pulleys", "romp", "II"))
    contexts: dict[str, DistributionContext] = {}
    for step, name, model in steps:
        t0 = time.perf_counter()
        robot = preset(name)
        ctx = DistributionContext(robot)
        contexts[name] = ctx
        X = robot.home_pose.astype(float)
        for meth in (Method.BARYCENTER, Method.INTERMEDIATE):
            plan = kernel_plan(robot, meth, ctx, model)
            assert plan is not None
            polygon_fast(robot, ctx, plan, X, ctx.t_min, ctx.t_max, 0.5, DEFAULT_DIRECTION, True)
        _WARM[step] = time.perf_counter() - t0
    ctx = contexts["rowc"]
    kd = ctx.kernel_data
    X = ctx.robot.home_pose.astype(float)
    P = np.tile(X, (2, 1))
    w = np.tile(ctx.gravity(X), (2, 1))
    bounds, fixed = kd.bounds(ctx.t_min, ctx.t_max)
    for step, par in (("batch_serial", False), ("batch_parallel", True)):
        if par and not parallel:
            continue
        t0 = time.perf_counter()
        kd.run_batch(P, w, bounds, kd.default_probe, compiled.MODE_IS, 0.5, fixed, True, par)
        _WARM[step] = time.perf_counter() - t0
    return dict(_WARM)


__all__ = ["warmup"]
