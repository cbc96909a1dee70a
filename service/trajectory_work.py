"""Trajectory work shared by the synchronous routes and the trajectory jobs: wire request ->
planned trajectory -> sampled answer, with the sample-count limit and a cost estimate.

Sampling dominates (≈ 70 µs per sample with the tension scan, 8 cables): a synchronous request
is sized before it runs: its path segments against ``CDPR_MAX_SYNC_PATH_SEGMENTS`` (413, before
planning: an 8,000-line G-code took 53 s to plan with a target duration), its samples against
``CDPR_MAX_TRAJECTORY_SAMPLES`` (413) and its estimated sampling time against
``CDPR_SYNC_BUDGET_S`` (503 before any sampling; the rate is learnt from the requests served,
service/jobs/cost.py). Jobs allow ``JOB_SAMPLES_FACTOR`` times more samples and any path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from api_schemas.interference import MotionClearanceOut
from api_schemas.trajectory import (
    LimitsIn,
    MotionStateIn,
    PathRequest,
    PointToPointRequest,
    Samples,
    SamplingOptions,
    TrajectoryResponse,
)
from models.errors import InvalidInputError
from models.robot import Robot
from service.convert import jsonable
from solvers import trajectory as tr
from solvers.interference import motion_clearance

JOB_SAMPLES_FACTOR = 10
SAMPLE_COST_KIND = "trajectory"  # CostModel kind: seconds per sample


def limits_of(lim: LimitsIn) -> tr.Limits:
    return tr.Limits.of(lim.max_velocity, lim.max_acceleration, lim.max_jerk)


def state_of(s: MotionStateIn) -> tr.MotionState:
    z = np.zeros(6)
    return tr.MotionState(
        pose=np.asarray(s.pose, dtype=float),
        twist=z if s.twist is None else np.asarray(s.twist, dtype=float),
        acceleration=z if s.acceleration is None else np.asarray(s.acceleration, dtype=float),
    )


def fin(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def samples_out(s: Any, k: int) -> Samples:
    sl = slice(None, None, k)

    def mat(a: Any) -> Any:
        return jsonable(np.asarray(a)[sl])

    return Samples(
        time=mat(s.time),
        pose=mat(s.pose),
        twist=mat(s.twist),
        acceleration=mat(s.acceleration),
        cable_lengths=mat(s.cable_lengths),
        cable_rates=mat(s.cable_rates),
        motor_positions=mat(s.motor_positions),
        motor_velocities=mat(s.motor_velocities),
        feedforward_torques=mat(s.feedforward_torques),
        tensions=mat(s.tensions),
        sample_status=[int(v) for v in np.asarray(s.sample_status)[sl]],
        margins=mat(s.margins),
    )


def sample_count(traj: Any, opt: SamplingOptions) -> int:
    """Samples ``tr.sample`` will produce for a planned trajectory (0 when it failed)."""
    if not traj.ok or not math.isfinite(traj.duration):
        return 0
    return int(math.floor(traj.duration / opt.period + 1e-9)) + 2


def unsampled(traj: Any) -> TrajectoryResponse:
    """The answer for a trajectory that could not be planned (nothing to sample)."""
    return TrajectoryResponse(
        status=traj.status.value,
        kind=traj.kind,
        duration=fin(traj.duration) or 0.0,
        message=traj.message,
        n_samples=0,
        feasibility="not_checked",
        first_infeasible=-1,
        min_margin=None,
    )


def sampled_response(robot: Robot, traj: Any, opt: SamplingOptions) -> TrajectoryResponse:
    """Sample a planned trajectory and shape the answer (check the size first)."""
    if sample_count(traj, opt) == 0:
        return unsampled(traj)
    s = tr.sample(
        robot,
        traj,
        opt.period,
        opt.model,
        opt.feasibility,
        opt.mass,
        external=opt.external_wrench,
        friction=opt.friction,
        tension_method=opt.tension_method,
    )
    clearance = None
    if opt.interference:
        clearance = clearance_out(
            motion_clearance(
                robot,
                traj,
                margin=opt.interference_margin,
                model=opt.model if robot.has_pulleys else "I",
                minimum=False,
            )
        )
    return TrajectoryResponse(
        status=traj.status.value,
        kind=traj.kind,
        duration=float(traj.duration),
        message=traj.message,
        n_samples=int(s.n),
        feasibility=s.feasibility.value,
        first_infeasible=int(s.first_infeasible),
        min_margin=fin(s.min_margin),
        clearance=clearance,
        samples=samples_out(s, opt.decimate) if opt.include_samples else None,
    )


def clearance_out(mc: Any) -> MotionClearanceOut | None:
    """A MotionClearance (``solvers.interference``) on the wire (None when not checked)."""
    if mc is None:
        return None
    return MotionClearanceOut(
        status=mc.status.value,
        margin=float(mc.margin),
        min_clearance=fin(mc.min_clearance),
        lower_bound=fin(mc.lower_bound),
        time=float(mc.time),
        pair=None if mc.pair is None else mc.pair.label,
        evaluations=int(mc.evaluations),
    )


def build_path(body: PathRequest) -> tuple[Any, tr.Limits | None, float | None]:
    given = [x is not None for x in (body.segments, body.waypoints, body.gcode, body.reference)]
    if sum(given) != 1:
        raise InvalidInputError(
            "give exactly one of segments, waypoints, gcode, reference", field="segments"
        )
    limits = None if body.limits is None else limits_of(body.limits)
    duration = body.duration
    if body.reference is not None:
        ref_limits, ref_duration = tr.reference_limits(body.reference)
        return (
            tr.reference_path(body.reference),
            limits or ref_limits,
            duration if duration is not None else ref_duration,
        )
    if body.gcode is not None:
        path = tr.parse_gcode(body.gcode, start=body.start)
    elif body.waypoints is not None:
        path = tr.waypoints(np.asarray(body.waypoints), blend_radius=body.blend_radius)
    else:
        assert body.segments is not None
        segs: list[Any] = []
        for seg in body.segments:
            if seg.type == "line":
                segs.append(tr.line(seg.start, seg.end, seg.feed))
            else:
                segs.append(tr.Arc.through(seg.start, seg.via, seg.end))
        path = tr.Path(tuple(segs))
    return path, limits, duration


def plan(
    robot: Robot,
    kind: str,
    body: PointToPointRequest | PathRequest,
    max_segments: int | None = None,
    job_route: str = "",
) -> Any:
    """The planned trajectory of a point-to-point (``kind`` 'point_to_point') or path request.

    ``max_segments``: refuse (413) a path of more segments before planning it (planning costs
    ~1 ms per segment, ~7 ms with a target ``duration``)."""
    if kind == "point_to_point":
        assert isinstance(body, PointToPointRequest)
        return tr.plan_point_to_point(
            robot,
            state_of(body.current),
            np.asarray(body.target),
            limits_of(body.limits),
            minimum_duration=body.minimum_duration,
        )
    assert isinstance(body, PathRequest)
    path, limits, duration = build_path(body)
    if max_segments is not None and len(path.segments) > max_segments:
        from service.errors import limit_exceeded  # noqa: PLC0415 - loads fastapi, starlette on first use

        fld = "gcode" if body.gcode is not None else "segments"
        raise limit_exceeded(
            f"{len(path.segments)} path segments > CDPR_MAX_SYNC_PATH_SEGMENTS "
            f"= {max_segments} for a synchronous request: submit a job "
            f"({job_route})",
            fld,
        )
    if limits is None:
        raise InvalidInputError("required for a path that is not a reference", field="limits")
    return tr.plan_path(
        robot,
        path,
        limits,
        duration=duration,
        timing=body.timing,
        model=body.sampling.model,
        mass=body.sampling.mass,
    )


def trajectory_job(payload: dict[str, Any], reporter: Any) -> dict[str, Any]:
    """Job function: plan and sample (``payload``: robot, kind, request, max_samples)."""
    kind = payload["kind"]
    model = PointToPointRequest if kind == "point_to_point" else PathRequest
    body = model.model_validate(payload["request"])
    robot = payload["robot"]
    traj = plan(robot, kind, body)
    reporter.progress(0.1)
    reporter.check()
    n = sample_count(traj, body.sampling)
    if n > payload["max_samples"]:
        raise InvalidInputError(
            f"{n} samples > {payload['max_samples']} for a trajectory job: raise sampling.period",
            field="sampling.period",
        )
    out = sampled_response(robot, traj, body.sampling)
    return out.model_dump(mode="json")
