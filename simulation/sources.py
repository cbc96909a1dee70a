"""Tension sources: where the control loop gets its tensions / feedforward from.

A :class:`TensionSource` answers one :class:`TensionQuery` per control cycle with a
:class:`TensionReply` (tensions, motor torques, feasibility, the action the thesis prescribes
when infeasible: an emergency stop, §4.3.3 / §5.4). Two interchangeable implementations:

* :class:`InProcessSource` calls ``solvers.tension.distribute`` directly (falling back to the
  feasible polygon of ``solvers.tension.polygon`` and an internal SOTDA-corner selection when
  the dispatcher is not available);
* :class:`simulation.loop.StreamSource` sends the same query over ``cdpr_client``'s Stream
  (websocket, in-process transport or a real socket).

The wrench the cables must produce is W t = 𝕀_p v̇ + C v − w_g(m) − w_e + f_c
(``models.dynamics.dynamic_wrench`` plus the controller force f_c of TC2, Fig. 4.7); the sources
pass it as the wrench to balance w = −(that), so W t = −w.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from models.drives import tension_to_torque
from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel, wrench_matrix
from models.robot import Robot

Array = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TensionQuery:
    """One cycle's request (units SI; vectors (6,) in F_b).

    pose X_d, twist v_d, acceleration v̇_d of the reference; controller_force f_c the wrench the
    controller asks the cables to add (TC2); external_wrench w_e known to the controller;
    mass/com the load the feedforward assumes (None: the robot's platform); method, nu,
    direction as in ``solvers.tension.distribute``.
    """

    pose: Array
    twist: Array | None = None
    acceleration: Array | None = None
    controller_force: Array | None = None
    external_wrench: Array | None = None
    mass: float | None = None
    com: Array | None = None
    method: str = "pseudo_inverse"
    nu: float = 0.0
    direction: tuple[float, ...] = (0.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    wrench: Array | None = None  # the wrench to balance w (W t = −w), if already known


@dataclass(frozen=True, eq=False)
class TensionReply:
    """tensions (m,) [N], motor_torques (m,) [N·m] (t r_w / R), status, feasible, action
    ("none" | "emergency_stop"), compute_time [s] (server side when remote)."""

    tensions: Array
    motor_torques: Array
    status: str
    feasible: bool
    action: str
    compute_time: float = 0.0
    details: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class TensionSource(Protocol):
    """Anything that answers a :class:`TensionQuery` (in-process solver or remote stream)."""

    def request(self, query: TensionQuery) -> TensionReply: ...

    def close(self) -> None: ...


def wrench_to_balance(robot: Robot, query: TensionQuery) -> Array:
    """w (6,) with W t = −w: −(𝕀 v̇ + C v − w_g − w_e + f_c) for the query's load
    (``query.wrench`` when given)."""
    if query.wrench is not None:
        return np.asarray(query.wrench, dtype=float)
    target = dynamic_wrench(robot, query.pose, query.twist, query.acceleration,
                            query.external_wrench, mass=query.mass, com=query.com)
    if query.controller_force is not None:
        target = target + np.asarray(query.controller_force, dtype=float)
    return -np.asarray(target, dtype=float)


def _dispatcher() -> Any:
    try:
        from solvers.tension import distribute  # type: ignore[attr-defined]
    except ImportError:  # the solver helper has not landed yet
        return None
    return distribute


class InProcessSource:
    """Tension distribution by a direct solver call (no network).

    model: geometric model used for W ("II" for ROMP as in the thesis, §4.2.1).
    max_step: rate limit [N per call] on the null-space (internal-tension) motion of polygon
        methods (``DistributionContext.max_step``; None: none). The closed loop TC2 through the
        SO/IS(ν → 1) selection is a high-gain path for the internal tensions; 0.5 N per 2 ms
        cycle keeps it well damped (the wrench is still balanced exactly every cycle).
    """

    def __init__(self, robot: Robot, *, model: GeometricModel = "I",
                 max_step: float | None = None) -> None:
        self.robot = robot
        self.model: GeometricModel = model
        self._distribute = _dispatcher()
        self._context: Any = None
        if self._distribute is not None:
            from solvers.tension import DistributionContext

            self._context = DistributionContext(robot, max_step=max_step)

    def close(self) -> None:
        return None

    def request(self, query: TensionQuery) -> TensionReply:
        start = time.perf_counter()
        w = wrench_to_balance(self.robot, query)
        if self._distribute is not None:
            d = self._distribute(self.robot, query.pose, wrench=w, method=query.method,
                                 nu=query.nu, direction=query.direction, model=self.model,
                                 context=self._context)
            reply = TensionReply(np.asarray(d.tensions, dtype=float),
                                 np.asarray(d.motor_torques, dtype=float),
                                 str(getattr(d.status, "value", d.status)), bool(d.feasible),
                                 str(d.action), time.perf_counter() - start)
            return reply
        t, status, feasible = fallback_distribution(self.robot, query.pose, w, query.method,
                                                    query.nu, query.direction, self.model)
        return TensionReply(t, tension_to_torque(self.robot, t), status, feasible,
                            "none" if feasible else "emergency_stop",
                            time.perf_counter() - start)

    def feedforward_batch(self, poses: Array, twists: Array | None, accels: Array | None,
                          mass: float | None = None, com: Array | None = None) -> Array:
        """Pseudo-inverse feedforward tensions (N, m) for a whole reference (Eq. 4.1, 4.7):
        t = W⁺ (𝕀 v̇ + C v − w_g), vectorised (the PC2/PC3/PCE fast path)."""
        W = wrench_matrix(self.robot, poses, self.model)
        target = dynamic_wrench(self.robot, poses, twists, accels, mass=mass, com=com)
        return np.einsum("nij,nj->ni", np.linalg.pinv(W), target)


# ------------------------------------------------------------------ fallback distribution
def fallback_distribution(robot: Robot, pose: npt.ArrayLike, wrench: Array, method: str,
                          nu: float = 0.0, direction: tuple[float, ...] = (0, 1, 0, 0, 0, 0),
                          model: GeometricModel = "I") -> tuple[Array, str, bool]:
    """Minimal distribution used until ``solvers.tension.distribute`` exists.

    pseudo_inverse: −W⁺ w; barycenter: area centroid of the feasible polygon; sotda_corners:
    best polygon corner for |dᵀ K⁻¹ δw| (δw = direction); intermediate: BM + ν (SO − BM).
    Returns (tensions, status, feasible).
    """
    W = wrench_matrix(robot, pose, model)
    if method == "pseudo_inverse":
        t = -np.linalg.pinv(W) @ wrench
        ok = bool(np.all(t >= robot.t_min - 1e-9) and np.all(t <= robot.t_max + 1e-9))
        return t, "feasible" if ok else "out_of_bounds", ok
    from solvers.tension.polygon import feasible_polygon

    poly = feasible_polygon(W, wrench, robot.t_min, robot.t_max)
    if poly.is_empty:
        return -np.linalg.pinv(W) @ wrench, "infeasible", False
    bm = np.asarray(poly.barycenter_tensions, dtype=float)
    if method == "barycenter":
        return bm, "feasible", True
    so = _best_corner(robot, pose, poly.tensions, np.asarray(direction, float), model)
    if method == "sotda_corners":
        return so, "feasible", True
    if method == "intermediate":
        return bm + nu * (so - bm), "feasible", True
    raise ValueError(f"fallback distribution does not know method '{method}'")


def _best_corner(robot: Robot, pose: npt.ArrayLike, corners: Array, probe: Array,
                 model: GeometricModel) -> Array:
    from models.stiffness import stiffness_matrix

    d = probe / np.linalg.norm(probe)
    best, best_val = corners[0], np.inf
    for t in corners:
        K = stiffness_matrix(robot, pose, t, model).K
        val = abs(float(d @ np.linalg.solve(K, probe)))
        if val < best_val:
            best, best_val = t, val
    return np.asarray(best, dtype=float)


def static_tensions(robot: Robot, pose: npt.ArrayLike, wrench: Array,
                    model: GeometricModel = "I") -> Array:
    """Tensions (m,) holding ``wrench`` (W t = −w) at rest: barycenter for redundancy 2, else
    a median-style closed form (Eq. 4.10) — used to start the simulator at equilibrium."""
    w = np.asarray(wrench, dtype=float)
    if robot.redundancy == 2:
        t, _, ok = fallback_distribution(robot, pose, w, "barycenter", model=model)
        if ok:
            return t
    W = wrench_matrix(robot, pose, model)
    tm = 0.5 * (robot.t_min + robot.t_max)
    return tm - np.linalg.pinv(W) @ (w + W @ tm)


__all__ = [
    "InProcessSource",
    "TensionQuery",
    "TensionReply",
    "TensionSource",
    "fallback_distribution",
    "static_tensions",
    "wrench_to_balance",
]
