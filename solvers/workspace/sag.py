"""Wrench-feasible workspace with sagging cables (the catenary cable model).

A pose is feasible with sag when the sagging statics (:func:`solvers.tension.sag.
distribute_sag`) finds anchor tensions τ with W(τ) τ + w = 0 and both ends of every cable
within [t_min, t_max]: its fixed point settles on an applicable answer. Unlike the straight
model's maps (:func:`solvers.workspace.compute_map`, vectorised over poses), this costs one
fixed point — some m distributions — per pose, so it is meant for slices and point lists of a
few hundred poses; the margins come from the method's answer (barycenter by default: the
centre of the feasible set, so a positive margin means the set has an interior).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.tension.result import Method, Status
from solvers.tension.sag import distribute_sag
from solvers.workspace.grid import WorkspaceSpec

Array = npt.NDArray[np.float64]

#: poses per call (one fixed point each)
MAX_SAG_POSES = 10_000


@dataclass(frozen=True, eq=False)
class SagWorkspace:
    """Feasibility of N poses with sagging cables.

    poses (N, 6) [m, rad]; feasible (N,) bool; statuses (N,) of the distributions;
    margins (N,) [N] min distance of the answer's tensions (both ends) to a bound, NaN where
    not feasible; max_sag_ratio (N,) [-] and max_angle (N,) [rad] the largest sag ratio and
    chord–tangent angle over the cables (NaN where not feasible); iterations (N,).
    """

    poses: Array
    feasible: npt.NDArray[np.bool_]
    statuses: tuple[Status, ...]
    margins: Array
    max_sag_ratio: Array
    max_angle: Array
    iterations: npt.NDArray[np.int_]

    @property
    def fraction(self) -> float:
        """Share of the poses that are feasible [-]."""
        return float(np.mean(self.feasible)) if self.feasible.size else 0.0


def sag_workspace(robot: Robot, points: WorkspaceSpec | npt.ArrayLike, *,
                  method: Method | str = "barycenter", model: GeometricModel | None = None,
                  external_wrench: npt.ArrayLike | None = None) -> SagWorkspace:
    """Feasibility with sag at points (N, 3) (zero orientation) or poses (N, 6), or a
    :class:`WorkspaceSpec`'s points (module doc)."""
    raw = points.points if isinstance(points, WorkspaceSpec) else points
    P = np.atleast_2d(np.asarray(raw, dtype=float))
    if P.ndim != 2 or P.shape[1] not in (3, 6):
        raise InvalidInputError(f"expected (N, 3) points or (N, 6) poses, got {P.shape}",
                                field="points")
    if P.shape[0] > MAX_SAG_POSES:
        raise InvalidInputError(f"at most {MAX_SAG_POSES} poses with catenary cables",
                                field="points")
    X = np.hstack([P, np.zeros((P.shape[0], 3))]) if P.shape[1] == 3 else P
    n = X.shape[0]
    feasible = np.zeros(n, dtype=bool)
    margins, sag, angle = (np.full(n, np.nan) for _ in range(3))
    its = np.zeros(n, dtype=np.int_)
    statuses: list[Status] = []
    for k in range(n):
        s = distribute_sag(robot, X[k], method=method, model=model,
                           external_wrench=external_wrench)
        d = s.distribution
        statuses.append(d.status)
        its[k] = s.iterations
        if d.action == "none" and s.cables is not None:
            c = s.cables.catenary
            feasible[k] = True
            ends = np.concatenate([c.tension_anchor, c.tension_exit])
            lo, hi = np.tile(robot.t_min, 2), np.tile(robot.t_max, 2)
            margins[k] = float(min((ends - lo).min(), (hi - ends).min()))
            sag[k] = float(c.sag_ratio.max())
            angle[k] = float(c.chord_tangent_angle.max())
    return SagWorkspace(X, feasible, tuple(statuses), margins, sag, angle, its)


__all__ = ["MAX_SAG_POSES", "SagWorkspace", "sag_workspace"]
