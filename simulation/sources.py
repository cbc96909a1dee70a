"""Tension sources: where the control loop gets its tensions / feedforward from.

A :class:`TensionSource` answers one :class:`TensionQuery` per control cycle with a
:class:`TensionReply` (tensions, motor torques, feasibility, the action the thesis prescribes
when infeasible: an emergency stop, §4.3.3 / §5.4). Two interchangeable implementations:

* :class:`InProcessSource` calls ``solvers.tension.distribute`` directly;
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

from models.dynamics import dynamic_wrench
from models.kinematics import GeometricModel, wrench_matrix
from models.robot import Robot
from solvers.tension import DEFAULT_DIRECTION, DistributionContext, distribute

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
    direction: tuple[float, ...] = DEFAULT_DIRECTION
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
    target = dynamic_wrench(
        robot,
        query.pose,
        query.twist,
        query.acceleration,
        query.external_wrench,
        mass=query.mass,
        com=query.com,
    )
    if query.controller_force is not None:
        target = target + np.asarray(query.controller_force, dtype=float)
    return -np.asarray(target, dtype=float)


class InProcessSource:
    """Tension distribution by a direct solver call (no network).

    model: geometric model used for W ("II" for ROMP as in the thesis, §4.2.1).
    max_step: rate limit [N per call] on the null-space (internal-tension) motion of polygon
        methods (``DistributionContext.max_step``; None: none). The closed loop TC2 through the
        SO/IS(ν → 1) selection is a high-gain path for the internal tensions; 0.5 N per 2 ms
        cycle keeps it well damped (the wrench is still balanced exactly every cycle).
    """

    def __init__(
        self, robot: Robot, *, model: GeometricModel = "I", max_step: float | None = None
    ) -> None:
        self.robot = robot
        self.model: GeometricModel = model
        self._context = DistributionContext(robot, max_step=max_step)

    def close(self) -> None:
        return None

    def request(self, query: TensionQuery) -> TensionReply:
        start = time.perf_counter()
        w = wrench_to_balance(self.robot, query)
        d = distribute(
            self.robot,
            query.pose,
            wrench=w,
            method=query.method,
            nu=query.nu,
            direction=query.direction,
            model=self.model,
            context=self._context,
        )
        return TensionReply(
            np.asarray(d.tensions, dtype=float),
            np.asarray(d.motor_torques, dtype=float),
            d.status.value,
            d.feasible,
            d.action,
            time.perf_counter() - start,
        )

    def feedforward_batch(
        self,
        poses: Array,
        twists: Array | None,
        accels: Array | None,
        mass: float | None = None,
        com: Array | None = None,
    ) -> Array:
        """Pseudo-inverse feedforward tensions (N, m) for a whole reference (Eq. 4.1, 4.7):
        t = W⁺ (𝕀 v̇ + C v − w_g), vectorised (the PC2/PC3/PCE fast path)."""
        W = wrench_matrix(self.robot, poses, self.model)
        target = dynamic_wrench(self.robot, poses, twists, accels, mass=mass, com=com)
        return np.einsum("nij,nj->ni", np.linalg.pinv(W), target)


def static_tensions(
    robot: Robot, pose: npt.ArrayLike, wrench: Array, model: GeometricModel = "I"
) -> Array:
    """Tensions (m,) holding ``wrench`` (W t = −w) at rest: the barycenter for redundancy 2
    (when feasible), else the median closed form (Eq. 4.10), both by
    ``solvers.tension.distribute`` — used to start the simulator at equilibrium."""
    if robot.redundancy == 2:
        d = distribute(robot, pose, wrench=wrench, method="barycenter", model=model)
        if d.feasible:
            return np.asarray(d.tensions, dtype=float)
    d = distribute(robot, pose, wrench=wrench, method="closed_form", model=model)
    return np.asarray(d.tensions, dtype=float)


__all__ = [
    "InProcessSource",
    "TensionQuery",
    "TensionReply",
    "TensionSource",
    "static_tensions",
    "wrench_to_balance",
]
