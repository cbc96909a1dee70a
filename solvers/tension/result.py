"""Result types of the tension-distribution solvers (thesis §4.3, design §6.1).

Every solver returns a frozen result with a :class:`Status`; infeasible physics is a status
(with ``action == "emergency_stop"``, §4.3.3 / §5.4), never an exception and never a silent clip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Action = Literal["none", "emergency_stop"]
#: ``Distribution.details``: method specifics by name (keys: solvers.tension.dispatch doc)
DistributionDetails = dict[str, Any]


class Method(StrEnum):
    """Selection criteria for a tension distribution (values are the wire names)."""

    PSEUDO_INVERSE = "pseudo_inverse"  # t = −W⁺ w (Eq. 4.7), bounds ignored
    CLOSED_FORM = "closed_form"  # median t_m − W⁺(W t_m + w) (Eq. 4.9–4.10, Pott 2014)
    CLOSED_FORM_IMPROVED = "closed_form_improved"  # clamp the worst cable, re-solve (Pott 2014)
    BARYCENTER = "barycenter"  # area centroid of the feasible polygon (Gouttefarde 2015)
    SOTDA_GRID = "sotda_grid"  # Alg. 1 on a grid over the polygon (study form, §4.6)
    SOTDA_CORNERS = "sotda_corners"  # Alg. 1 on the polygon corners (real-time form, §4.3.3)
    SOTDA_EXACT = "sotda_exact"  # Alg. 1, exact optimum over the polygon
    INTERMEDIATE = "intermediate"  # IS = BM + ν (SO − BM), ν ∈ [0, 1) (Fig. 4.9)
    QP_MIN_NORM = "qp_min_norm"  # min ½‖t‖² (proxsuite)
    QP_REFERENCE = "qp_reference"  # min ½‖t − t_ref‖², t_ref = reference | previous | median
    QP_STIFFNESS = "qp_stiffness"  # min Σ t_i² / (2 k_i): elastic energy, k_i = E S / l_total
    LP_FEASIBILITY = "lp_feasibility"  # max-margin feasible point (LP, clarabel)
    ANALYTIC_CENTRE = "analytic_centre"  # max Σ log(t − t_min) + log(t_max − t) (Newton)
    ANALYTIC_CENTRE_WEIGHTED = "analytic_centre_weighted"  # per-cable / stiffness weights
    SMOOTH_SLACK = "smooth_slack"  # barrier + ρ‖W t + w‖² (Newton), bounded wrench error


POLYGON_METHODS = frozenset(
    {
        Method.BARYCENTER,
        Method.SOTDA_GRID,
        Method.SOTDA_CORNERS,
        Method.SOTDA_EXACT,
        Method.INTERMEDIATE,
    }
)


class Status(StrEnum):
    """Outcome of a distribution."""

    FEASIBLE = "feasible"  # W t = −w and t_min ≤ t ≤ t_max
    DEGENERATE = "degenerate"  # feasible, but the feasible set has no interior (point/segment)
    OUT_OF_BOUNDS = "out_of_bounds"  # the answer violates a bound though a feasible t exists
    INFEASIBLE = "infeasible"  # no t satisfies W t = −w within the bounds
    SINGULAR = "singular"  # W rank deficient or undefined (a cable of ~zero length) at this pose
    SOLVER_ERROR = "solver_error"  # a numerical solver did not converge
    UNSTABLE = "unstable"  # no elastically stable choice: sym(K) not positive definite (§2.6)
    WRENCH_ERROR = "wrench_error"  # within bounds, W t + w ≠ 0 by a reported error (smooth_slack)


@dataclass(frozen=True, eq=False)
class Polygon:
    """Feasible polygon of a redundancy-2 distribution (Eq. 4.11–4.12).

    t(λ) = particular + null_basis @ λ; the polygon is {λ | t_min ≤ t(λ) ≤ t_max}.

    vertices (k, 2)       λ at the corners, counter-clockwise [N-scaled null-space coordinates]
    tensions (k, m)       t at the corners [N]
    active (k, 2)         the two bounds active at each corner: entry = cable index (0-based)
                          for its lower bound, ~index (= −index − 1) for its upper bound
    area                  area in λ (basis dependent; invariant only for orthonormal bases) [N²]
    barycenter (2,)       area centroid in λ (NOT the vertex mean); for a segment its midpoint
    barycenter_tensions (m,)  t at the barycenter [N] (basis independent)
    particular (m,)       particular solution t_p with W t_p = −w [N]
    null_basis (m, 2)     basis N of null(W)
    kind                  "empty" | "point" | "segment" | "polygon"
    """

    vertices: Array
    tensions: Array
    active: npt.NDArray[np.int64]
    area: float
    barycenter: Array
    barycenter_tensions: Array
    particular: Array
    null_basis: Array
    kind: Literal["empty", "point", "segment", "polygon"]

    @property
    def is_empty(self) -> bool:
        return self.kind == "empty"

    def tensions_at(self, lam: npt.ArrayLike) -> Array:
        """t(λ) (..., m) for λ (..., 2)."""
        return self.particular + np.asarray(lam, dtype=float) @ self.null_basis.T

    def active_labels(self) -> list[tuple[str, str]]:
        """Human-readable active bounds per corner, e.g. ('t3=max', 't6=min') (1-based cables)."""

        def lab(code: int) -> str:
            return f"t{code + 1}=min" if code >= 0 else f"t{-code}=max"

        return [(lab(int(a)), lab(int(b))) for a, b in self.active]


#: statuses whose tensions are an informative (never applicable) solution: the closest
#: candidate of an infeasible wrench, a candidate beyond the bounds, an unstable selection;
#: a singular pose (t_min placeholders) and a solver error have none
DIAGNOSTIC_STATUSES = frozenset(
    {Status.INFEASIBLE, Status.OUT_OF_BOUNDS, Status.UNSTABLE, Status.WRENCH_ERROR}
)


@dataclass(frozen=True, eq=False)
class Distribution:
    """A tension distribution at one pose.

    The reply rule (design §9; the wire's form in docs/service.md "What a gateway may apply"):
    only an answer with ``action == "none"`` (status FEASIBLE or DEGENERATE) holds tensions
    that may be sent to the drives, and those lie inside [t_min, t_max] exactly (clamped after
    the verdict, ``verdict.clamp_applicable``). In-process ``tensions`` is always an (m,)
    array — for any other action it is the solver's candidate, kept for diagnosis — so a
    caller that drives hardware reads :attr:`command_tensions` / :attr:`command_motor_torques`
    (None unless applicable); :attr:`diagnostic_tensions` is what the wire sends as
    ``diagnostic_tensions``. The wire never carries numbers in ``tensions`` /
    ``motor_torques`` when ``action`` is not "none" (service/convert.py ``reply_tensions``).

    tensions (m,)        [N] (the command when action is "none", else a diagnostic)
    motor_torques (m,)   motor-side torques [N·m] (models.drives.tension_to_torque)
    status               :class:`Status`
    action               "none" | "emergency_stop" (whenever the tensions cannot be applied)
    residual             ‖W t + w‖∞ [N, N·m]
    scaled_residual      residual / (1 + ‖w‖∞ + ‖W‖∞ ‖t‖∞) [-]
    margin_min           min_i (t_i − t_min,i) [N] (negative: a lower bound is violated)
    margin_max           min_i (t_max,i − t_i) [N] (negative: an upper bound is violated)
    wrench (6,)          the wrench w balanced: W t = −w [N, N·m]
    method               the :class:`Method` used
    details              method specifics (polygon, SO point, displacement along d, ν, iterations…)
    message              human-readable explanation of a non-feasible status
    """

    tensions: Array
    motor_torques: Array
    status: Status
    action: Action
    residual: float
    scaled_residual: float
    margin_min: float
    margin_max: float
    wrench: Array
    method: Method
    details: DistributionDetails = field(default_factory=dict)
    message: str = ""

    @property
    def feasible(self) -> bool:
        return self.status in (Status.FEASIBLE, Status.DEGENERATE)

    @property
    def margin(self) -> float:
        """Smallest distance to any bound [N]."""
        return min(self.margin_min, self.margin_max)

    @property
    def command_tensions(self) -> Array | None:
        """The tensions to apply (m,) [N], within [t_min, t_max]; None unless action "none"."""
        return self.tensions if self.action == "none" else None

    @property
    def command_motor_torques(self) -> Array | None:
        """The motor torques to apply (m,) [N·m]; None unless action "none"."""
        return self.motor_torques if self.action == "none" else None

    @property
    def diagnostic_tensions(self) -> Array | None:
        """The informative, not applicable, solution (m,) [N] of an answer that asks for a
        stop (:data:`DIAGNOSTIC_STATUSES`); None for an applicable answer, a singular pose or
        a solver error."""
        if self.action == "none" or self.status not in DIAGNOSTIC_STATUSES:
            return None
        return self.tensions


__all__ = [
    "DIAGNOSTIC_STATUSES",
    "POLYGON_METHODS",
    "Action",
    "Distribution",
    "DistributionDetails",
    "Method",
    "Polygon",
    "Status",
]
