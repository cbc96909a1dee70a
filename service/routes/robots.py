"""Robot registry endpoints."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, Header, Query, Request, Response, status

from api_schemas.errors import ErrorCode
from api_schemas.paths import API_PREFIX
from api_schemas.robots import (
    Deleted,
    RobotCapability,
    RobotCreateRequest,
    RobotDefinitionUpload,
    RobotDetail,
    RobotList,
    RobotSummary,
    RobotUpdateRequest,
    RobotVersions,
)
from models.definition import check_document, load_document
from models.errors import DefinitionError
from models.robot import Robot
from service.deps import AuthDep, StateDep, get_caller
from service.errors import ServiceError
from service.registry import RobotRecord
from solvers.capabilities import capabilities_of, method_refusal, stream_method_refusal
from solvers.tension.result import Method
from solvers.tension.sag import REFUSED as SAG_REFUSED

router = APIRouter(prefix="/robots", tags=["robots"])


def summary(rec: RobotRecord) -> RobotSummary:
    r = rec.robot
    return RobotSummary(
        id=rec.id,
        name=r.name,
        version=rec.version,
        kind=r.kind,
        dof=r.dof,
        motion=r.motion,
        cable_model="catenary" if r.sags else "straight",
        cables=r.m,
        redundancy=r.redundancy,
        preset=rec.preset,
        created_at=rec.created_at,
        provenance=rec.provenance,
        warnings=list(r.warnings),
    )


def detail(rec: RobotRecord) -> RobotDetail:
    r = rec.robot
    return RobotDetail(
        **summary(rec).model_dump(),
        definition=rec.definition,
        home_pose=np.asarray(r.home_pose).tolist(),
        reference_poses={k: np.asarray(v).tolist() for k, v in r.reference_poses.items()},
        capabilities=[
            RobotCapability(
                capability=v.key,
                surfaces=list(v.surfaces),
                served=v.served,
                reason=v.reason,
                methods=_methods(v.key, r),
            )
            for v in capabilities_of(r)
        ],
    )


def _methods(key: str, r: Robot) -> list[str] | None:
    """The methods ``distribute`` (or the stream) serves for ``r``: the capability table's
    method rules, and for catenary cables the sagging statics' refusals; None for the other
    capabilities."""
    if key not in ("distribute", "stream"):
        return None
    rule = method_refusal if key == "distribute" else stream_method_refusal
    return [
        m.value
        for m in Method
        if rule(m.value, r.motion, r.redundancy) is None and not (r.sags and m in SAG_REFUSED)
    ]


def _definition(body: RobotDefinitionUpload) -> dict[str, Any]:
    """The uploaded mapping: plain, bounded JSON data (YAML without aliases, dates as strings;
    models.definition.load_document), so it stores as JSON and never expands in memory."""
    if body.definition is not None:
        check_document(body.definition)
        return body.definition
    assert body.text is not None
    try:
        data = load_document(body.text, body.format)
    except DefinitionError as exc:
        if exc.field == "<document>":
            raise DefinitionError(exc.message, field="text") from exc
        raise
    if not isinstance(data, dict):
        raise DefinitionError("a robot definition must be a mapping", field="text")
    return data


def _provenance(request: Request, source: str) -> dict[str, Any]:

    client = request.client.host if request.client else None
    return {
        "source": source,
        "actor": get_caller(request).name,
        "client": client,
        "user_agent": request.headers.get("user-agent", "")[:200],
    }


def _if_match(value: str | None) -> int | None:
    if value is None:
        return None
    raw = value.strip().removeprefix("W/").strip('"')
    try:
        return int(raw)
    except ValueError:
        raise ServiceError(
            ErrorCode.INVALID_INPUT, "If-Match must be a version number ETag", "If-Match"
        ) from None


@router.get("", response_model=RobotList, summary="List robots (presets first)")
def list_robots(state: StateDep) -> RobotList:
    return RobotList(robots=[summary(r) for r in state.registry.list()])


@router.post(
    "",
    response_model=RobotDetail,
    status_code=status.HTTP_201_CREATED,
    dependencies=[AuthDep],
    summary="Upload a robot definition (JSON or YAML)",
)
def create_robot(
    body: RobotCreateRequest, request: Request, response: Response, state: StateDep
) -> RobotDetail:
    rec = state.registry.create(_definition(body), body.id, _provenance(request, "upload"))
    response.headers["ETag"] = f'"{rec.version}"'
    response.headers["Location"] = f"{API_PREFIX}/robots/{rec.id}"
    return detail(rec)


@router.get("/{robot_id}", response_model=RobotDetail, summary="Robot definition and summary")
def get_robot(
    robot_id: str,
    state: StateDep,
    response: Response,
    version: Annotated[int | None, Query(ge=1)] = None,
) -> RobotDetail:
    rec = state.registry.get(robot_id, version)
    response.headers["ETag"] = f'"{rec.version}"'
    return detail(rec)


@router.get("/{robot_id}/versions", response_model=RobotVersions, summary="All stored versions")
def robot_versions(robot_id: str, state: StateDep) -> RobotVersions:
    records = state.registry.versions(robot_id)
    return RobotVersions(id=robot_id, versions=[summary(r) for r in records])


@router.put(
    "/{robot_id}",
    response_model=RobotDetail,
    dependencies=[AuthDep],
    summary="Store a new version (409 on version conflict; If-Match or expected_version)",
)
def update_robot(
    robot_id: str,
    body: RobotUpdateRequest,
    request: Request,
    response: Response,
    state: StateDep,
    if_match: Annotated[str | None, Header(alias="If-Match")] = None,
) -> RobotDetail:
    expected = body.expected_version if body.expected_version is not None else _if_match(if_match)
    rec = state.registry.update(
        robot_id, _definition(body), expected, _provenance(request, "update")
    )
    response.headers["ETag"] = f'"{rec.version}"'
    return detail(rec)


@router.delete(
    "/{robot_id}",
    response_model=Deleted,
    dependencies=[AuthDep],
    summary="Delete a robot and all its versions (presets: 403)",
)
def delete_robot(
    robot_id: str, state: StateDep, if_match: Annotated[str | None, Header(alias="If-Match")] = None
) -> Deleted:
    state.registry.delete(robot_id, _if_match(if_match))
    state.models.forget(robot_id)  # its payloads go with it (a new robot of that id starts bare)
    return Deleted(id=robot_id)
