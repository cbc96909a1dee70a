"""Robot definitions the tests share (``from tests.robots_testlib import ...``)."""

from __future__ import annotations

import copy
import json
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from models.presets import preset_path


def point_mass_definition(
    corners: Sequence[Sequence[float]], name: str = "skycam", mass: float = 5.0
) -> dict[str, Any]:
    """A Skycam-like 3-DoF point mass (cable-robot definition, format ``cdpr-robot`` v1) with
    one cable per exit point in ``corners`` (m, 3) [m], tensions in [1, 500] N, a ``mass`` [kg]
    platform, home pose [2, 1.5, 1] m."""
    return {
        "name": name,
        "dof": 3,
        "kind": "suspended",
        "cables": [{"exit_point": list(c)} for c in corners],
        "cable_material": {"young_modulus": 1e11, "cross_section": 1e-6},
        "tension_limits": {"min": 1.0, "max": 500.0},
        "drives": {"winch_radius": 0.05, "gear_ratio": 10},
        "platform": {"mass": mass, "box": [0.1, 0.1, 0.1]},
        "reference_poses": {"home": [2.0, 1.5, 1.0, 0, 0, 0]},
    }


#: the four top corners of a 4 m × 3 m × 3 m frame
FRAME_CORNERS = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3]]


def planar_definition(**changes: Any) -> dict[str, Any]:
    """The ``planar4`` preset's definition (a fresh copy; exit and platform points listed
    separately, paired by platform_point_index) with top-level ``changes``."""
    d = json.loads(preset_path("planar4").read_text(encoding="utf-8"))
    d.update(copy.deepcopy(changes))
    return d


def planar5_definition() -> dict[str, Any]:
    """A planar 5-cable robot (redundancy 2): planar4 with per-cable anchor points plus a
    cable from the middle of the frame's top edge to the middle of the platform's top edge."""
    d = planar_definition(name="planar5")
    points = d.pop("platform_points")
    for c in d["cables"]:
        c["anchor_point"] = points[c.pop("platform_point_index")]
    d["cables"].append({"exit_point": [0.0, 0.75, 0.0], "anchor_point": [0.0, 0.05, 0.0]})
    return d


def planar_wrench_matrix(robot: Any, q: Sequence[float]) -> np.ndarray:
    """W (3, m) of a planar robot at q = (x, y, θ) from first principles, independent of
    models/: u_i = (a_i − p − R(θ) b_i)/l_i; rows u_x, u_y and the z-moment (R b_i × u_i)_z."""
    c, s = np.cos(q[2]), np.sin(q[2])
    B = np.asarray(robot.anchor_points)[:, :2]
    rb = np.stack([c * B[:, 0] - s * B[:, 1], s * B[:, 0] + c * B[:, 1]], axis=1)
    vec = np.asarray(robot.exit_points)[:, :2] - np.asarray(q[:2]) - rb
    u = vec / np.linalg.norm(vec, axis=1, keepdims=True)
    return np.vstack([u.T, rb[:, 0] * u[:, 1] - rb[:, 1] * u[:, 0]])


def sagging_definition(name: str, linear_mass: float | None = None) -> dict[str, Any]:
    """The preset ``name``'s definition with the catenary cable model and a linear mass
    [kg/m] (default ``models.presets.LINEAR_MASS``) on every cable."""
    from models.presets import sagging_definition as sagging

    return sagging(name, linear_mass)


#: the methods the compiled tension kernel serves
KERNEL_METHODS = ("barycenter", "sotda_corners", "intermediate")


def kernel_method_sweep(
    seed: int, n: int, nu: float
) -> Iterator[tuple[str, Any, int, str, str, Any]]:
    """Distributions of the redundancy-2 presets (ROWC, ROMP) over ``n`` random poses and
    wrenches each (``seed``), the kernel methods, models I and II, one context per robot:
    (robot name, robot, i, method, model, distribution) — feasible, infeasible, out of bounds
    and unstable answers among them."""
    from models.presets import preset  # noqa: PLC0415 - keeps this module light to import
    from solvers.tension import DistributionContext, distribute  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    for name in ("rowc", "romp"):
        robot = preset(name)
        ctx = DistributionContext(robot)
        for i in range(n):
            pose = robot.home_pose + np.r_[rng.normal(0, 0.3, 3), rng.normal(0, 0.2, 3)]
            wrench = rng.normal(0, 10 * (1 + i % 5) ** 2, 6)
            for method in KERNEL_METHODS:
                for model in ("I", "II"):
                    d = distribute(
                        robot,
                        pose,
                        method=method,
                        nu=nu,
                        model=model,
                        external_wrench=wrench,
                        context=ctx,
                    )
                    yield name, robot, i, method, model, d
