"""The model lifecycle: payload versions, applying calibrations, rollbacks, version diffs and
the active model (service/model_state.py does the work; this module parses and shapes)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Path

from api_schemas.model import (
    ActiveModelOut,
    ApplyCalibrationRequest,
    ApplyCalibrationResponse,
    PayloadOut,
    PayloadSetRequest,
    PayloadVersions,
    RollbackRequest,
    VersionChange,
    VersionDiff,
)
from api_schemas.robots import RobotDetail
from models.payload import payload, payload_from_total
from service.deps import AuthDep, CallerDep, StateDep
from service.errors import not_found
from service.estimation_store import CalibrationStore
from service.model_state import ActiveModel, PayloadRecord
from service.routes.robots import detail

router = APIRouter(prefix="/robots/{robot_id}", tags=["model"])
RobotId = Annotated[str, Path(max_length=64)]


def payload_out(rec: PayloadRecord) -> PayloadOut:
    return PayloadOut.model_validate(rec.as_dict())


def active_out(model: ActiveModel) -> ActiveModelOut:
    platform = model.robot.platform
    return ActiveModelOut(
        tag=model.tag,
        robot_version=model.robot_version,
        payload_version=model.payload_version,
        payload=None if model.payload is None else payload_out(model.payload),
        total_mass=float(platform.mass),
        total_com=np.asarray(platform.com).tolist(),
        geometric_model=model.robot.own_model,
    )


def _who(caller: CallerDep, reason: str) -> dict[str, Any]:
    return {"actor": caller.name, "reason": reason}


@router.get(
    "/model",
    response_model=ActiveModelOut,
    summary="The active model: robot version + payload version that compute answers",
)
def active_model(robot_id: RobotId, state: StateDep) -> ActiveModelOut:
    return active_out(state.models.active(robot_id))


@router.get(
    "/payload",
    response_model=PayloadOut | None,
    summary="The current payload (null: none set, the nominal platform)",
)
def current_payload(robot_id: RobotId, state: StateDep) -> PayloadOut | None:
    state.registry.get(robot_id)
    rec = state.models.current_payload(robot_id)
    return None if rec is None else payload_out(rec)


@router.put(
    "/payload",
    response_model=PayloadOut,
    dependencies=[AuthDep],
    summary="Set the payload (by hand or from an estimate): the next payload version",
)
def set_payload(
    robot_id: RobotId, body: PayloadSetRequest, state: StateDep, caller: CallerDep
) -> PayloadOut:
    prov = _who(caller, body.reason)
    if body.estimate is not None:
        robot = state.registry.get(robot_id).robot
        load = payload_from_total(robot, body.estimate.mass, body.estimate.com)
        prov.update(source="estimate", estimate=body.estimate.model_dump())
    else:
        assert body.mass is not None
        load = payload(body.mass, body.com or (0.0, 0.0, 0.0), body.inertia)
        prov["source"] = "manual"
    rec = state.models.set_payload(robot_id, load, prov, body.expected_version)
    return payload_out(rec)


@router.get(
    "/payload/versions",
    response_model=PayloadVersions,
    summary="Every payload version of the robot (immutable history)",
)
def payload_versions(robot_id: RobotId, state: StateDep) -> PayloadVersions:
    return PayloadVersions(
        versions=[payload_out(r) for r in state.models.payload_versions(robot_id)]
    )


@router.post(
    "/payload/rollback",
    response_model=PayloadOut,
    dependencies=[AuthDep],
    summary="A new payload version equal to an earlier one",
)
def rollback_payload(
    robot_id: RobotId, body: RollbackRequest, state: StateDep, caller: CallerDep
) -> PayloadOut:
    return payload_out(
        state.models.rollback_payload(robot_id, body.to_version, _who(caller, body.reason))
    )


@router.post(
    "/calibrations/{calibration_id}/apply",
    response_model=ApplyCalibrationResponse,
    dependencies=[AuthDep],
    summary="Apply a calibration: the next robot version with its exit points",
)
def apply_calibration(
    robot_id: RobotId,
    calibration_id: Annotated[str, Path(max_length=64)],
    body: ApplyCalibrationRequest,
    state: StateDep,
    caller: CallerDep,
) -> ApplyCalibrationResponse:
    rows = [r for r in CalibrationStore(state.db).of_robot(robot_id) if r.id == calibration_id]
    if not rows:
        state.registry.get(robot_id)  # 404 for the robot first
        raise not_found(
            f"robot '{robot_id}' has no calibration '{calibration_id}'", "calibration_id"
        )
    row = rows[0]
    new, changes = state.models.apply_calibration(
        robot_id,
        row.result,
        row.id,
        row.robot_version,
        allow_not_converged=body.allow_not_converged,
        allow_poorly_determined=body.allow_poorly_determined,
        allow_version_change=body.allow_version_change,
        provenance=_who(caller, body.reason),
    )
    return ApplyCalibrationResponse(
        robot=detail(new), changes=[VersionChange.model_validate(c) for c in changes]
    )


@router.post(
    "/rollback",
    response_model=RobotDetail,
    dependencies=[AuthDep],
    summary="A new robot version equal to an earlier one",
)
def rollback_robot(
    robot_id: RobotId, body: RollbackRequest, state: StateDep, caller: CallerDep
) -> RobotDetail:
    return detail(state.models.rollback_robot(robot_id, body.to_version, _who(caller, body.reason)))


@router.get(
    "/versions/{a}/diff/{b}",
    response_model=VersionDiff,
    summary="What changed between two robot versions (lengths also in mm)",
)
def diff(
    robot_id: RobotId, a: Annotated[int, Path(ge=1)], b: Annotated[int, Path(ge=1)], state: StateDep
) -> VersionDiff:
    changes = state.models.diff(robot_id, a, b)
    return VersionDiff(
        robot_id=robot_id,
        from_version=a,
        to_version=b,
        changes=[VersionChange.model_validate(c) for c in changes],
    )
