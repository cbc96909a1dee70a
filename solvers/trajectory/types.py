"""Result and input types of the trajectory package (frozen dataclasses, status enums).

Coordinates: ruckig works on the 6 pose coordinates X = [x, y, z, φx, φy, φz] (XYZ Euler,
R = Rz·Ry·Rx). Angular limits therefore bound the Euler rates φ̇, φ̈, φ⃛ (per axis), not the
angular velocity ω. The twist handed out by :mod:`solvers.trajectory.sampling` is
v = [ṗ, ω] with ω = E(φ) φ̇ in F_b (see :func:`models.rotation.euler_rates_to_omega_matrix`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.kinematics import GeometricModel

if TYPE_CHECKING:
    from solvers.interference.motion import MotionClearance
    from solvers.trajectory.optimal_stop import OptimalStopReport
    from solvers.trajectory.path import Path

Array = npt.NDArray[np.float64]


class TrajectoryStatus(enum.Enum):
    """Outcome of a planning call (ruckig ``Result`` codes mapped to meanings)."""

    OK = "ok"  # ruckig Working/Finished: a valid trajectory
    INVALID_INPUT = "invalid_input"  # ruckig ErrorInvalidInput (inconsistent state/limits)
    POSITION_LIMITS = "position_limits"  # ruckig ErrorPositionalLimits (leaves the position box)
    EXECUTION_TIME = "execution_time"  # ruckig ErrorExecutionTimeCalculation (no profile found)
    SYNCHRONIZATION = "synchronization"  # ruckig ErrorSynchronizationCalculation
    ERROR = "error"  # any other ruckig error


class FeasibilityStatus(enum.Enum):
    """Tension feasibility of a sampled trajectory or a stop."""

    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"  # at least one sample without a tension set in [t_min, t_max]
    NOT_CHECKED = "not_checked"


class SampleStatus(enum.IntEnum):
    """Per-sample tension-distribution status (stored as int8 arrays)."""

    FEASIBLE = 0
    INFEASIBLE = 1
    NOT_CHECKED = 2


class StopStrategy(enum.Enum):
    TIME_OPTIMAL = "time_optimal"
    WINDOW = "window"
    IMMEDIATE = "immediate"
    SHORTEST_FEASIBLE = "shortest_feasible"
    OPTIMAL = "optimal"  # optimal-control stop (CasADi), checked by dense sampling


class StopStatus(enum.Enum):
    FEASIBLE = "feasible"  # the stop keeps all tensions in [t_min, t_max] (and meets its window)
    INFEASIBLE = "infeasible"  # some tension leaves [t_min, t_max] along the stop
    NOT_CHECKED = "not_checked"
    #: strategy "window": the window is shorter than the time-optimal stop, which is returned
    #: instead (tensions feasible or not checked; an infeasible one stays INFEASIBLE, and
    #: ``StopPlan.window_met`` is False either way)
    WINDOW_NOT_MET = "window_not_met"
    NO_FEASIBLE_STOP = "no_feasible_stop"  # shortest_feasible: even the softest stop is infeasible
    #: interference checked: tensions feasible, but the stop hits something (or comes closer
    #: than the margin); ``StopPlan.clearance`` says where
    INTERFERENCE = "interference"
    PLANNING_FAILED = "planning_failed"  # ruckig did not return a trajectory


@dataclass(frozen=True)
class StopModel:
    """Parameters of the elasto-dynamic stop model (``elastodynamic``), as a named set.

    damping_ratio: structural damping of the first locked mode (Rayleigh, stiffness-prop.);
    drive_stiffness [N/m]: drive train stiffness referred to the cable, in series with every
        cable (inf = rigid winches); dead_lengths [m]: scalar or per-cable tuple, None = the
        robot's; brake_time [s] and brake_profile ("torque_ramp" | "constant"): brake
        engagement for the immediate stop (0 = locked at once); sensor_time_constant [s]:
        first-order time constant of the tension measurement (force sensor + acquisition
        filter) used for ElasticResponse.sensor_* (0 = ideal sensor); description: where the
        numbers come from. See ``elastodynamic.STOP_MODELS`` for the shipped sets.
    """

    name: str = "neutral"
    damping_ratio: float = 0.03
    drive_stiffness: float | tuple[float, ...] = float("inf")
    dead_lengths: float | tuple[float, ...] | None = None
    brake_time: float = 0.0
    brake_profile: str = "torque_ramp"
    sensor_time_constant: float = 0.0
    description: str = ""


@dataclass(frozen=True)
class Limits:
    """Per-coordinate kinematic limits on X = [p, φ] (ruckig vocabulary).

    max_velocity, max_acceleration, max_jerk: (6,) [m/s, m/s², m/s³ | rad/s, rad/s², rad/s³].
    Angular entries bound Euler-angle rates (see module docstring). All entries must be > 0.
    """

    max_velocity: Array
    max_acceleration: Array
    max_jerk: Array

    @staticmethod
    def uniform(
        max_velocity: float,
        max_acceleration: float,
        max_jerk: float,
        *,
        max_angular_velocity: float | None = None,
        max_angular_acceleration: float | None = None,
        max_angular_jerk: float | None = None,
    ) -> Limits:
        """Same limit on x, y, z (and, unless given, the same numbers on the Euler rates)."""

        def six(lin: float, ang: float | None) -> Array:
            a = lin if ang is None else ang
            return np.array([lin, lin, lin, a, a, a], dtype=float)

        return Limits.of(
            six(max_velocity, max_angular_velocity),
            six(max_acceleration, max_angular_acceleration),
            six(max_jerk, max_angular_jerk),
        )

    @staticmethod
    def of(
        max_velocity: npt.ArrayLike, max_acceleration: npt.ArrayLike, max_jerk: npt.ArrayLike
    ) -> Limits:
        """Validated limits from scalars or (6,) arrays; raises InvalidInputError (with field)."""
        out = []
        for name, value in (
            ("max_velocity", max_velocity),
            ("max_acceleration", max_acceleration),
            ("max_jerk", max_jerk),
        ):
            arr = (
                np.broadcast_to(np.asarray(value, dtype=float), (6,)).copy()
                if np.ndim(value) == 0
                else np.asarray(value, dtype=float)
            )
            check_limit(arr, f"limits.{name}", size=6)
            arr.setflags(write=False)
            out.append(arr)
        return Limits(out[0], out[1], out[2])


def check_limit(arr: Array, name: str, size: int | None = None) -> None:
    """Raise InvalidInputError unless arr is finite and > 0 (and of the given size)."""
    argcheck.positive(arr, name, size)


@dataclass(frozen=True)
class MotionState:
    """Platform state: pose X = [p, φ] (6,), twist v = [ṗ, ω] (6,), acceleration v̇ = [p̈, ω̇] (6,).

    Units: m, rad, m/s, rad/s, m/s², rad/s². ω, ω̇ in F_b (not Euler rates).
    """

    pose: Array
    twist: Array = field(default_factory=lambda: np.zeros(6))
    acceleration: Array = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True, eq=False)
class PiecewiseJerk:
    """Piecewise constant-jerk motion of d coordinates (what ruckig produces).

    Coordinate k, segment i starts at starts[k, i] with position, velocity, acceleration
    p[k, i], v[k, i], a[k, i] and constant jerk j[k, i]; it lasts until starts[k, i + 1]; the last
    segment never ends (a final hold segment with zero jerk: ruckig's continuation with constant
    acceleration). Arrays (d, K) [s, m | rad, …]; starts[k, 0] = 0 and non-decreasing.
    """

    starts: Array
    p: Array
    v: Array
    a: Array
    j: Array

    @property
    def dofs(self) -> int:
        return int(self.p.shape[0])

    def evaluate(self, t: npt.ArrayLike) -> tuple[Array, Array, Array, Array]:
        """Position, velocity, acceleration, jerk at times t (N,) -> each (N, d)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        K = self.starts.shape[1]
        if K == 1:
            idx = np.zeros((self.dofs, tt.size), dtype=np.intp)
        elif K > 64:  # many segments: per-coordinate binary search
            idx = np.stack([np.searchsorted(s, tt, side="right") - 1 for s in self.starts])
        else:
            idx = (tt[None, :, None] >= self.starts[:, None, 1:]).sum(axis=-1)
        rows = np.arange(self.dofs)[:, None]
        dt = tt[None, :] - self.starts[rows, idx]
        p0, v0, a0, j = self.p[rows, idx], self.v[rows, idx], self.a[rows, idx], self.j[rows, idx]
        pos = p0 + dt * (v0 + dt * (a0 / 2 + dt * j / 6))
        vel = v0 + dt * (a0 + dt * j / 2)
        acc = a0 + dt * j
        return pos.T, vel.T, acc.T, j.T.copy()


