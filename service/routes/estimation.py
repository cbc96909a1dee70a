"""Payload estimation (one-shot; streaming sessions persisted in SQLite), forward kinematics,
self-calibration (job; results persisted).

A streaming session belongs to the caller that opened it (its owner key,
service/security/callers.py: a
named token's id): only the owner and ``admin`` see it, add samples to it or delete it; anyone
else is answered 404, as for a session that does not exist. Sessions are kept by age and count
(``CDPR_SESSION_RETENTION_MAX_AGE_S`` since the last update, ``…_MAX_COUNT``; checked at every
session opened and by the retention sweeper)."""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from fastapi import APIRouter, Request, status

from api_schemas.estimation import (
    CalibrationList,
    CalibrationOut,
    CalibrationRecord,
    CalibrationRequest,
    ForwardKinematicsRequest,
    ForwardKinematicsResponse,
    PayloadRequest,
    PayloadResponse,
    SessionCreateRequest,
    SessionInfo,
    SessionSample,
    SessionUpdateRequest,
)
from api_schemas.jobs import JobInfo
from api_schemas.robots import Deleted
from models.errors import CdprError, InvalidInputError
from models.forward_kinematics import FkStatus
from models.forward_kinematics_sag import forward_kinematics_sag
from models.robot import Robot
from service.convert import jsonable, with_own_model
from service.deps import AuthDep, CallerDep, RobotDep, StateDep, requires
from service.errors import not_found
from service.estimation_store import (
    CalibrationStore,
    EstimationStore,
    SessionRetention,
    SessionRow,
)
from service.jobs.functions import calibration_job
from service.security.callers import caller_id, may_access, owner_key
from service.security.tokens import Identity
from service.state import AppState
from solvers.estimation import (
    ForwardKinematics,
    RecursivePayloadEstimator,
    estimate_payload,
    tensions_from_torques,
)
from solvers.estimation.payload.reduced import ReducedPayloadEstimate, estimate_payload_reduced

router = APIRouter(tags=["estimation"])
log = logging.getLogger("cdpr.estimation")


