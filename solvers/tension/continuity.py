"""Per-robot solver state and continuity along a path (design §6.1: no corner-to-corner jumps).

:class:`DistributionContext` is built once per robot (and per stream or controller): it holds
the robot's arrays for the fast model-I geometry, the QP's sizes and settings (solved afresh
per call: an answer never depends on earlier calls) and the previous tensions. It is mutable
and not thread-safe: one context per control loop.

Rate-limited selection (polygon methods): the previous tensions t_prev are first projected on
the new solution set (t_p + N λ_prev with λ_prev the projection onto the new polygon, the
smallest possible change), then moved towards the criterion's point λ* by at most
``max_step`` newtons (2-norm of the tension change, per call). ``max_deviation`` bounds how far
the result may lag behind the criterion: if ‖t − t*‖₂ would exceed it, the step is lengthened
just enough. The segment between two points of a convex polygon stays in it, so the result is
feasible whenever the polygon is non-empty.
At redundancy ≠ 2 the projection is onto the polytope (:meth:`Polytope.project`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.fastpath import kernel
from models.kinematics import GeometricModel, wrench_matrix
from models.robot import GRAVITY, Robot
from models.rotation import rotation_tuple
from solvers.tension.linalg import solve
from solvers.tension.polygon import choose_free_pair, project_onto_polygon
from solvers.tension.polytope import Polytope
from solvers.tension.qp import TensionQP
from solvers.tension.result import Polygon
from solvers.tension.stiffness_affine import platform_blocks
from solvers.tension.verdict import has_fixed_cable

Array = npt.NDArray[np.float64]


class DistributionContext:
    """State kept between calls for one robot: previous tensions, QP, fast-geometry arrays.

    Args:
        robot: the robot this context serves (``distribute`` checks it is the same object).
        max_step: rate limit [N per call] on ‖Δt‖₂ for polygon methods (None: no limit).
        max_deviation: bound [N] on ‖t − t*‖₂ from the criterion's choice t* (None: unbounded).
        so_form: SOTDA form used by the intermediate solution: "corners" | "exact" | "grid".
        grid_resolution: R for the grid form (thesis: 100).
        use_kernel: compiled kernel for barycenter / sotda_corners / intermediate (corners)
            at redundancy 2 (default); False selects the Python reference path.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        max_step: float | None = None,
        max_deviation: float | None = None,
        so_form: str = "corners",
        grid_resolution: int = 100,
        use_kernel: bool = True,
    ) -> None:
        if max_step is not None and not max_step > 0:
            raise InvalidInputError("must be > 0", field="max_step")
        if max_deviation is not None and not max_deviation >= 0:
            raise InvalidInputError("must be >= 0", field="max_deviation")
        if so_form not in ("corners", "exact", "grid"):
            raise InvalidInputError("expected 'corners', 'exact' or 'grid'", field="so_form")
        self.robot = robot
        self.max_step = max_step
        self.max_deviation = max_deviation
        self.so_form = so_form
        self.grid_resolution = int(grid_resolution)
        self.previous: Array | None = None
        self._qp: object | None = None
        # fast model-I geometry arrays
        self._A = np.array(robot.exit_points, dtype=float)
        self._Bp = np.array(robot.anchor_points, dtype=float)
        self._ES = np.array(robot.stiffness_coefficients, dtype=float)
        self._dead = np.array(robot.dead_lengths, dtype=float)
        self._mg = robot.platform.mass * GRAVITY
        self._com = [float(c) for c in robot.platform.com]
        self.platform_blocks = platform_blocks(self._Bp)
        self._free: tuple[tuple[int, int], npt.NDArray[np.int64]] | None = None
        self.t_min = np.array(robot.t_min, dtype=float)
        self.t_max = np.array(robot.t_max, dtype=float)
        self._bounds_cache: tuple[Array, Array, float, bool] | None = None
        #: the compiled kernel's per-robot data (solvers.tension.kernel.data.KernelData; built
        #: on first use by kernel.data.kernel_data)
        self.kernel_data: Any = None
        #: serve barycenter / sotda_corners / intermediate (corner form) through the compiled
        #: kernel (solvers.tension.kernel); False: the Python reference path
        self.use_kernel = use_kernel
        self.com_offset = bool(np.any(np.asarray(robot.platform.com) != 0.0))

    def bounds_summary(self) -> tuple[float, bool]:
        """(max t_max [N], some cable has t_max − t_min within the verdict band) of the
        context's bounds, computed once per (t_min, t_max) pair of arrays."""
        key = (self.t_min, self.t_max)
        cached = self._bounds_cache
        if cached is None or cached[0] is not key[0] or cached[1] is not key[1]:
            cached = (key[0], key[1], float(np.max(key[1])), has_fixed_cable(*key))
            self._bounds_cache = cached
        return cached[2], cached[3]

    def reset(self) -> None:
        """Forget the previous tensions (e.g. after an emergency stop)."""
        self.previous = None

    def qp(self, m: int, n: int) -> object:
        qp = self._qp
        if not isinstance(qp, TensionQP) or qp.m != m or qp.n != n:
            qp = TensionQP(m, n)
            self._qp = qp
        return qp

    # --- per-pose geometry for the hot path ------------------------------------------------
    def rotation(self, pose: Array) -> list[list[float]]:
        """R (3 rows of 3 floats) at pose (6,) (``models.rotation.rotation_tuple``)."""
        r = rotation_tuple(float(pose[3]), float(pose[4]), float(pose[5]))
        return [list(r[0:3]), list(r[3:6]), list(r[6:9])]

    def wrench_and_lengths(self, pose: Array, model: GeometricModel) -> tuple[Array, Array]:
        """(W (6, m), lengths (m,)) via ``models.fastpath`` (built once per robot and model)."""
        return kernel(self.robot, "II" if model == "II" else "I").single(pose)

    def anchors(self, pose: Array) -> tuple[Array, Array]:
        """(R (3, 3), b = R b_i (m, 3)) at one pose."""
        R = np.array(self.rotation(pose))
        return R, self._Bp @ R.T

    def free_pair(self) -> tuple[tuple[int, int], npt.NDArray[np.int64]] | None:
        """Cables used as polygon coordinates (chosen once at the home pose; redundancy 2)."""
        if self._free is None and self.robot.redundancy == 2:
            self._free = choose_free_pair(wrench_matrix(self.robot, self.robot.home_pose))
        return self._free

    def gravity(self, pose: Array) -> Array:
        """w_g (6,) = [0, 0, −m g, (R s_p) × (0, 0, −m g)] (Eq. 2.19–2.20)."""
        R = self.rotation(pose)
        s = self._com
        r0 = R[0][0] * s[0] + R[0][1] * s[1] + R[0][2] * s[2]
        r1 = R[1][0] * s[0] + R[1][1] * s[1] + R[1][2] * s[2]
        f = -self._mg
        return np.array([0.0, 0.0, f, r1 * f, -r0 * f, 0.0])

    def cable_stiffness(self, lengths: Array) -> Array:
        """k_i = E S / (l_i + dead length) (m,) [N/m]."""
        return self._ES / (lengths + self._dead)


