"""Tension distribution, feasible polygon and stiffness wire types (thesis §4.3, §2.6)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, model_validator

from api_schemas.common import (
    OWN_MODEL,
    SOTDA_DIRECTION,
    Acceleration,
    Direction,
    GeometricModel,
    Matrix,
    Pose,
    Tensions,
    Twist,
    WireModel,
    Wrench,
)
from api_schemas.interference import MAX_MARGIN
from api_schemas.limits import (
    MAX_BARRIER_WEIGHT,
    MAX_CABLES,
    MAX_MATRIX_ROWS,
    MAX_PENALTY,
    MAX_POSITION,
    MAX_STIFFNESS,
    MAX_STIFFNESS_GAIN,
    MAX_TENSION,
    MAX_WRENCH,
    MIN_BARRIER_WEIGHT,
)

DistributionMethod = Literal[
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_grid",
    "sotda_corners",
    "sotda_exact",
    "intermediate",
    "qp_min_norm",
    "qp_reference",
    "qp_stiffness",
    "lp_feasibility",
    "analytic_centre",
    "analytic_centre_weighted",
    "smooth_slack",
]
PositiveTension = Annotated[float, Field(gt=0, le=MAX_TENSION)]  # [N]
PerCable = Annotated[list[PositiveTension], Field(min_length=1, max_length=MAX_CABLES)]
TensionBound = PositiveTension | PerCable
BarrierWeight = Annotated[float, Field(ge=MIN_BARRIER_WEIGHT, le=MAX_BARRIER_WEIGHT)]  # [-]
CableWeights = Annotated[list[BarrierWeight], Field(min_length=1, max_length=MAX_CABLES)]
BarrierWeights = CableWeights | Annotated[list[CableWeights], Field(min_length=2, max_length=2)]


class LiteratureParameters(WireModel):
    """Parameters of the analytic centre and smooth slack methods (ignored by the others)."""

    barrier_weights: BarrierWeights | None = Field(
        default=None,
        description="analytic_centre_weighted / smooth_slack: per-cable barrier "
        "weights (m,) for both barriers, or [[lower (m,)], [upper (m,)]], each in [1e-3, 1e3] [-]; "
        "default ones",
    )
    stiffness_gain: float = Field(
        default=0.0,
        ge=0.0,
        le=MAX_STIFFNESS_GAIN,
        description="γ: lower-barrier weights × "
        "(1 + γ k_i / mean k), k_i = E S / l the cable stiffness (more pretension on the "
        "stiff cables) [-]",
    )
    penalty: float = Field(
        default=1e14,
        gt=0.0,
        le=MAX_PENALTY,
        description="ρ of smooth_slack: barrier + ρ ‖W t + w‖² / max(1, t_max)² [-]",
    )
    wrench_error_threshold: float = Field(
        default=0.0,
        ge=0.0,
        le=MAX_WRENCH,
        description="smooth_slack: a wrench_error answer "
        "with ‖W t + w‖∞ up to this continues (action none), above it stops [N, N·m]",
    )


class WrenchInputs(WireModel):
    """The state that sets the wrench the cables must balance (W t = −w)."""

    pose: Pose | None = Field(default=None, description="default: the robot's home pose")
    model: GeometricModel | None = Field(default=None, description=OWN_MODEL)
    wrench: Wrench | None = Field(
        default=None, description="total wrench to balance w (overrides gravity and the rest)"
    )
    external_wrench: Wrench | None = Field(default=None, description="w_e [N, N·m]")
    twist: Twist | None = Field(default=None, description="[ṗ m/s, ω rad/s] (dynamics)")
    acceleration: Acceleration | None = Field(default=None, description="[p̈ m/s², ω̇ rad/s²]")
    controller_force: Wrench | None = Field(default=None, description="f_c [N, N·m]")
    t_min: TensionBound | None = Field(default=None, description="[N], scalar or per cable")
    t_max: TensionBound | None = Field(default=None, description="[N], scalar or per cable")


class DistributionRequest(WrenchInputs, LiteratureParameters):
    method: DistributionMethod = "barycenter"
    nu: float = Field(default=0.0, ge=0.0, lt=1.0, description="ν of the intermediate solution")
    direction: Direction = Field(
        default=SOTDA_DIRECTION, description="SOTDA direction d (twist space)"
    )
    reference: Tensions | None = Field(default=None, description="t_ref for qp_reference [N]")
    check_interference: bool = Field(
        default=False,
        description="also check the pose's clearances (cables, platform, obstacles): the "
        "answer carries the worst clearance and its pair, and status interference with no "
        "applicable tensions when it is below interference_margin",
    )
    interference_margin: float = Field(
        default=0.0,
        allow_inf_nan=False,
        ge=-MAX_MARGIN,
        le=MAX_MARGIN,
        description="with check_interference: a pose interferes when its worst clearance is "
        "below this [m]",
    )


#: the reply rule, as every tension answer's schema states it (docs/service.md "What a
#: gateway may apply")
REPLY_RULE = (
    "Only an answer with action 'none' (status feasible or degenerate) carries tensions and "
    "motor torques, and they lie inside [t_min, t_max] exactly; for any other action they are "
    "null, and the informative solution (if any) is in diagnostic_tensions, never a command."
)
DIAGNOSTIC_DESCRIPTION = (
    "[N] not a command: null when action is 'none'; for infeasible the solver's closest "
    "candidate (polygon methods: the particular solution; QP / LP: the minimum-norm balance "
    "W⁺w, bounds ignored), for out_of_bounds the candidate that breaks a bound, for unstable "
    "the elastically unstable selection; null for singular, solver_error and errors"
)


class DistributionResponse(BaseModel):
    """A tension distribution. Only an answer with action 'none' (status feasible or
    degenerate) carries tensions and motor torques, and they lie inside [t_min, t_max]
    exactly; for any other action they are null, and the informative solution (if any) is in
    ``diagnostic_tensions``, never a command (:data:`REPLY_RULE`)."""

    method: str
    status: str = Field(
        description="feasible | degenerate | out_of_bounds | infeasible | "
        "singular | unstable | solver_error | wrench_error "
        "(smooth_slack: within bounds, wrench error in details) | interference "
        "(check_interference: the worst clearance is below the margin; the distribution's "
        "candidate in diagnostic_tensions, its own status in details.distribution_status)"
    )
    feasible: bool
    action: Literal["none", "emergency_stop"]
    tensions: list[float] | None = Field(
        description="[N] the command, within [t_min, t_max]; null unless action is 'none'"
    )
    motor_torques: list[float] | None = Field(
        description="[N·m] motor side, the command; null unless action is 'none'"
    )
    diagnostic_tensions: list[float] | None = Field(
        default=None, description=DIAGNOSTIC_DESCRIPTION
    )
    residual: float = Field(description="‖W t + w‖∞ (1e300 when not finite)")
    scaled_residual: float = Field(
        description="residual / (1 + ‖w‖∞ + ‖W‖∞ ‖t‖∞) (1e300 when not finite)"
    )
    margin_min: float = Field(description="min_i t_i − t_min,i [N] (−1e300 when not finite)")
    margin_max: float = Field(description="min_i t_max,i − t_i [N] (−1e300 when not finite)")
    wrench: list[float] = Field(
        description="w balanced: W t = −w, in W's rows (6; 3 for a "
        "point-mass or planar robot: fx fy fz, resp. fx fy mz)"
    )
    message: str = ""
    details: dict[str, Any] = Field(default_factory=dict)
    compute_us: float
    geometric_model: GeometricModel | None = Field(
        default=None, description="the geometric model that computed W (I or II)"
    )
    clearance: float | None = Field(
        default=None,
        description="with check_interference: the pose's worst clearance [m] (negative: "
        "overlap); else null",
    )
    clearance_pair: str | None = Field(
        default=None,
        description="with check_interference: the pair of the worst clearance, e.g. "
        "'cables[2]–platform'; else null",
    )
    cable_model: Literal["straight", "catenary"] | None = Field(
        default=None,
        description="the robot's cable model: straight, or catenary (sagging "
        "cables: tensions at the platform anchors, motor torques from the tensions at the exit "
        "points, the fixed point's figures in details.catenary)",
    )


class PolygonRequest(WrenchInputs):
    nu: float = Field(default=0.5, ge=0.0, lt=1.0, description="ν for IS = BM + ν (SO − BM)")
    direction: Direction = Field(default=SOTDA_DIRECTION, description="SOTDA d")
    sotda: Literal["sotda_corners", "sotda_exact", "sotda_grid"] = "sotda_corners"


class PointSolution(BaseModel):
    """One selection (barycenter, SO, IS) of the feasible set, under the reply rule: its
    ``tensions`` are a command only when ``action`` is ``none``; otherwise they are null and a
    candidate, where one exists, is ``diagnostic_tensions``."""

    status: str
    action: Literal["none", "emergency_stop"] = "none"
    tensions: list[float] | None
    diagnostic_tensions: list[float] | None = Field(
        default=None, description="the candidate of a stop answer (never a command)"
    )
    lam: list[float] | None = Field(default=None, description="null-space coordinates λ")


class PolygonFacet(BaseModel):
    """A face of the feasible set made by one tension bound: ``normal · λ ≤ offset`` holds on
    the whole set, with equality on the face."""

    bound: str = Field(description="the bound, e.g. 't3=max' (1-based cable number)")
    normal: list[float] = Field(description="(r,) n in null-space coordinates")
    offset: float = Field(description="[N]")
    vertices: list[int] = Field(description="indices into `vertices` of the face's corners")


PolygonKind = Literal["empty", "point", "segment", "polygon", "polytope"]


class PolygonResponse(BaseModel):
    """The feasible set {λ | t_min ≤ t_p + N λ ≤ t_max} of the distribution at a pose, at any
    served redundancy r = m − rank(W) (1 to 4), in null-space coordinates λ (r,).

    ``kind`` names the set by its dimension: ``empty`` (no feasible tensions, or the set could
    not be computed), ``point``, ``segment``, ``polygon``, ``polytope`` (3 or 4 dimensions).
    ``status`` is the barycenter distribution's status at the same request: ``feasible`` when
    the set has an interior (dimension r), ``degenerate`` when it is a point or flat,
    ``infeasible`` when it is empty, ``solver_error`` when it could not be computed (then also
    ``empty``)."""

    kind: PolygonKind
    status: str
    redundancy: int = Field(description="r = m − rank(W): the number of λ coordinates")
    dimension: int = Field(description="affine dimension of the set (−1 empty, 0 point … r)")
    vertices: Matrix = Field(
        description="(k, r) λ at the corners: counter-clockwise at r = 2, "
        "ascending at r = 1, unordered at r = 3, 4"
    )
    corner_tensions: Matrix = Field(description="(k, m) [N]")
    active: list[list[str]] = Field(
        description="active bounds per corner, e.g. ['t3=max', 't6=min']"
    )
    facets: list[PolygonFacet] = Field(
        default_factory=list,
        description="faces of dimension − 1 with the bound that makes "
        "each (end points, edges, faces)",
    )
    area: float = Field(description="area of the polygon in λ [N²] (redundancy 2; 0 otherwise)")
    volume: float | None = Field(
        default=None,
        description="size of the set in λ in its own dimension (length, area, "
        "volume [N^dimension]); null for a flat set at r ≥ 3",
    )
    barycenter: PointSolution
    so: PointSolution | None = Field(default=None, description="stiffness-oriented solution")
    intermediate: PointSolution | None = Field(default=None, description="IS for ν")
    nu: float
    particular: list[float]
    null_basis: Matrix = Field(description="(m, r) N")
    wrench: list[float]
    geometric_model: GeometricModel | None = Field(
        default=None, description="the geometric model that computed W (I or II)"
    )


class StiffnessRequest(WrenchInputs):
    tensions: Tensions | None = Field(
        default=None, description="[N]; default: distribution by `method`"
    )
    method: DistributionMethod = "barycenter"
    wrench_increment: Wrench | None = Field(
        default=None, description="small δw [N, N·m]: returns δX = K⁻¹ δw"
    )


class StiffnessResponse(BaseModel):
    """K at a pose for given (or distributed) tensions. ``status``: ``ok``; ``singular`` (K is
    not finite at this pose, e.g. a cable of zero length); ``solver_error`` (the distribution
    behind the tensions failed); the distribution's own status (``infeasible``,
    ``out_of_bounds``, ``unstable``, ``singular``) when the distributed tensions cannot be
    applied. When the status is not ``ok`` the matrices and the tensions are null and
    ``action`` is ``emergency_stop`` (the reply rule)."""

    status: Literal["ok", "singular", "solver_error", "infeasible", "out_of_bounds", "unstable"] = (
        "ok"
    )
    action: Literal["none", "emergency_stop"] = "none"
    message: str = ""
    tensions: list[float] | None = Field(
        description="[N] the tensions K was computed for; null unless status is ok"
    )
    K: Matrix | None = Field(
        default=None, description="(6, 6) K = K_p + K_a [N/m, N, N·m/rad]; null unless ok"
    )
    K_p: Matrix | None = Field(
        default=None,
        description="straight cables: W K_l Wᵀ; catenary cables: the cables' end stiffness part",
    )
    K_a: Matrix | None = Field(
        default=None,
        description="straight cables: −(dW/dX) t; catenary cables: the anchors' rotation part",
    )
    cable_stiffness: list[float] | None = Field(
        default=None,
        description="k_i = E S / l_total [N/m]; catenary cables: each cable's end stiffness "
        "along its tangent at the anchor",
    )
    eigenvalues: list[float] | None = Field(
        default=None, description="of the symmetric part of K, ascending"
    )
    stable: bool | None = Field(
        default=None,
        description="smallest eigenvalue of the symmetric part of K > 0 (elastic "
        "stability without gravity's own stiffness)",
    )
    displacement: list[float] | None = Field(
        default=None, description="δX = K⁻¹ δw [m, rad]; null when K is singular"
    )
    geometric_model: GeometricModel | None = Field(
        default=None, description="the geometric model that computed W and K (I or II)"
    )
    cable_model: Literal["straight", "catenary"] | None = Field(
        default=None,
        description="catenary: K of the sagging cables at their unstrained lengths "
        "(docs/catenary.md)",
    )


# --- raw problems: POST /tension/solve ------------------------------------------
MatrixEntry = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_POSITION, le=MAX_POSITION)]
StiffnessEntry = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_STIFFNESS, le=MAX_STIFFNESS)]
WrenchEntry = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_WRENCH, le=MAX_WRENCH)]
Row = Annotated[list[MatrixEntry], Field(min_length=1, max_length=MAX_CABLES)]
StiffnessRow = Annotated[list[StiffnessEntry], Field(min_length=1, max_length=MAX_MATRIX_ROWS)]
StiffnessMatrix = Annotated[list[StiffnessRow], Field(min_length=1, max_length=MAX_MATRIX_ROWS)]


class StiffnessModelSpec(WireModel):
    """K(t) = constant + W diag(cable_stiffness) Wᵀ + Σ_i t_i per_tension[i] (d × d), affine
    in the tensions (the structure of K_p + K_a); the displacement d·K⁻¹δw is measured along
    the probe δw."""

    probe: Annotated[
        list[WrenchEntry],
        Field(min_length=1, max_length=MAX_MATRIX_ROWS, description="δw (d,) [N, N·m], non-zero"),
    ]
    constant: StiffnessMatrix | None = Field(default=None, description="K_c (d, d)")
    cable_stiffness: (
        Annotated[
            list[Annotated[float, Field(gt=0, le=MAX_STIFFNESS)]],
            Field(min_length=1, max_length=MAX_CABLES),
        ]
        | None
    ) = Field(default=None, description="k_i (m,) [N/m]; needed by qp_stiffness")
    per_tension: Annotated[list[StiffnessMatrix], Field(max_length=MAX_CABLES)] | None = Field(
        default=None, description="G_i (m, d, d): ∂K/∂t_i"
    )


class SolveRequest(WireModel):
    """A tension distribution for a user's own W t = −w, without a robot definition."""

    W: Annotated[
        list[Row],
        Field(
            min_length=1, max_length=MAX_MATRIX_ROWS, description="(d, m) wrench matrix, d ≤ 6 rows"
        ),
    ]
    wrench: Annotated[
        list[WrenchEntry],
        Field(min_length=1, max_length=MAX_MATRIX_ROWS, description="w (d,): W t = −w [N, N·m]"),
    ]
    t_min: TensionBound = Field(description="[N], scalar or per cable")
    t_max: TensionBound = Field(description="[N], scalar or per cable")
    method: DistributionMethod = "barycenter"
    nu: float = Field(default=0.0, ge=0.0, lt=1.0, description="ν of the intermediate solution")
    stiffness: StiffnessModelSpec | None = Field(
        default=None, description="needed by the SOTDA methods, intermediate and qp_stiffness"
    )
    reference: Tensions | None = Field(default=None, description="t_ref for qp_reference [N]")
    sotda_form: Literal["corners", "exact", "grid"] = Field(
        default="corners", description="SOTDA form behind intermediate"
    )
    grid_resolution: int = Field(default=100, ge=2, le=200)

    @model_validator(mode="after")
    def _shapes(self) -> SolveRequest:
        d, m = len(self.W), len(self.W[0])
        if any(len(row) != m for row in self.W):
            raise ValueError("W: every row needs the same number of columns (m)")
        if len(self.wrench) != d:
            raise ValueError(f"wrench: expected {d} values (one per row of W)")
        for name, value in (
            ("t_min", self.t_min),
            ("t_max", self.t_max),
            ("reference", self.reference),
        ):
            if isinstance(value, list) and len(value) != m:
                raise ValueError(f"{name}: expected a scalar or {m} values")
        k = self.stiffness
        if k is not None:
            if len(k.probe) != d:
                raise ValueError(f"stiffness.probe: expected {d} values")
            if k.constant is not None and (
                len(k.constant) != d or any(len(row) != d for row in k.constant)
            ):
                raise ValueError(f"stiffness.constant: expected ({d}, {d})")
            if k.cable_stiffness is not None and len(k.cable_stiffness) != m:
                raise ValueError(f"stiffness.cable_stiffness: expected {m} values")
            if k.per_tension is not None and (
                len(k.per_tension) != m
                or any(len(G) != d or any(len(row) != d for row in G) for G in k.per_tension)
            ):
                raise ValueError(f"stiffness.per_tension: expected ({m}, {d}, {d})")
        return self


class SolveResponse(DistributionResponse):
    """The answer to a raw problem: the statuses, actions and reply rule of
    /robots/{id}/distribute; ``motor_torques`` is empty when applicable (a raw problem has no
    drives) and null otherwise, ``wrench`` the w (d,) balanced."""

    redundancy: int = Field(description="m − rank(W)")