def _fin(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def payload_response(e: Any) -> PayloadResponse:
    return PayloadResponse(
        mass=float(e.mass) if math.isfinite(e.mass) else 0.0,
        com=jsonable(e.com),
        std_mass=_fin(e.std_mass),
        std_com=jsonable(e.std_com),
        observable=[bool(x) for x in e.observable],
        com_status=[getattr(s, "value", str(s)) for s in e.com_status],
        status=e.status.value,
        residual=_fin(e.residual),
        sigma=_fin(e.sigma),
        samples=float(e.samples),
    )


def reduced_response(e: ReducedPayloadEstimate) -> PayloadResponse:
    """A 3-DoF estimate on the wire: the CoM components a robot cannot identify are null,
    with status ``unobservable``; a planar robot's J about P is ``inertia_normal``."""
    obs = [bool(x) for x in e.com_observable]
    return PayloadResponse(
        mass=float(e.mass) if math.isfinite(e.mass) else 0.0,
        com=list(e.com),
        std_mass=_fin(e.std_mass),
        std_com=[None if v is None else _fin(v) for v in e.std_com],
        observable=obs,
        com_status=[s.value for s in e.com_status],
        status=e.status.value,
        residual=_fin(e.residual),
        sigma=_fin(e.sigma),
        samples=float(e.samples),
        parameters=list(e.parameters),
        parameter_observable=[bool(x) for x in e.observable],
        inertia_normal=None if e.inertia_normal is None else _fin(e.inertia_normal),
        std_inertia_normal=(None if e.std_inertia_normal is None else _fin(e.std_inertia_normal)),
    )


def _matrix(rows: list[list[float]] | None, n: int, m: int, name: str) -> np.ndarray | None:
    if rows is None:
        return None
    if len(rows) != n or any(len(r) != m for r in rows):
        raise InvalidInputError(f"expected ({n}, {m}) values", field=name)
    arr = np.asarray(rows, dtype=float)
    if arr.shape != (n, m):
        raise InvalidInputError(f"expected ({n}, {m}), got {arr.shape}", field=name)
    return arr


@router.post(
    "/robots/{robot_id}/estimation/payload",
    dependencies=[requires("payload_estimation")],
    response_model=PayloadResponse,
    summary="Payload mass and CoM from tensions (or motor torques minus friction)",
)
def payload(body: PayloadRequest, rec: RobotDep) -> PayloadResponse:
    robot = rec.robot
    n, m = len(body.poses), robot.m
    if (body.tensions is None) == (body.torques is None):
        raise InvalidInputError("give exactly one of tensions or torques", field="tensions")
    t = _matrix(body.tensions, n, m, "tensions")
    if t is None:
        tau = _matrix(body.torques, n, m, "torques")
        assert tau is not None
        rates = _matrix(body.cable_rates, n, m, "cable_rates")
        t = tensions_from_torques(robot, tau, rates, friction=body.friction)
    acc = None if body.accelerations is None else _matrix(body.accelerations, n, 6, "accelerations")
    if robot.dof == 3:  # point mass, planar: their own regression (no CoM box bounds)
        return reduced_response(
            estimate_payload_reduced(
                robot,
                np.asarray(body.poses, dtype=float),
                t,
                model=body.model or robot.own_model,
                accelerations=acc,
                tension_std=body.tension_std,
                tension_at=body.tension_at or "exit",
            )
        )
    e = estimate_payload(
        robot,
        np.asarray(body.poses, dtype=float),
        t,
        model=body.model or robot.own_model,
        accelerations=acc,
        bounds=body.bounds,
        tension_std=body.tension_std,
        tension_at=body.tension_at or "exit",
    )
    return payload_response(e)


# -- streaming sessions --------------------------------------------------------------------
@dataclass
class LiveSession:
    """A session's estimator in memory, and the stored samples its replay had to skip."""

    estimator: RecursivePayloadEstimator
    skipped: list[int] = field(default_factory=list)  # seq of stored samples not absorbed


def _absorb(est: RecursivePayloadEstimator, sample: SessionSample) -> Any | None:
    """The estimate after ``sample``, or None when the estimator cannot absorb it (a solver
    failure or an input error inside it, or a non-finite estimate afterwards)."""
    try:
        e = est.update(sample.pose, sample.tensions, sample.acceleration)
    except (CdprError, ValueError, ArithmeticError, np.linalg.LinAlgError, RuntimeError):
        return None
    if e.samples and not math.isfinite(e.mass) and e.status.value != "no_data":
        return None
    return e


def _replay(robot: Any, row: SessionRow, stored: Iterator[tuple[int, str]]) -> LiveSession:
    """Rebuild a session's estimator from its stored samples. A sample that is invalid today
    (schema limits) or that the estimator cannot absorb is skipped and reported, never fatal:
    the estimator is then rebuilt from the samples absorbed so far (its state may be spoiled)."""

    def fresh() -> RecursivePayloadEstimator:
        return RecursivePayloadEstimator(robot, **row.config)

    live = LiveSession(fresh())
    absorbed: list[SessionSample] = []
    for seq, text in stored:
        try:
            sample = SessionSample.model_validate(json.loads(text))
        except (ValueError, TypeError):
            live.skipped.append(seq)
            continue
        if len(sample.tensions) != robot.m or _absorb(live.estimator, sample) is None:
            live.skipped.append(seq)
            live.estimator = fresh()
            for s in absorbed:
                live.estimator.update(s.pose, s.tensions, s.acceleration)
            continue
        absorbed.append(sample)
    if live.skipped:
        log.warning(
            "estimation session replay skipped stored samples",
            extra={"session_id": row.id, "skipped": live.skipped[:20]},
        )
    return live


def expire_sessions(state: AppState) -> int:
    """Delete the sessions the retention settings drop (stored and in memory); how many."""
    s = state.settings
    ids = EstimationStore(state.db).expired(
        SessionRetention(s.session_retention_max_count, s.session_retention_max_age_s)
    )
    with state.sessions_lock:
        for sid in ids:
            state.sessions.pop(sid, None)
    if ids:
        log.info("estimation session retention", extra={"deleted": len(ids)})
    return len(ids)


def _owned(state: AppState, session_id: str, caller: Identity) -> SessionRow:
    """The session's row; 404 when there is none or ``caller`` may not see it."""
    row = EstimationStore(state.db).get(session_id)
    if row is None or not may_access(row.owner, caller):
        raise not_found(f"unknown estimation session '{session_id}'", "session_id")
    return row


def _live(state: AppState, session_id: str, caller: Identity) -> tuple[SessionRow, LiveSession]:
    """(row, live session) of a session ``caller`` may use: the one in memory, rebuilt from
    the stored samples after a restart."""
    store = EstimationStore(state.db)
    row = _owned(state, session_id, caller)
    with state.sessions_lock:
        live = state.sessions.get(session_id)
    if live is None:
        robot = state.registry.get(row.robot_id, row.robot_version).robot
        live = _replay(robot, row, store.samples(session_id))
        with state.sessions_lock:
            live = state.sessions.setdefault(session_id, live)
    return row, live


def _session_info(
    row: SessionRow,
    live: LiveSession | None,
    estimate: PayloadResponse | None,
    samples: int | None = None,
    updated: str | None = None,
) -> SessionInfo:
    return SessionInfo(
        id=row.id,
        robot_id=row.robot_id,
        robot_version=row.robot_version,
        created_at=row.created_at,
        updated_at=updated or row.updated_at,
        samples=row.samples if samples is None else samples,
        config=row.config,
        estimate=estimate,
        skipped_samples=list(live.skipped) if live is not None else [],
    )


@router.post(
    "/robots/{robot_id}/estimation/sessions",
    response_model=SessionInfo,
    status_code=status.HTTP_201_CREATED,
    dependencies=[AuthDep, requires("payload_sessions")],
    summary="Open a streaming payload-estimation session (recursive, with forgetting)",
)
def create_session(
    body: SessionCreateRequest, rec: RobotDep, state: StateDep, caller: CallerDep, request: Request
) -> SessionInfo:
    config = with_own_model(body, rec.robot).model_dump()
    if config.get("tension_at") is None:  # stored only when given (older configs lack it)
        config.pop("tension_at", None)
    est = RecursivePayloadEstimator(rec.robot, **config)  # validates the options
    host = request.client.host if request.client else "-"
    row = EstimationStore(state.db).create(rec.id, rec.version, config, owner_key(caller, host))
    expire_sessions(state)
    live = LiveSession(est)
    with state.sessions_lock:
        state.sessions[row.id] = live
    return _session_info(row, live, None)


@router.post(
    "/estimation/sessions/{session_id}/samples",
    response_model=SessionInfo,
    dependencies=[AuthDep],
    summary="Add samples to a session; returns the estimate",
)
def add_samples(
    session_id: str, body: SessionUpdateRequest, state: StateDep, caller: CallerDep
) -> SessionInfo:
    """Samples are validated (schema limits, m tensions) before any is absorbed or stored; a
    sample the estimator cannot absorb is refused with 422 naming it, and the batch is not
    stored (the session keeps its state)."""
    row, live = _live(state, session_id, caller)
    m = live.estimator.robot.m
    for k, s in enumerate(body.samples):
        if len(s.tensions) != m:
            raise InvalidInputError(f"expected {m} tensions", field=f"samples[{k}].tensions")
    estimate = None
    with state.sessions_lock:  # one writer per session at a time
        for k, s in enumerate(body.samples):
            estimate = _absorb(live.estimator, s)
            if estimate is None:  # forget the spoiled state: the next access replays the DB
                state.sessions.pop(session_id, None)
                raise InvalidInputError(
                    "the estimator cannot absorb this sample", field=f"samples[{k}]"
                )
        total, now = EstimationStore(state.db).append(
            session_id, [s.model_dump(exclude_none=True) for s in body.samples]
        )
    assert estimate is not None
    return _session_info(row, live, payload_response(estimate), total, now)


@router.get(
    "/estimation/sessions/{session_id}",
    response_model=SessionInfo,
    dependencies=[AuthDep],
    summary="Session state and current estimate (skipped_samples: stored samples the "
    "replay could not absorb)",
)
def get_session(session_id: str, state: StateDep, caller: CallerDep) -> SessionInfo:
    row, live = _live(state, session_id, caller)
    estimate = payload_response(live.estimator.estimate()) if row.samples else None
    return _session_info(row, live, estimate)


@router.delete(
    "/estimation/sessions/{session_id}",
    response_model=Deleted,
    dependencies=[AuthDep],
    summary="Close and delete a session",
)
def delete_session(session_id: str, state: StateDep, caller: CallerDep) -> Deleted:
    _owned(state, session_id, caller)
    if not EstimationStore(state.db).delete(session_id):
        raise not_found(f"unknown estimation session '{session_id}'", "session_id")
    with state.sessions_lock:
        state.sessions.pop(session_id, None)
    return Deleted(id=session_id)


# -- forward kinematics --------------------------------------------------------------------
@router.post(
    "/robots/{robot_id}/forward-kinematics",
    dependencies=[requires("forward_kinematics")],
    response_model=ForwardKinematicsResponse,
    summary="Pose from measured cable lengths (NLLS on the loop closure)",
)
def forward_kinematics(body: ForwardKinematicsRequest, rec: RobotDep) -> ForwardKinematicsResponse:
    robot = rec.robot
    if len(body.lengths) != robot.m:
        raise InvalidInputError(f"expected {robot.m} lengths", field="lengths")
    if robot.sags:
        return _forward_kinematics_sag(body, robot)
    fk = ForwardKinematics(robot, body.model or robot.own_model, body.elastic)
    r = fk.solve(body.lengths, body.guess, body.tensions)
    pose = None if r.pose is None else jsonable(r.pose)
    if pose is not None and any(p is None for p in pose):
        pose = None
    return ForwardKinematicsResponse(
        pose=pose, status=r.status.value, residual=_fin(r.residual), iterations=int(r.iterations)
    )


def _forward_kinematics_sag(
    body: ForwardKinematicsRequest, robot: Robot
) -> ForwardKinematicsResponse:
    """The pose of a catenary robot from its cables' unstrained total lengths
    (models.forward_kinematics_sag); elasticity is in the catenaries, so measured tensions
    are not taken."""
    if body.tensions is not None or body.elastic:
        raise InvalidInputError(
            "catenary cables are elastic already: give the unstrained lengths only",
            field="tensions" if body.tensions is not None else "elastic",
        )
    r = forward_kinematics_sag(robot, body.lengths, body.guess, model=body.model or robot.own_model)
    pose = jsonable(r.pose) if r.status is not FkStatus.DIVERGED else None
    if pose is not None and any(p is None for p in pose):
        pose = None
    return ForwardKinematicsResponse(
        pose=pose,
        status=r.status.value,
        residual=_fin(r.residual),
        iterations=int(r.iterations),
        cable_model="catenary",
        anchor_tensions=jsonable(r.anchor_tensions),
        sag_ratio=jsonable(r.sag_ratio),
    )


# -- self-calibration ------------------------------------------------------------------------
@router.post(
    "/robots/{robot_id}/calibration/jobs",
    response_model=JobInfo,
    status_code=status.HTTP_202_ACCEPTED,
    dependencies=[AuthDep, requires("calibration")],
    summary="Self-calibration (M1/M2/M3) as a job; the result is stored",
)
def calibration(body: CalibrationRequest, rec: RobotDep, state: StateDep, http: Request) -> JobInfo:
    if (body.data is None) == (body.simulate is None):
        raise InvalidInputError("give exactly one of data or simulate", field="data")
    if rec.robot.sags and body.simulate is not None:
        raise InvalidInputError(
            "simulate runs the thesis experiment with straight cables: give the data of a "
            "robot with catenary cables (encoder lengths and exit tensions)",
            field="simulate",
        )
    if rec.robot.sags and body.data is not None and body.data.tensions is None:
        raise InvalidInputError(
            "catenary cables: the tensions are required (the catenaries are solved from them)",
            field="data.tensions",
        )
    if body.data is not None:
        n, m = len(body.data.pose_guesses), rec.robot.m
        _matrix(body.data.delta_lengths, n, m, "data.delta_lengths")
        _matrix(body.data.tensions, n, m, "data.tensions")
        if len(body.data.initial_lengths_guess) != m:
            raise InvalidInputError(f"expected {m} values", field="data.initial_lengths_guess")
        if body.data.exit_points_guess is not None and len(body.data.exit_points_guess) != m:
            raise InvalidInputError(f"expected ({m}, 3)", field="data.exit_points_guess")
    request = body.model_dump(mode="json")

    def store(job_id: str, result: dict[str, Any]) -> None:
        CalibrationStore(state.db).add(rec.id, rec.version, job_id, result)

    return state.jobs.submit(
        "calibration",
        rec.id,
        calibration_job,
        {"robot": rec.robot, "request": request},
        {"robot_version": rec.version, **request},
        on_success=store,
        caller=caller_id(http),
    )


@router.get(
    "/robots/{robot_id}/calibrations",
    response_model=CalibrationList,
    summary="Stored calibration results of a robot",
)
def calibrations(rec: RobotDep, state: StateDep) -> CalibrationList:
    return CalibrationList(
        calibrations=[
            CalibrationRecord(
                id=r.id,
                robot_id=r.robot_id,
                robot_version=r.robot_version,
                job_id=r.job_id,
                created_at=r.created_at,
                result=CalibrationOut.model_validate(r.result),
            )
            for r in CalibrationStore(state.db).of_robot(rec.id)
        ]
    )
