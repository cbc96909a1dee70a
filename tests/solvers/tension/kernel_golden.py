"""Recorded outputs of the kernel methods (barycenter, sotda_corners, intermediate) through
``distribute``, ``distribute_batch`` and ``StreamSolver`` — the golden values of
test_kernel_golden.py, first recorded from the code before the hot path was reworked so
that any later change of it is checked against them; re-recorded once for the reply rule
(``solvers.tension.result.Distribution``): applicable answers clamped into [t_min, t_max]
(tensions moved by ≤ 2.3e-13 N, with their torques, residuals and margins, and the
rate-limited cases whose previous tensions they are), and the stream's non-applicable results
without command tensions (their candidate as ``diagnostic_tensions``).

Only the public API is used, so the same module records any revision:

    PYTHONPATH=<checkout> python tests/solvers/tension/kernel_golden.py > \
        tests/solvers/tension/data/kernel_golden.json

Floats are stored with ``repr`` (exact round trip); NaN as JSON NaN. The file also records the
platform it was made on (``platform``: CPU, BLAS/LAPACK build, numpy, numba target), because
the last bits of a float depend on it (see ``compare``).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np

from models.presets import preset
from solvers.tension import DistributionContext, distribute, distribute_batch, warmup
from solvers.tension.kernel.stream import StreamSolver
from solvers.tension.result import Distribution, Method, Polygon

METHODS = ("barycenter", "sotda_corners", "intermediate")
DIRECTION = (0.3, 1.0, 0.0, 0.0, 0.0, 0.2)


def plain(value: Any) -> Any:
    """JSON-ready copy of a result value (arrays as nested lists, Polygon as a dict)."""
    if isinstance(value, Polygon):
        return {
            k: plain(getattr(value, k))
            for k in (
                "vertices",
                "tensions",
                "active",
                "area",
                "barycenter",
                "barycenter_tensions",
                "particular",
                "null_basis",
                "kind",
            )
        }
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
        "tensions": plain(d.tensions),
        "motor_torques": plain(d.motor_torques),
        "status": str(d.status),
        "action": d.action,
        "residual": d.residual,
        "scaled_residual": d.scaled_residual,
        "margin_min": d.margin_min,
        "margin_max": d.margin_max,
        "wrench": plain(d.wrench),
        "method": str(d.method),
        "message": d.message,
        "details_keys": list(d.details),
        "details": plain(d.details),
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


# Tolerance of a recorded float, relative to the largest magnitude in its case (see ``compare``).
RTOL = 1e-12


def platform_facts() -> dict[str, str]:
    """What the last bits of a recorded float depend on: CPU, BLAS/LAPACK build, numpy, numba's
    compile target. Stored in the golden file; the exact mode compares it."""
    import numba

    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    return {
        "machine": platform.machine(),
        "cpu": numba.config.CPU_NAME or _host_cpu(),
        "blas": f"{blas.get('name', '?')} {blas.get('version', '?')}",
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }


def _host_cpu() -> str:
    from llvmlite import binding as llvm

    return str(llvm.get_host_cpu_name())


def _finite_magnitudes(a: Any) -> Iterator[float]:
    if isinstance(a, float) and math.isfinite(a):
        yield abs(a)
    elif isinstance(a, list | tuple):
        for v in a:
            yield from _finite_magnitudes(v)
    elif isinstance(a, dict):
        for v in a.values():
            yield from _finite_magnitudes(v)


def compare(got: Any, want: Any, path: str = "", scale: float | None = None) -> list[str]:
    """Differences between a result and its recording (empty when they agree).

    Everything but floats must be equal: structure, keys and their order, lengths, strings
    (status, action, method, messages), ints and None. A float must be within
    ``RTOL · scale`` of its recording, ``scale`` being the largest finite magnitude in the
    case (at least 1): every float here comes through numba-compiled code for the host CPU
    (which may contract a·b + c into one FMA instruction), LAPACK (the stability eigenvalue) or
    numpy's SIMD loops, whose rounding differs between CPUs and BLAS builds by a few ulps of
    the case's largest quantities — a residual of 1e-14 N next to tensions of 100 N is noise
    of that size, not a value. NaN matches NaN only; -0.0 matches 0.0.
    """
    if scale is None:
        scale = max(1.0, max(_finite_magnitudes(want), default=1.0))
    if isinstance(want, float) and isinstance(got, float | int) and not isinstance(got, bool):
        g = float(got)
        if math.isnan(want) or math.isnan(g):
            return [] if math.isnan(want) and math.isnan(g) else [f"{path}: {g!r} != {want!r}"]
        if g == want or abs(g - want) <= RTOL * scale:
            return []
        return [f"{path}: {g!r} != {want!r} (|diff| {abs(g - want):.3g} > {RTOL * scale:.3g})"]
    if isinstance(want, list | tuple) and isinstance(got, list | tuple):
        if len(got) != len(want):
            return [f"{path}: length {len(got)} != {len(want)}"]
        return [
            e
            for i, (g, w) in enumerate(zip(got, want))
            for e in compare(g, w, f"{path}[{i}]", scale)
        ]
    if isinstance(want, dict) and isinstance(got, dict):
        if list(got) != list(want):
            return [f"{path}: keys {list(got)} != {list(want)}"]
        return [e for k in want for e in compare(got[k], want[k], f"{path}.{k}", scale)]
    if type(got) is not type(want) or got != want:
        return [f"{path}: {got!r} != {want!r}"]
    return []


def _poses(robot_name: str, n: int, seed: int) -> np.ndarray:
    robot = preset(robot_name)
    rng = np.random.default_rng(seed)
    home = np.asarray(robot.home_pose, dtype=float)
    span = 0.08 * (robot.frame_box[1] - robot.frame_box[0])
    return home + np.concatenate(
        [rng.uniform(-1, 1, (n, 3)) * span, rng.uniform(-0.06, 0.06, (n, 3))], axis=1
    )


def distribute_cases() -> Iterator[tuple[str, Distribution]]:
    """(label, result) of single calls: every input form of the kernel path, one shared
    context per robot / model (so the previous tensions are carried as in a control loop)."""
    for name, model in (("rowc", "I"), ("romp", "I"), ("romp", "II")):
        robot = preset(name)
        ctx = DistributionContext(robot)
        X = _poses(name, 12, 5)
        for meth in METHODS:
            for i, x in enumerate(X):
                kw: dict[str, Any] = {
                    "method": meth,
                    "nu": 0.4,
                    "model": model,
                    "direction": DIRECTION,
                    "context": ctx,
                }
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
            yield (
                f"{name}/{model}/{meth}/empty",
                distribute(
                    robot,
                    X[0],
                    external_wrench=[0.0, 8000.0, 0.0, 0.0, 0.0, 0.0],
                    method=meth,
                    model=model,
                    context=ctx,
                ),
            )
            on_exit = np.concatenate([robot.exit_points[0] - robot.anchor_points[0], np.zeros(3)])
            yield (
                f"{name}/{model}/{meth}/singular",
                distribute(robot, on_exit, method=meth, model=model, context=ctx),
            )
    rowc = preset("rowc")  # rate-limited context (continuity in the kernel wrapper)
    limited = DistributionContext(rowc, max_step=2.0, max_deviation=30.0)
    for i, x in enumerate(_poses("rowc", 10, 9)):
        yield (
            f"rowc/limited/{i}",
            distribute(
                rowc, x, method="intermediate", nu=0.7, direction=DIRECTION, context=limited
            ),
        )
    fresh = _poses("rowc", 3, 11)  # no context given
    for i, x in enumerate(fresh):
        yield f"rowc/no-context/{i}", distribute(rowc, x, method="sotda_corners")


def batch_cases() -> Iterator[tuple[str, dict[str, Any]]]:
    rowc = preset("rowc")
    X = _poses("rowc", 60, 13)
    for meth in METHODS:
        for par in (False, True):
            b = distribute_batch(
                rowc,
                X,
                external_wrench=[0.0, 70.0, 0, 0, 0, 0],
                method=meth,
                nu=0.5,
                direction=DIRECTION,
                parallel=par,
            )
            yield (
                f"batch/{meth}/{par}",
                {
                    "tensions": plain(b.tensions),
                    "status": [str(s) for s in b.status],
                    "residual": plain(b.residual),
                    "margin": plain(b.margin),
                },
            )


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
                yield (
                    f"stream/{name}/{model}/{meth}/{i}",
                    (
                        None
                        if r is None
                        else [
                            r.tensions,
                            r.motor_torques,
                            r.status,
                            r.feasible,
                            r.action,
                            r.diagnostic_tensions,
                        ]
                    ),
                )


def record() -> dict[str, Any]:
    warmup()
    return {
        "platform": platform_facts(),
        "distribute": {k: snapshot(d) for k, d in distribute_cases()},
        "batch": dict(batch_cases()),
        "stream": dict(stream_cases()),
    }


if __name__ == "__main__":
    json.dump(record(), sys.stdout, indent=None, separators=(",", ":"))
