"""Tension distribution, feasible polygon and stiffness (solvers.tension, models.stiffness).

These routes keep the safety contract (SPEC §9): every answer is 200 with a ``status``; a
failure of a numerical library inside a solver (:func:`service.errors.is_solver_failure`) or a
non-finite result is answered as ``status: "solver_error"``, ``action: "emergency_stop"`` (logged
once with the request id), never as a 500 and never with NaN sent as null.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np
from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from api_schemas.tension import (
    DistributionRequest,
    DistributionResponse,
    LiteratureParameters,
    PointSolution,
    PolygonRequest,
    PolygonResponse,
    StiffnessRequest,
    StiffnessResponse,
    WrenchInputs,
)
from models.errors import InvalidInputError
from models.robot import Robot
from models.stiffness import stiffness_matrix
from service.convert import NonFinite, finite_or, jsonable, numbers, safe_tensions
from service.deps import RobotDep, RobotIdPath, StateDep, active_record
from service.errors import current_request_id, is_solver_failure
from service.registry import RobotRecord
from service.settings import STREAM_METHODS
from service.state import AppState
from solvers.tension import Distribution, DistributionContext, Polygon, distribute
from solvers.tension.result import Status

router = APIRouter(prefix="/robots/{robot_id}", tags=["tension"])
log = logging.getLogger("cdpr.tension")
T = TypeVar("T")
SOLVER_ERROR: Literal["solver_error"] = "solver_error"
WRENCH_ERROR = Status.WRENCH_ERROR.value


@dataclass(frozen=True)
class SolverFailure:
    """A solver that raised or answered non-finite numbers: what the client is told."""

    method: str
    message: str


def guarded(method: str, fn: Callable[[], T]) -> T | SolverFailure:
    """``fn()``, or a :class:`SolverFailure` when a numerical library failed inside it (logged
    once, with the request id, as a warning: the answer is a status, not an error)."""
    try:
        return fn()
    except Exception as exc:
        if not is_solver_failure(exc):
            raise
        rid = current_request_id()
        log.warning("solver failed (%s: %s)", type(exc).__name__, exc, exc_info=exc,
                    extra={"request_id": rid, "method": method})
        return SolverFailure(method, f"solver failed ({type(exc).__name__}: {str(exc)[:160]}; "
                                     f"request id {rid})")


def _bound(value: float | list[float] | None, robot: Robot, name: str) -> Any:
    if isinstance(value, list) and len(value) != robot.m:
        raise InvalidInputError(f"expected a scalar or {robot.m} values", field=name)
    return value


def wrench_kwargs(body: WrenchInputs, robot: Robot,
                  context: DistributionContext) -> dict[str, Any]:
    """Common keyword arguments of ``distribute`` from a request (``context`` from the
    per-thread pool: warm, with no previous tensions, so REST calls stay stateless)."""
    return {
        "context": context,
        "wrench": body.wrench, "external_wrench": body.external_wrench, "twist": body.twist,
        "acceleration": body.acceleration, "controller_force": body.controller_force,
        "model": body.model, "t_min": _bound(body.t_min, robot, "t_min"),
        "t_max": _bound(body.t_max, robot, "t_max"),
    }


def literature_kwargs(body: LiteratureParameters) -> dict[str, Any]:
    """The analytic-centre / smooth-slack parameters of ``distribute`` from a request."""
    return {"barrier_weights": body.barrier_weights, "stiffness_gain": body.stiffness_gain,
            "penalty": body.penalty, "wrench_error_threshold": body.wrench_error_threshold}


def pose_of(body: WrenchInputs, robot: Robot) -> np.ndarray:
    return np.asarray(robot.home_pose if body.pose is None else body.pose, dtype=float)


def _details(details: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in details.items():
        if isinstance(value, Polygon):
            out[key] = {"kind": value.kind, "area": finite_or(value.area),
                        "vertices": jsonable(value.vertices)}
        else:
            out[key] = jsonable(value)
    return out


def failure_response(f: SolverFailure, m: int, compute_us: float) -> DistributionResponse:
    """The answer of a distribution that could not be computed: zeros, not applicable."""
    return DistributionResponse(
        method=f.method, status=SOLVER_ERROR, feasible=False, action="emergency_stop",
        tensions=[0.0] * m, motor_torques=[0.0] * m, residual=1e300, scaled_residual=1e300,
        margin_min=-1e300, margin_max=-1e300, wrench=[0.0] * 6, message=f.message,
        details={}, compute_us=compute_us)


def distribution_response(d: Distribution | SolverFailure, compute_us: float,
                          m: int) -> DistributionResponse:
    """The wire answer of a distribution; non-finite tensions, torques or wrench turn it into
    ``solver_error`` + ``emergency_stop`` (zeros on the wire, never null)."""
    if isinstance(d, SolverFailure):
        return failure_response(d, m, compute_us)
    tensions, ok_t = safe_tensions(d.tensions.tolist(), m)
    torques, ok_q = safe_tensions(d.motor_torques.tolist(), m)
    wrench, ok_w = safe_tensions(d.wrench.tolist(), d.wrench.size)  # 6, or a 3-DoF robot's 3
    status, action, message, feasible = d.status.value, d.action, d.message, d.feasible
    if not (ok_t and ok_q and ok_w):
        status, action, feasible = SOLVER_ERROR, "emergency_stop", False
        message = (message + "; " if message else "") + "non-finite result (sent as zeros)"
    if not feasible and status != WRENCH_ERROR:  # the contract: tensions that cannot be
        action = "emergency_stop"  # applied ask for a stop (wrench_error: the caller's rule)
    return DistributionResponse(
        method=d.method.value, status=status, feasible=feasible, action=action,
        tensions=tensions, motor_torques=torques,
        residual=finite_or(d.residual, 1e300), scaled_residual=finite_or(d.scaled_residual, 1e300),
        margin_min=finite_or(d.margin_min, -1e300), margin_max=finite_or(d.margin_max, -1e300),
        wrench=wrench, message=message, details=_details(d.details),
        compute_us=compute_us,
    )


@router.post("/distribute", response_model=DistributionResponse,
             summary="Tension distribution (all methods); infeasible is 200 with a status")
async def distribute_route(body: DistributionRequest, robot_id: RobotIdPath, request: Request,
                           response: Response) -> Response:
    """The busiest route, kept lean (profile: docs/service.md): no sub-dependencies (FastAPI's
    resolution of each costs about what the solve does; :func:`active_record` is what
    ``RobotDep`` does). The methods with a bounded per-call cost (those the stream serves, tens
    of µs) are solved on the event loop: a thread-pool hop (and FastAPI's second one, to
    validate a sync route's answer) would cost more than the solve; the others go to the thread
    pool. The validated answer is sent as its JSON bytes (FastAPI would validate it again)."""
    state: AppState = request.app.state.cdpr
    rec = await active_record(state, robot_id, response)
    if body.method in STREAM_METHODS:
        answer = _distribute(body, rec, state)
    else:
        answer = await run_in_threadpool(_distribute, body, rec, state)
    return Response(answer.__pydantic_serializer__.to_json(answer), headers=response.headers,
                    media_type="application/json")


def _distribute(body: DistributionRequest, rec: RobotRecord,
                state: AppState) -> DistributionResponse:
    robot = rec.robot
    t0 = time.perf_counter()
    kw = wrench_kwargs(body, robot, state.contexts.get(rec))
    d = guarded(body.method, lambda: distribute(
        robot, pose_of(body, robot), method=body.method, nu=body.nu, direction=body.direction,
        reference=body.reference, **literature_kwargs(body), **kw))
    return distribution_response(d, (time.perf_counter() - t0) * 1e6, robot.m)


def _point(d: Distribution | SolverFailure, key: str, m: int) -> PointSolution:
    if isinstance(d, SolverFailure):
        return PointSolution(status=SOLVER_ERROR, tensions=[0.0] * m)
    lam = d.details.get(key)
    return PointSolution(status=d.status.value, tensions=numbers(d.tensions, "tensions"),
                         lam=None if lam is None else numbers(lam, "lambda"))


def _empty_polygon(status: str, body: PolygonRequest, m: int,
                   barycenter: PointSolution, particular: list[float],
                   wrench: list[float]) -> PolygonResponse:
    return PolygonResponse(kind="empty", status=status, vertices=[], corner_tensions=[],
                           active=[], area=0.0, barycenter=barycenter, so=None,
                           intermediate=None, nu=body.nu, particular=particular,
                           null_basis=[[0.0, 0.0]] * m, wrench=wrench)


@router.post("/polygon", response_model=PolygonResponse,
             summary="Feasible polygon (redundancy 2): vertices, barycenter, SO and IS")
def polygon_route(body: PolygonRequest, rec: RobotDep, state: StateDep) -> PolygonResponse:
    robot, m = rec.robot, rec.robot.m
    pose = pose_of(body, robot)
    ctx = state.contexts.get(rec)
    kw = wrench_kwargs(body, robot, ctx)
    bm = guarded("barycenter", lambda: distribute(robot, pose, method="barycenter", **kw))
    failed = _empty_polygon(SOLVER_ERROR, body, m,
                            PointSolution(status=SOLVER_ERROR, tensions=[0.0] * m),
                            [0.0] * m, [0.0] * 6)
    if isinstance(bm, SolverFailure):
        return failed
    try:
        return _polygon_answer(body, robot, pose, ctx, kw, bm)
    except NonFinite:  # a degenerate pose: no finite polygon to show
        return failed


def _polygon_answer(body: PolygonRequest, robot: Robot, pose: np.ndarray,
                    ctx: DistributionContext, kw: dict[str, Any],
                    bm: Distribution) -> PolygonResponse:
    m = robot.m
    poly = bm.details.get("polygon")
    so = is_ = None
    if poly is not None and not poly.is_empty:
        ctx.previous = None
        d_so = guarded(body.sotda, lambda: distribute(robot, pose, method=body.sotda,
                                                      direction=body.direction, **kw))
        ctx.previous = None
        d_is = guarded("intermediate", lambda: distribute(
            robot, pose, method="intermediate", nu=body.nu, direction=body.direction, **kw))
        so, is_ = _point(d_so, "lambda", m), _point(d_is, "lambda", m)
    if poly is None:
        return _empty_polygon(bm.status.value, body, m, _point(bm, "lambda", m),
                              numbers(bm.tensions, "tensions"), numbers(bm.wrench, "wrench"))
    return PolygonResponse(
        kind=poly.kind, status=bm.status.value, vertices=numbers(poly.vertices, "vertices"),
        corner_tensions=numbers(poly.tensions, "corner_tensions"),
        active=[list(p) for p in poly.active_labels()], area=numbers(poly.area, "area"),
        barycenter=(PointSolution(status=bm.status.value,
                                  tensions=numbers(bm.tensions, "tensions"))
                    if poly.is_empty else
                    PointSolution(status=bm.status.value,
                                  tensions=numbers(poly.barycenter_tensions, "tensions"),
                                  lam=numbers(poly.barycenter, "lambda"))),
        so=so, intermediate=is_, nu=body.nu, particular=numbers(poly.particular, "particular"),
        null_basis=numbers(poly.null_basis, "null_basis"), wrench=numbers(bm.wrench, "wrench"),
    )


def _stiffness_failure(status: Literal["singular", "solver_error"], message: str,
                       t: list[float] | None,
                       m: int) -> StiffnessResponse:
    return StiffnessResponse(status=status, action="emergency_stop", message=message,
                             tensions=t if t is not None else [0.0] * m, stable=None)


@router.post("/stiffness", response_model=StiffnessResponse,
             summary="Stiffness K = K_p + K_a and the displacement δX = K⁻¹ δw")
def stiffness_route(body: StiffnessRequest, rec: RobotDep,
                    state: StateDep) -> StiffnessResponse:
    robot = rec.robot
    pose = pose_of(body, robot)
    if body.tensions is not None:
        if len(body.tensions) != robot.m:
            raise InvalidInputError(f"expected {robot.m} tensions", field="tensions")
        t = np.asarray(body.tensions, dtype=float)
    else:
        kw = wrench_kwargs(body, robot, state.contexts.get(rec))
        d = guarded(body.method, lambda: distribute(robot, pose, method=body.method, **kw))
        if isinstance(d, SolverFailure):
            return _stiffness_failure(SOLVER_ERROR, d.message, None, robot.m)
        if not np.isfinite(d.tensions).all():
            return _stiffness_failure(SOLVER_ERROR, "the distribution is not finite", None,
                                      robot.m)
        t = d.tensions
    s = guarded("stiffness", lambda: stiffness_matrix(robot, pose, t, body.model))
    tl = t.tolist()
    if isinstance(s, SolverFailure):
        return _stiffness_failure(SOLVER_ERROR, s.message, tl, robot.m)
    if not (np.isfinite(s.K).all() and np.isfinite(s.K_p).all() and np.isfinite(s.K_a).all()
            and np.isfinite(s.cable_stiffness).all()):
        return _stiffness_failure("singular", "K is not finite at this pose (a cable of zero "
                                  "length?)", tl, robot.m)
    eig = np.linalg.eigvalsh(0.5 * (s.K + s.K.T))
    disp = None
    if body.wrench_increment is not None:
        try:
            dx = s.displacement(np.asarray(body.wrench_increment, dtype=float))
            disp = dx.tolist() if np.isfinite(dx).all() else None
        except np.linalg.LinAlgError:
            disp = None  # K singular at this pose: no finite displacement
    return StiffnessResponse(
        status="ok", action="none", tensions=tl, K=s.K.tolist(), K_p=s.K_p.tolist(),
        K_a=s.K_a.tolist(),
        cable_stiffness=s.cable_stiffness.tolist(), eigenvalues=eig.tolist(),
        stable=bool(eig[0] > 0.0),
        displacement=disp)