# ruckig phase data of one coordinate, as plain lists: (t (7,), j (7,), p (8,), v (8,), a (8,),
# brake) with brake None or (t (2,), j (2,), p (2,), v (2,), a (2,)) — see _ruckig.
BrakeRow = tuple[list[float], list[float], list[float], list[float], list[float]]
PhaseRow = tuple[list[float], list[float], list[float], list[float], list[float], BrakeRow | None]


def phase_rows_to_arrays(
    rows: tuple[PhaseRow, ...] | list[PhaseRow],
) -> tuple[Array, Array, Array, Array, Array]:
    """ruckig phase rows -> (starts, p, v, a, j) arrays (d, K) of a PiecewiseJerk.

    Each coordinate gets its brake phases (if any), its seven phases (zero-length ones kept:
    evaluation picks the last segment starting at or before t) and a final hold segment (final
    state, jerk 0); rows are padded to a common length with repeats of the hold segment.
    """
    cols: list[list[list[float]]] = [[], [], [], [], []]
    for t, jj, p, v, a, brake in rows:
        starts = [0.0]
        acc = 0.0
        for x in t:
            acc += x
            starts.append(acc)
        j = [*jj, 0.0]
        if brake is not None:
            bt, bj, bp, bv, ba = brake
            bd = bt[0] + bt[1]
            starts = [0.0, bt[0], *(x + bd for x in starts)]
            p, v, a = [*bp, *p], [*bv, *v], [*ba, *a]
            j = [*bj, *j]
        for c, row in enumerate((starts, list(p), list(v), list(a), j)):
            cols[c].append(row)
    K = max(len(r) for r in cols[0])
    out = []
    for col in cols:
        for row in col:
            row.extend([row[-1]] * (K - len(row)))
        arr = np.array(col, dtype=float)
        arr.setflags(write=False)
        out.append(arr)
    return out[0], out[1], out[2], out[3], out[4]


