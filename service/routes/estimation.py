"""Payload estimation (one-shot; streaming sessions persisted in SQLite), forward kinematics,
self-calibration (job; results persisted)."""

from __future__ import annotations

import json
import math
import uuid
from typing import Any

import numpy as np
from fastapi import APIRouter, status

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
    SessionUpdateRequest,
)
from api_schemas.jobs import JobInfo
from api_schemas.robots import Deleted
from models.errors import InvalidInputError
from service.convert import jsonable
from service.db import utcnow
from service.deps import AuthDep, RobotDep, StateDep
from service.errors import not_found
from service.jobfns import calibration_job
from service.state import AppState
from solvers.estimation import (
    ForwardKinematics,
    RecursivePayloadEstimator,
    estimate_payload,
    tensions_from_torques,
)

router = APIRouter(tags=["estimation"])


def _fin(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def payload_response(e: Any) -> PayloadResponse:
    return PayloadResponse(
        mass=float(e.mass) if math.isfinite(e.mass) else 0.0, com=jsonable(e.com),
        std_mass=_fin(e.std_mass), std_com=jsonable(e.std_com),
        observable=[bool(x) for x in e.observable],
        com_status=[getattr(s, "value", str(s)) for s in e.com_status], status=e.status.value,
        residual=_fin(e.residual), sigma=_fin(e.sigma), samples=float(e.samples))


def _matrix(rows: list[list[float]] | None, n: int, m: int, name: str) -> np.ndarray | None:
    if rows is None:
        return None
    if len(rows) != n or any(len(r) != m for r in rows):
        raise InvalidInputError(f"expected ({n}, {m}) values", field=name)
    arr = np.asarray(rows, dtype=float)
    if arr.shape != (n, m):
        raise InvalidInputError(f"expected ({n}, {m}), got {arr.shape}", field=name)
    return arr


@router.post("/robots/{robot_id}/estimation/payload", response_model=PayloadResponse,
             summary="Payload mass and CoM from tensions (or motor torques minus friction)")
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
    acc = None if body.accelerations is None else _matrix(body.accelerations, n, 6,
                                                          "accelerations")
    e = estimate_payload(robot, np.asarray(body.poses, dtype=float), t, model=body.model,
                         accelerations=acc, bounds=body.bounds, tension_std=body.tension_std)
    return payload_response(e)


# -- streaming sessions --------------------------------------------------------------------
def _estimator(state: AppState, session_id: str) -> tuple[Any, Any]:
    """(row, estimator): the live estimator, rebuilt from the stored samples after a restart."""
    rows = state.db.query("SELECT * FROM estimation_sessions WHERE id = ?", (session_id,))
    if not rows:
        raise not_found(f"unknown estimation session '{session_id}'", "session_id")
    row = rows[0]
    with state.sessions_lock:
        est = state.sessions.get(session_id)
    if est is None:
        robot = state.registry.get(row["robot_id"], int(row["robot_version"])).robot
        est = RecursivePayloadEstimator(robot, **json.loads(row["config"]))
        for s in state.db.query("SELECT sample FROM estimation_samples WHERE session_id = ? "
                                "ORDER BY seq", (session_id,)):
            d = json.loads(s["sample"])
            est.update(d["pose"], d["tensions"], d.get("acceleration"))
        with state.sessions_lock:
            state.sessions[session_id] = est
    return row, est


def _session_info(row: Any, estimate: PayloadResponse | None, samples: int | None = None,
                  updated: str | None = None) -> SessionInfo:
    return SessionInfo(id=row["id"], robot_id=row["robot_id"],
                       robot_version=int(row["robot_version"]), created_at=row["created_at"],
                       updated_at=updated or row["updated_at"],
                       samples=int(row["samples"] if samples is None else samples),
                       config=json.loads(row["config"]), estimate=estimate)


@router.post("/robots/{robot_id}/estimation/sessions", response_model=SessionInfo,
             status_code=status.HTTP_201_CREATED, dependencies=[AuthDep],
             summary="Open a streaming payload-estimation session (recursive, with forgetting)")
def create_session(body: SessionCreateRequest, rec: RobotDep, state: StateDep) -> SessionInfo:
    config = body.model_dump()
    est = RecursivePayloadEstimator(rec.robot, **config)  # validates the options
    sid = uuid.uuid4().hex
    now = utcnow()
    with state.db.transaction() as cur:
        cur.execute("INSERT INTO estimation_sessions (id, robot_id, robot_version, created_at, "
                    "updated_at, config) VALUES (?, ?, ?, ?, ?, ?)",
                    (sid, rec.id, rec.version, now, now, json.dumps(config)))
    with state.sessions_lock:
        state.sessions[sid] = est
    row = state.db.query("SELECT * FROM estimation_sessions WHERE id = ?", (sid,))[0]
    return _session_info(row, None)


@router.post("/estimation/sessions/{session_id}/samples", response_model=SessionInfo,
             dependencies=[AuthDep], summary="Add samples to a session; returns the estimate")
def add_samples(session_id: str, body: SessionUpdateRequest, state: StateDep) -> SessionInfo:
    row, est = _estimator(state, session_id)
    m = est.robot.m
    for k, s in enumerate(body.samples):
        if len(s.tensions) != m:
            raise InvalidInputError(f"expected {m} tensions", field=f"samples[{k}].tensions")
    estimate = None
    with state.sessions_lock:  # one writer per session at a time
        for s in body.samples:
            estimate = est.update(s.pose, s.tensions, s.acceleration)
        now = utcnow()
        with state.db.transaction() as cur:
            start = int(cur.execute("SELECT samples FROM estimation_sessions WHERE id = ?",
                                    (session_id,)).fetchone()[0])
            cur.executemany(
                "INSERT INTO estimation_samples (session_id, seq, sample) VALUES (?, ?, ?)",
                [(session_id, start + k, json.dumps(s.model_dump(exclude_none=True)))
                 for k, s in enumerate(body.samples)])
            total = start + len(body.samples)
            cur.execute("UPDATE estimation_sessions SET samples = ?, updated_at = ? WHERE id = ?",
                        (total, now, session_id))
    assert estimate is not None
    return _session_info(row, payload_response(estimate), total, now)


@router.get("/estimation/sessions/{session_id}", response_model=SessionInfo,
            summary="Session state and current estimate")
def get_session(session_id: str, state: StateDep) -> SessionInfo:
    row, est = _estimator(state, session_id)
    estimate = payload_response(est.estimate()) if int(row["samples"]) else None
    return _session_info(row, estimate)


@router.delete("/estimation/sessions/{session_id}", response_model=Deleted,
               dependencies=[AuthDep], summary="Close and delete a session")
def delete_session(session_id: str, state: StateDep) -> Deleted:
    with state.db.transaction() as cur:
        n = cur.execute("DELETE FROM estimation_sessions WHERE id = ?", (session_id,)).rowcount
    if not n:
        raise not_found(f"unknown estimation session '{session_id}'", "session_id")
    with state.sessions_lock:
        state.sessions.pop(session_id, None)
    return Deleted(id=session_id)


# -- forward kinematics --------------------------------------------------------------------
@router.post("/robots/{robot_id}/forward-kinematics", response_model=ForwardKinematicsResponse,
             summary="Pose from measured cable lengths (NLLS on the loop closure)")
def forward_kinematics(body: ForwardKinematicsRequest, rec: RobotDep) -> ForwardKinematicsResponse:
    robot = rec.robot
    if len(body.lengths) != robot.m:
        raise InvalidInputError(f"expected {robot.m} lengths", field="lengths")
    fk = ForwardKinematics(robot, body.model, body.elastic)
    r = fk.solve(body.lengths, body.guess, body.tensions)
    pose = jsonable(r.pose)
    if any(p is None for p in pose):
        pose = [0.0] * 6
    return ForwardKinematicsResponse(pose=pose, status=r.status.value, residual=_fin(r.residual),
                                     iterations=int(r.iterations))


# -- self-calibration ------------------------------------------------------------------------
@router.post("/robots/{robot_id}/calibration/jobs", response_model=JobInfo,
             status_code=status.HTTP_202_ACCEPTED, dependencies=[AuthDep],
             summary="Self-calibration (M1/M2/M3) as a job; the result is stored")
def calibration(body: CalibrationRequest, rec: RobotDep, state: StateDep) -> JobInfo:
    if (body.data is None) == (body.simulate is None):
        raise InvalidInputError("give exactly one of data or simulate", field="data")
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
        with state.db.transaction() as cur:
            cur.execute("INSERT INTO calibrations (id, robot_id, robot_version, job_id, "
                        "created_at, result) VALUES (?, ?, ?, ?, ?, ?)",
                        (uuid.uuid4().hex, rec.id, rec.version, job_id, utcnow(),
                         json.dumps(result)))

    return state.jobs.submit("calibration", rec.id, calibration_job,
                             {"robot": rec.robot, "request": request},
                             {"robot_version": rec.version, **request}, on_success=store)


@router.get("/robots/{robot_id}/calibrations", response_model=CalibrationList,
            summary="Stored calibration results of a robot")
def calibrations(rec: RobotDep, state: StateDep) -> CalibrationList:
    rows = state.db.query("SELECT * FROM calibrations WHERE robot_id = ? ORDER BY created_at",
                          (rec.id,))
    return CalibrationList(calibrations=[
        CalibrationRecord(id=r["id"], robot_id=r["robot_id"], robot_version=r["robot_version"],
                          job_id=r["job_id"], created_at=r["created_at"],
                          result=CalibrationOut.model_validate(json.loads(r["result"])))
        for r in rows])