def rate_limited(
    poly: Polygon | Polytope,
    lam_target: Array,
    previous: Array | None,
    max_step: float | None,
    max_deviation: float | None,
) -> tuple[Array, dict[str, float]]:
    """λ moved from the projection of ``previous`` towards ``lam_target`` (see module doc)."""
    if previous is None or (max_step is None and max_deviation is None):
        return lam_target, {}
    N = poly.null_basis
    G = N.T @ N
    lam_prev = solve(G, N.T @ (previous - poly.particular))
    lam_prev = np.asarray(lam_prev, dtype=np.float64)
    lam0 = (
        poly.project(lam_prev)
        if isinstance(poly, Polytope)
        else project_onto_polygon(poly, lam_prev)
    )
    delta = lam_target - lam0
    dist = float(np.sqrt(delta @ G @ delta))  # ‖N Δλ‖₂ [N]
    frac = 1.0
    if max_step is not None and dist > max_step:
        frac = max_step / dist
    if max_deviation is not None and dist * (1.0 - frac) > max_deviation:
        frac = 1.0 - max_deviation / dist
    lam = lam0 + frac * delta
    jump_in = float(np.linalg.norm(poly.particular + N @ lam0 - previous))
    return lam, {
        "projection_jump": jump_in,
        "step": frac * dist,
        "deviation": (1.0 - frac) * dist,
        "fraction": frac,
    }


def apply_continuity(
    poly: Polygon | Polytope, lam: Array, ctx: DistributionContext, details: dict[str, Any]
) -> tuple[Array, bool]:
    """Rate-limit λ with the context's bounds; record target and step in ``details``.

    Returns (λ to use, whether the limit changed anything worth reporting).
    """
    lam_target = lam
    lam, cont = rate_limited(poly, lam, ctx.previous, ctx.max_step, ctx.max_deviation)
    if cont:
        details["continuity"] = cont
        details["target_lambda"] = lam_target
        details["target_tensions"] = poly.tensions_at(lam_target)
    return lam, bool(cont)


__all__ = ["DistributionContext", "apply_continuity", "rate_limited"]