class CompactPiecewiseJerk(PiecewiseJerk):
    """A :class:`PiecewiseJerk` kept as ruckig's per-coordinate phase lists (``phases``).

    This is what the planners return on their fast path: per coordinate the phase durations
    t (7,) [s], jerks j (7,), boundary states p, v, a (8,) and an optional two-phase brake
    pre-profile, as plain Python lists (≈ 40 floats per coordinate). The (d, K) numpy arrays
    ``starts, p, v, a, j`` are built on first access (then cached), so planning never pays for
    them and sampling (``evaluate``) works exactly as for an eager PiecewiseJerk.
    ``final_state()`` and ``breakpoint_accelerations()`` read the lists directly.
    """

    phases: tuple[PhaseRow, ...]

    def __init__(
        self,
        phases: tuple[PhaseRow, ...] | None = None,
        starts: Array | None = None,
        p: Array | None = None,
        v: Array | None = None,
        a: Array | None = None,
        j: Array | None = None,
    ) -> None:  # noqa: D107
        if phases is None:  # eager form (e.g. dataclasses.replace): behaves as PiecewiseJerk
            if starts is None or p is None or v is None or a is None or j is None:
                raise TypeError("CompactPiecewiseJerk needs phases or all five arrays")
            PiecewiseJerk.__init__(self, starts, p, v, a, j)
            rows: list[PhaseRow] = []
            for k in range(p.shape[0]):
                dt = np.diff(starts[k]).tolist()
                rows.append(
                    (dt, j[k, :-1].tolist(), p[k].tolist(), v[k].tolist(), a[k].tolist(), None)
                )
            phases = tuple(rows)
        object.__setattr__(self, "phases", phases)

    def __getattr__(self, name: str) -> Array:
        # only called when normal lookup fails, i.e. before the arrays are materialised
        if name in ("starts", "p", "v", "a", "j"):
            phases = self.__dict__.get("phases")
            if phases is not None:
                named = dict(zip(("starts", "p", "v", "a", "j"), phase_rows_to_arrays(phases)))
                for key, arr in named.items():
                    object.__setattr__(self, key, arr)
                return named[name]
        raise AttributeError(name)

    @property
    def dofs(self) -> int:
        return len(self.__dict__["phases"])

    @property
    def materialised(self) -> bool:
        """True once the numpy arrays have been built."""
        return "starts" in self.__dict__

    def final_state(self) -> tuple[list[float], list[float], list[float]]:
        """Position, velocity, acceleration at the end of the profile (lists of d floats)."""
        rows = self.__dict__["phases"]
        return ([r[2][-1] for r in rows], [r[3][-1] for r in rows], [r[4][-1] for r in rows])

    def common_breakpoints(self, dofs: range | list[int]) -> bool:
        """True if the given coordinates switch jerk at the same times (same phase durations)."""
        rows = self.__dict__["phases"]
        first = rows[dofs[0]]
        key = (first[0], None if first[5] is None else first[5][0])
        return all((rows[k][0], None if rows[k][5] is None else rows[k][5][0]) == key for k in dofs)

    def breakpoint_accelerations(self, k: int) -> list[float]:
        """Accelerations of coordinate k at its segment starts (brake phases first)."""
        t, _, _, _, a, brake = self.__dict__["phases"][k]
        return a if brake is None else [*brake[4], *a]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A planned jerk-limited motion.

    kind "point_to_point" / "stop": ``profile`` moves the 6 pose coordinates X = [p, φ] directly.
    kind "path": ``profile`` is 1-D on the path coordinate s [m] (arc length) of ``path``;
    the pose is path(s(t)).
    status: TrajectoryStatus; duration [s]; limits used (Cartesian, per coordinate);
    path_limits: (v, a, j) on s per smooth chunk of the path (path trajectories only).
    """

    status: TrajectoryStatus
    kind: str
    duration: float
    profile: PiecewiseJerk
    limits: Limits | None
    path: Path | None = None
    path_limits: tuple[tuple[float, float, float], ...] = ()
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status is TrajectoryStatus.OK

    def euler_derivatives(self, t: npt.ArrayLike) -> tuple[Array, Array, Array, Array]:
        """X, Ẋ, Ẍ, X⃛ in pose coordinates (Euler rates for the angles), each (N, 6)."""
        p, v, a, j = self.profile.evaluate(t)
        if self.path is None:
            return p, v, a, j
        return self.path.kinematics(p[:, 0], v[:, 0], a[:, 0], j[:, 0])

    def pose(self, t: npt.ArrayLike) -> Array:
        """Pose X(t) (N, 6)."""
        return self.euler_derivatives(t)[0]


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """A trajectory sampled at the control period. Shapes: N samples, m cables.

    time (N,) [s]; pose (N, 6) [m, rad]; euler_rates (N, 6) Ẋ in pose coordinates;
    twist (N, 6) [ṗ, ω] [m/s, rad/s]; acceleration (N, 6) [p̈, ω̇]; jerk (N, 6) [p⃛, ω̈];
    path_position / path_velocity (N,) s, ṡ for path trajectories (else empty);
    cable_lengths (N, m) [m] (model I or II); cable_rates (N, m) [m/s];
    motor_positions (N, m) [rad]; motor_velocities (N, m) [rad/s];
    cable_wrench (N, 6) the wrench the cables must produce, W t = cable_wrench
    = 𝕀_p v̇ + C v − w_g − w_e (models.dynamics.dynamic_wrench) [N, N·m];
    tensions (N, m) [N] selected distribution (NaN where infeasible / not checked);
    feedforward_torques (N, m) [N·m] = r_w/R t + friction (Eq. 4.1 + 4.3);
    sample_status (N,) int8 SampleStatus; margins (N,) [N] min slack of the selected tensions
    to [t_min, t_max] (negative = infeasible); feasibility (FeasibilityStatus);
    first_infeasible: index of the first infeasible sample or −1 (for a violation found between
    two samples by the dense check, the sample just before it); min_margin [N]: worst margin
    over the samples and the dense check (phase boundaries + ≤ 0.5 ms grid near zero margin);
    worst_time [s] and worst_cable (0-based, −1 unknown) of that instant; n_checked: instants
    checked.
    """

    time: Array
    pose: Array
    euler_rates: Array
    twist: Array
    acceleration: Array
    jerk: Array
    path_position: Array
    path_velocity: Array
    cable_lengths: Array
    cable_rates: Array
    motor_positions: Array
    motor_velocities: Array
    cable_wrench: Array
    tensions: Array
    feedforward_torques: Array
    sample_status: npt.NDArray[np.int8]
    margins: Array
    feasibility: FeasibilityStatus
    first_infeasible: int
    min_margin: float
    model: GeometricModel
    mass: float
    tension_method: str
    worst_time: float = float("nan")
    worst_cable: int = -1
    n_checked: int = 0

    @property
    def n(self) -> int:
        return int(self.time.size)


@dataclass(frozen=True, eq=False)
class HoldTensions:
    """Minimal tensions holding the platform at rest at the stop pose.

    LP: min Σ t s.t. W t = −w_g, t_min ≤ t ≤ t_max. tensions (m,) [N] (NaN if infeasible).
    """

    feasible: bool
    tensions: Array
    residual: float  # ‖W t + w_g‖_inf [N, N·m]


@dataclass(frozen=True, eq=False)
class ElasticResponse:
    """Elasto-dynamic response of the platform on elastic cables (see ``elastodynamic``):
    motors locked at t = 0 (brakes), or following a commanded stop.

    time (K,) [s]; pose (K, 6); twist (K, 6); tensions (K, m) [N] (unilateral, ≥ 0);
    stop_time: first time the velocity along the initial direction of travel reaches 0 [s];
    stop_distance: travel along that direction until then [m]; max_displacement: max |Δp| [m];
    initial_tensions (m,) [N]; peak_tensions (m,) [N]; peak_increase: max_i (peak_i − t0_i)/t0_i;
    slack: some cable went slack; damping_ratio: structural damping of the first mode;
    first_mode_frequency [Hz] (linearised, locked motors); line_stiffness (m,) [N/m]: axial
    stiffness of each cable line at t = 0 (cable in series with the drive train);
    sensor_tensions (K, m) [N]: the tensions as a force sensor with a first-order bandwidth of
    time constant sensor_time_constant [s] would report them (= tensions when 0);
    sensor_peak_increase: peak_increase of sensor_tensions (what a measurement shows).
    """

    time: Array
    pose: Array
    twist: Array
    tensions: Array
    stop_time: float
    stop_distance: float
    max_displacement: float
    initial_tensions: Array
    peak_tensions: Array
    peak_increase: float
    slack: bool
    damping_ratio: float
    first_mode_frequency: float
    line_stiffness: Array = field(default_factory=lambda: np.zeros(0))
    sensor_tensions: Array = field(default_factory=lambda: np.zeros((0, 0)))
    sensor_peak_increase: float = float("nan")
    sensor_time_constant: float = 0.0


@dataclass(frozen=True, eq=False)
class StopPlan:
    """An emergency-stop plan from the current state.

    strategy; status (StopStatus); stop_time [s]; stop_distance: travelled path length [m];
    stop_pose (6,); peak_deceleration: max ‖p̈‖ along the stop [m/s²];
    trajectory: the controlled stop (ruckig velocity interface) or None for "immediate";
    sampled: the sampled stop with tension feasibility (None when not checked);
    elastic: the elasto-dynamic prediction (locked motors for "immediate"; motors following the
        controlled stop otherwise, when ``elastic=True`` was asked) or None;
    hold: minimal holding tensions at the stop pose (fully constrained robots, else None);
    scale: for "shortest_feasible", the factor applied to max_jerk (λ_j);
    acceleration_scale: the factor applied to max_acceleration (λ_a);
    optimal: for "optimal", the optimal-control report (solver_status, gap against the ruckig
        family, solve time; :class:`solvers.trajectory.optimal_stop.OptimalStopReport`);
    violations: why the returned plan is not feasible (worst tension sample: margin, time,
        cable; frame-box excursion; a window not met), empty when feasible or not checked;
    window_met: strategy "window": whether the stop ends within the window (None otherwise);
    clearance: with the interference check, the minimum clearance along the stop
        (``solvers.interference.MotionClearance``: status, value, time, pair), else None.
    The worst tension sample itself (time, cable, margin) is ``sampled.worst_time`` /
    ``worst_cable`` / ``min_margin``.
    """

    strategy: StopStrategy
    status: StopStatus
    stop_time: float
    stop_distance: float
    stop_pose: Array
    peak_deceleration: float
    max_jerk: float
    max_acceleration: float
    trajectory: Trajectory | None
    sampled: SampledTrajectory | None
    elastic: ElasticResponse | None
    hold: HoldTensions | None
    scale: float = 1.0
    message: str = ""
    violations: tuple[str, ...] = ()
    window_met: bool | None = None
    acceleration_scale: float = 1.0
    optimal: OptimalStopReport | None = None
    clearance: MotionClearance | None = None
