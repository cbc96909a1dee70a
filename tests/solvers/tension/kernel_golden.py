"""Recorded outputs of the kernel methods (barycenter, sotda_corners, intermediate) through
``distribute``, ``distribute_batch`` and ``StreamSolver`` — the golden values of
test_kernel_golden.py, first recorded from the code before the hot-path rework so
that rework is checked bit for bit. Re-recorded once for the reply rule
(``solvers.tension.result.Distribution``): applicable answers clamped into [t_min, t_max]
(tensions moved by ≤ 2.3e-13 N, with their torques, residuals and margins, and the
rate-limited cases whose previous tensions they are), the stream's non-applicable results
without command tensions (their candidate as ``diagnostic_tensions``), and the diagnostic
``stability_eigenvalue`` (LAPACK ``eigvalsh``: its last digits depend on the machine's
LAPACK build).

Only the public API is used, so the same module records any revision:

    PYTHONPATH=<checkout> python tests/solvers/tension/kernel_golden.py > \
        tests/solvers/tension/data/kernel_golden.json

Floats are stored with ``repr`` (exact round trip); NaN as JSON NaN.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np

from models.presets import preset
from solvers.tension import DistributionContext, distribute, distribute_batch, warmup
from solvers.tension.result import Distribution, Method, Polygon
from solvers.tension.stream_solver import StreamSolver

METHODS = ("barycenter", "sotda_corners", "intermediate")
DIRECTION = (0.3, 1.0, 0.0, 0.0, 0.0, 0.2)


def plain(value: Any) -> Any:
    """JSON-ready copy of a result value (arrays as nested lists, Polygon as a dict)."""
    if isinstance(value, Polygon):
        return {k: plain(getattr(value, k)) for k in (
            "vertices", "tensions", "active", "area", "barycenter", "barycenter_tensions",
            "particular", "null_basis", "kind")}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, str):  # Status / Method are str enums
        return str(value)
    return value


def snapshot(d: Distribution) -> dict[str, Any]:
    """Every field of a Distribution, details included (in their insertion order)."""
    return {
        "tensions": plain(d.tensions), "motor_torques": plain(d.motor_torques),
        "status": str(d.status), "action": d.action, "residual": d.residual,
        "scaled_residual": d.scaled_residual, "margin_min": d.margin_min,
        "margin_max": d.margin_max, "wrench": plain(d.wrench), "method": str(d.method),
        "message": d.message, "details_keys": list(d.details), "details": plain(d.details),
    }


def exact(a: Any) -> Any:
    """a with every float as its hex form (so -0.0 ≠ 0.0 and NaN == NaN), for comparisons."""
    if isinstance(a, float):
        return "nan" if math.isnan(a) else a.hex()
    if isinstance(a, list | tuple):
        return [exact(v) for v in a]
    if isinstance(a, dict):
        return {k: exact(v) for k, v in a.items()}
    return a


def _poses(robot_name: str, n: int, seed: int) -> np.ndarray:
    robot = preset(robot_name)
    rng = np.random.default_rng(seed)
    home = np.asarray(robot.home_pose, dtype=float)
    span = 0.08 * (robot.frame_box[1] - robot.frame_box[0])
    return home + np.concatenate([rng.uniform(-1, 1, (n, 3)) * span,
                                  rng.uniform(-0.06, 0.06, (n, 3))], axis=1)


def distribute_cases() -> Iterator[tuple[str, Distribution]]:
    """(label, result) of single calls: every input form of the kernel path, one shared
    context per robot / model (so the previous tensions are carried as in a control loop)."""
    for name, model in (("rowc", "I"), ("romp", "I"), ("romp", "II")):
        robot = preset(name)
        ctx = DistributionContext(robot)
        X = _poses(name, 12, 5)
        for meth in METHODS:
            for i, x in enumerate(X):
                kw: dict[str, Any] = {"method": meth, "nu": 0.4, "model": model,
                                      "direction": DIRECTION, "context": ctx}
                if i % 4 == 1:
                    kw["external_wrench"] = [1.0, 30.0, -2.0, 0.1, 0.0, -0.2]
                if i % 3 == 2:
                    kw["controller_force"] = np.array([0.5, -1.0, 3.0, 0.0, 0.05, 0.0])
                if i % 5 == 3:
                    kw["wrench"] = [0.0, 10.0, -200.0, 0.5, -0.5, 0.0]
                if i % 6 == 4:
                    kw["t_min"], kw["t_max"] = 5.0, np.linspace(400.0, 900.0, robot.m)
                pose = x.tolist() if i % 2 else x
                yield f"{name}/{model}/{meth}/{i}", distribute(robot, pose, **kw)
        # an infeasible wrench (empty polygon) and a pose on an exit point (singular)
        for meth in METHODS:
            yield f"{name}/{model}/{meth}/empty", distribute(
                robot, X[0], external_wrench=[0.0, 8000.0, 0.0, 0.0, 0.0, 0.0], method=meth,
                model=model, context=ctx)
            on_exit = np.concatenate([robot.exit_points[0] - robot.anchor_points[0],
                                      np.zeros(3)])
            yield f"{name}/{model}/{meth}/singular", distribute(
                robot, on_exit, method=meth, model=model, context=ctx)
    rowc = preset("rowc")  # rate-limited context (continuity in the kernel wrapper)
    limited = DistributionContext(rowc, max_step=2.0, max_deviation=30.0)
    for i, x in enumerate(_poses("rowc", 10, 9)):
        yield f"rowc/limited/{i}", distribute(rowc, x, method="intermediate", nu=0.7,
                                              direction=DIRECTION, context=limited)
    fresh = _poses("rowc", 3, 11)  # no context given
    for i, x in enumerate(fresh):
        yield f"rowc/no-context/{i}", distribute(rowc, x, method="sotda_corners")


def batch_cases() -> Iterator[tuple[str, dict[str, Any]]]:
    rowc = preset("rowc")
    X = _poses("rowc", 60, 13)
    for meth in METHODS:
        for par in (False, True):
            b = distribute_batch(rowc, X, external_wrench=[0.0, 70.0, 0, 0, 0, 0], method=meth,
                                 nu=0.5, direction=DIRECTION, parallel=par)
            yield f"batch/{meth}/{par}", {
                "tensions": plain(b.tensions), "status": [str(s) for s in b.status],
                "residual": plain(b.residual), "margin": plain(b.margin)}


def stream_cases() -> Iterator[tuple[str, list[Any]]]:
    for name, model in (("rowc", "I"), ("romp", "II")):
        robot = preset(name)
        ctx = DistributionContext(robot)
        lean = StreamSolver(robot, ctx)
        for meth in METHODS:
            for i, x in enumerate(_poses(name, 10, 17)):
                ext = [0.0, 20.0, 0.0, 0.0, 0.0, 0.0] if i % 2 else None
                fc = [1.0, 0.0, -2.0, 0.0, 0.0, 0.0] if i % 3 == 0 else None
                r = lean.solve(x.tolist(), ext, fc, Method(meth), 0.4, DIRECTION, model)
                yield f"stream/{name}/{model}/{meth}/{i}", (
                    None if r is None else [r[0], r[1], r[2], r[3], r[4], r[5]])


def record() -> dict[str, Any]:
    warmup()
    return {"distribute": {k: snapshot(d) for k, d in distribute_cases()},
            "batch": dict(batch_cases()), "stream": dict(stream_cases())}


if __name__ == "__main__":
    json.dump(record(), sys.stdout, indent=None, separators=(",", ":"))
