"""Geometry, wrench matrix and cable lengths.

A pose where an answer is not finite (a cable of zero length has no direction) is a 422
``undefined_result`` naming ``pose`` / ``poses`` (service/errors.py), never NaN or null where
the schema says number."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from fastapi import APIRouter

from api_schemas.kinematics import (
    CableLengthsRequest,
    CableLengthsResponse,
    GeometryResponse,
    PoseRequest,
    SagCheckRequest,
    SagCheckResponse,
    WrenchMatrixResponse,
)
from models.drives import motor_positions
from models.kinematics import cable_geometry, cable_lengths, wrench_from_geometry
from service.convert import NonFinite, numbers, with_own_model
from service.deps import RobotDep, StateDep, requires
from service.errors import UndefinedResult, limit_exceeded
from solvers.tension.linalg import numerical_rank
from solvers.tension.sag import sag_lengths
from solvers.workspace.sag import sag_negligible

#: poses per /cable-lengths request for a robot with catenary cables (each one is a
#: distribution with sag: tens of ms)
MAX_SAG_POSES = 200

router = APIRouter(prefix="/robots/{robot_id}", tags=["kinematics"])


@contextmanager
def _defined(field: str) -> Iterator[None]:
    """:class:`NonFinite` inside -> 422 ``undefined_result`` naming ``field``."""
    try:
        yield
    except NonFinite as exc:
        raise UndefinedResult(
            f"{exc.what} is not defined at this pose (a cable of zero length?)", field
        ) from None


def pose_or_home(rec_pose: list[float] | None, home: np.ndarray) -> np.ndarray:
    return np.asarray(home if rec_pose is None else rec_pose, dtype=float)


@router.post(
    "/geometry",
    dependencies=[requires("kinematics")],
    response_model=GeometryResponse,
    summary="Cable geometry (IGM I/II)",
)
def geometry(body: PoseRequest, rec: RobotDep) -> GeometryResponse:
    robot = rec.robot
    body = with_own_model(body, robot)
    assert body.model is not None
    pose = pose_or_home(body.pose, robot.home_pose)
    g = cable_geometry(robot, pose, body.model)
    with _defined("pose"):
        return GeometryResponse(
            pose=pose.tolist(),
            model=body.model,
            lengths=numbers(g.lengths),
            free_lengths=numbers(g.free_lengths),
            wrap_lengths=numbers(g.wrap_lengths),
            unit_vectors=numbers(g.unit_vectors, "the cable direction"),
            exit_points=numbers(g.exit_points),
            anchors=numbers(g.anchors),
            motor_positions=numbers(motor_positions(robot, g.lengths)),
        )


@router.post(
    "/wrench-matrix",
    dependencies=[requires("kinematics")],
    response_model=WrenchMatrixResponse,
    summary="Wrench matrix W",
)
def wrench_matrix(body: PoseRequest, rec: RobotDep) -> WrenchMatrixResponse:
    robot = rec.robot
    body = with_own_model(body, robot)
    assert body.model is not None
    pose = pose_or_home(body.pose, robot.home_pose)
    W = wrench_from_geometry(cable_geometry(robot, pose, body.model))
    W = robot.rows_of(W, axis=-2)
    with _defined("pose"):
        matrix = numbers(W, "W")
    s = np.linalg.svd(W, compute_uv=False)
    rank = numerical_rank(s)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("1e300")
    return WrenchMatrixResponse(
        pose=pose.tolist(),
        model=body.model,
        matrix=matrix,
        singular_values=s.tolist(),
        rank=rank,
        condition_number=min(cond, 1e300),
    )


@router.post(
    "/cable-lengths",
    dependencies=[requires("kinematics")],
    response_model=CableLengthsResponse,
    summary="Cable lengths and motor angles for a batch of poses",
)
def lengths(body: CableLengthsRequest, rec: RobotDep, state: StateDep) -> CableLengthsResponse:
    if len(body.poses) > state.settings.max_batch_poses:
        raise limit_exceeded(f"at most {state.settings.max_batch_poses} poses per request", "poses")
    robot = rec.robot
    body = with_own_model(body, robot)
    assert body.model is not None
    L = cable_lengths(robot, np.asarray(body.poses, dtype=float), body.model, name="poses")
    with _defined("poses"):
        answer = CableLengthsResponse(
            model=body.model, lengths=numbers(L), motor_positions=numbers(motor_positions(robot, L))
        )
    if robot.sags:
        if len(body.poses) > MAX_SAG_POSES:
            raise limit_exceeded(
                f"at most {MAX_SAG_POSES} poses per request with catenary "
                "cables (a distribution per pose)",
                "poses",
            )
        sag = sag_lengths(
            robot, np.asarray(body.poses, dtype=float), method=body.method, model=body.model
        )
        answer.cable_model = "catenary"
        answer.unstrained_lengths = [
            row.tolist() if np.all(np.isfinite(row)) else None for row in sag.unstrained_lengths
        ]
        answer.statuses = [s.value for s in sag.statuses]
    return answer


@router.post(
    "/sag-check",
    dependencies=[requires("kinematics")],
    response_model=SagCheckResponse,
    summary="Is sag negligible? The straight model against the catenary over poses",
)
def sag_check(body: SagCheckRequest, rec: RobotDep) -> SagCheckResponse:
    """For a robot with catenary cables (linear mass > 0): the worst tension and length error
    of the straight model over the given poses, and the verdict against the tolerances (a
    distribution of each model per pose: at most MAX_SAG_POSES poses)."""
    robot = rec.robot
    if len(body.points) > MAX_SAG_POSES:
        raise limit_exceeded(
            f"at most {MAX_SAG_POSES} poses per request (two distributions per pose)", "points"
        )
    v = sag_negligible(
        robot,
        body.points,
        tension_tolerance=body.tension_tolerance,
        length_tolerance=body.length_tolerance,
        method=body.method,
        model=body.model,
    )

    def opt(a: np.ndarray) -> list[float | None]:
        return [float(x) if np.isfinite(x) else None for x in a]

    return SagCheckResponse(
        negligible=v.negligible,
        reason=v.reason,
        worst_tension_error=float(v.worst_tension) if np.isfinite(v.worst_tension) else None,
        worst_length_error=float(v.worst_length) if np.isfinite(v.worst_length) else None,
        tension_errors=opt(v.tension_error),
        length_errors=opt(v.length_error),
        disagree=[bool(x) for x in v.disagree],
        max_sag_ratio=opt(v.max_sag_ratio),
    )
