"""Jerk-limited trajectories and emergency stops for CDPRs (ruckig; thesis §1.4, ch. 5).

Public API (stable; the service calls these):

    plan_point_to_point(robot, current, target, limits, *, minimum_duration=None) -> Trajectory
        Synchronised 6-DoF jerk-limited motion (ruckig position interface) from any state
        (MotionState(pose, twist, acceleration) or a pose at rest) to rest at ``target``.
    plan_path(robot, path, limits, *, duration=None, stop_at_curvature_jumps=True,
              timing="ruckig", model="II", mass=None) -> Trajectory
        Jerk-limited time scaling of a geometric Path (ruckig on the arc length s); the
        platform follows the path exactly; it stops at corners and curvature jumps.
        timing="time_optimal": the fastest tension-feasible traversal (``optimal_path``).
    sample(robot, trajectory, period=0.002, model="II", feasibility=True, mass=None, *,
           com=None, external=None, friction=True, times=None) -> SampledTrajectory
        Pose, twist, acceleration, jerk, cable lengths/rates, motor positions/velocities,
        cable wrench, tensions + status + margin per sample, feedforward torques (Eq. 4.1+4.3).
    plan_emergency_stop(robot, state, strategy="time_optimal", max_jerk=10.0,
                        max_acceleration=10.0, window=None, *, feasibility=True,
                        period=0.002, model="II", mass=None, elastic=False, ...) -> StopPlan
        strategy: "time_optimal" | "window" | "immediate" | "shortest_feasible" | "optimal"
        ("optimal": the stop as an optimal control problem, ``optimal_stop``; options
        stop_objective, time_weight, max_velocity, intervals; StopPlan.optimal reports it).
    simulate_elastic(robot, pose, twist, initial_tensions, *, command=None, ...) -> ElasticResponse
        Rigid platform on elastic cables (immediate stop with locked motors, or commanded).
    reference_path(name) -> Path       "romp_pick_and_place" | "romp_pick_and_place_one_way"
                                       | "rowc_line";  reference_limits(name) -> (Limits, T)
    parse_gcode(text, *, start=None, rapid_feed=None) -> Path   (G0/G1 X Y Z F, G20/21, G90/91)
    Path building: Line, Arc (Arc.through(start, via, end)), line(...), waypoints(points,
        blend_radius=..., blend="clothoid" | "arc"), ClothoidBlend, Path(segments),
        Path.reversed().
        Orientation along a segment: Line(..., slerp=True), Arc(..., end_orientation=φ1) /
        Arc.through(..., end_orientation=φ1) slerp the orientation uniformly in s;
        rotation(pose, end_orientation) is a pure rotation segment (s = rotation angle).
    stop_model(name) -> StopModel: elastic-stop parameter sets "neutral", "romp_thesis_fit"
        (drive compliance, dead lengths, brake engagement, sensor bandwidth); pass
        plan_emergency_stop(..., stop_model=...).
    Exact checks (``solvers.trajectory.checks``): profile_extrema(profile, duration) ->
        KinematicExtrema (analytic position range, max |v|, |a|, |j|), kinematic_violations(traj),
        check_tensions(robot, traj, ...) -> TensionCheck (worst margin, time, cable over the
        samples, phase boundaries and a ≤ 0.5 ms grid). sample() and plan_emergency_stop() use
        them: SampledTrajectory.worst_time / worst_cable, StopPlan.violations.
    Controlled-stop plans return a CompactPiecewiseJerk (ruckig phase lists; numpy arrays are
        built lazily when sampled).
    Types: Limits (Limits.uniform / Limits.of), MotionState, Trajectory, SampledTrajectory,
        StopPlan, ElasticResponse, HoldTensions; enums TrajectoryStatus, FeasibilityStatus,
        SampleStatus, StopStatus, StopStrategy.

Conventions: pose X = [p, φ] (XYZ Euler, R = Rz·Ry·Rx); ruckig plans on these coordinates, so
angular limits bound the Euler rates φ̇, φ̈, φ⃛; twists handed in/out are v = [ṗ, ω] with
ω = E(φ) φ̇ in F_b. SI units. Invalid requests (NaN, limits ≤ 0, target outside
robot.frame_box, unknown strategy/model) raise models.errors.InvalidInputError with ``field``;
ruckig failures and infeasible tensions are statuses.
"""

from __future__ import annotations

from solvers.trajectory.elastodynamic import STOP_MODELS, stop_model
from solvers.trajectory.elastodynamic import simulate as simulate_elastic
from solvers.trajectory.estop import plan_controlled_stop, plan_emergency_stop
from solvers.trajectory.path import (
    Arc,
    ClothoidBlend,
    Line,
    Path,
    Slerp,
    line,
    parse_gcode,
    plan_path,
    rotation,
    waypoints,
)
from solvers.trajectory.point_to_point import plan_point_to_point
from solvers.trajectory.references import reference_limits, reference_path, romp_points
from solvers.trajectory.sampling import sample
from solvers.trajectory.types import (
    CompactPiecewiseJerk,
    ElasticResponse,
    FeasibilityStatus,
    HoldTensions,
    Limits,
    MotionState,
    PiecewiseJerk,
    SampledTrajectory,
    SampleStatus,
    StopModel,
    StopPlan,
    StopStatus,
    StopStrategy,
    Trajectory,
    TrajectoryStatus,
)

__all__ = [
    "STOP_MODELS",
    "Arc",
    "ClothoidBlend",
    "CompactPiecewiseJerk",
    "ElasticResponse",
    "FeasibilityStatus",
    "HoldTensions",
    "Limits",
    "Line",
    "MotionState",
    "Path",
    "PiecewiseJerk",
    "SampleStatus",
    "SampledTrajectory",
    "Slerp",
    "StopModel",
    "StopPlan",
    "StopStatus",
    "StopStrategy",
    "Trajectory",
    "TrajectoryStatus",
    "line",
    "parse_gcode",
    "plan_controlled_stop",
    "plan_emergency_stop",
    "plan_path",
    "plan_point_to_point",
    "reference_limits",
    "reference_path",
    "romp_points",
    "rotation",
    "sample",
    "simulate_elastic",
    "stop_model",
    "waypoints",
]
