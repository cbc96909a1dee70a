"""Tension distribution, feasible polygon and stiffness (solvers.tension, models.stiffness)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from fastapi import APIRouter

from api_schemas.tension import (
    DistributionRequest,
    DistributionResponse,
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
from service.convert import finite_or, jsonable
from service.deps import RobotDep, StateDep
from solvers.tension import Distribution, DistributionContext, Polygon, distribute

router = APIRouter(prefix="/robots/{robot_id}", tags=["tension"])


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


def distribution_response(d: Distribution, compute_us: float) -> DistributionResponse:
    return DistributionResponse(
        method=d.method.value, status=d.status.value, feasible=d.feasible, action=d.action,
        tensions=jsonable(d.tensions), motor_torques=jsonable(d.motor_torques),
        residual=finite_or(d.residual, 1e300), scaled_residual=finite_or(d.scaled_residual, 1e300),
        margin_min=finite_or(d.margin_min, -1e300), margin_max=finite_or(d.margin_max, -1e300),
        wrench=jsonable(d.wrench), message=d.message, details=_details(d.details),
        compute_us=compute_us,
    )


@router.post("/distribute", response_model=DistributionResponse,
             summary="Tension distribution (all methods); infeasible is 200 with a status")
def distribute_route(body: DistributionRequest, rec: RobotDep,
                     state: StateDep) -> DistributionResponse:
    robot = rec.robot
    t0 = time.perf_counter()
    d = distribute(robot, pose_of(body, robot), method=body.method, nu=body.nu,
                   direction=body.direction, reference=body.reference,
                   **wrench_kwargs(body, robot, state.contexts.get(rec)))
    return distribution_response(d, (time.perf_counter() - t0) * 1e6)


def _point(d: Distribution, key: str) -> PointSolution:
    lam = d.details.get(key)
    return PointSolution(status=d.status.value, tensions=jsonable(d.tensions),
                         lam=None if lam is None else jsonable(np.asarray(lam)))


@router.post("/polygon", response_model=PolygonResponse,
             summary="Feasible polygon (redundancy 2): vertices, barycenter, SO and IS")
def polygon_route(body: PolygonRequest, rec: RobotDep, state: StateDep) -> PolygonResponse:
    robot = rec.robot
    pose = pose_of(body, robot)
    ctx = state.contexts.get(rec)
    kw = wrench_kwargs(body, robot, ctx)
    bm = distribute(robot, pose, method="barycenter", **kw)
    poly = bm.details.get("polygon")
    so = is_ = None
    if poly is not None and not poly.is_empty:
        ctx.previous = None
        d_so = distribute(robot, pose, method=body.sotda, direction=body.direction, **kw)
        ctx.previous = None
        d_is = distribute(robot, pose, method="intermediate", nu=body.nu,
                          direction=body.direction, **kw)
        so, is_ = _point(d_so, "lambda"), _point(d_is, "lambda")
    if poly is None:
        m = robot.m
        return PolygonResponse(kind="empty", status=bm.status.value, vertices=[],
                               corner_tensions=[], active=[], area=0.0,
                               barycenter=_point(bm, "lambda"), so=None, intermediate=None,
                               nu=body.nu, particular=jsonable(bm.tensions),
                               null_basis=[[0.0, 0.0]] * m, wrench=jsonable(bm.wrench))
    return PolygonResponse(
        kind=poly.kind, status=bm.status.value, vertices=jsonable(poly.vertices),
        corner_tensions=jsonable(poly.tensions),
        active=[list(p) for p in poly.active_labels()], area=finite_or(poly.area),
        barycenter=(PointSolution(status=bm.status.value, tensions=jsonable(bm.tensions))
                    if poly.is_empty else
                    PointSolution(status=bm.status.value,
                                  tensions=jsonable(poly.barycenter_tensions),
                                  lam=jsonable(poly.barycenter))),
        so=so, intermediate=is_, nu=body.nu, particular=jsonable(poly.particular),
        null_basis=jsonable(poly.null_basis), wrench=jsonable(bm.wrench),
    )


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
        t = distribute(robot, pose, method=body.method, **kw).tensions
    s = stiffness_matrix(robot, pose, t, body.model)
    eig = np.linalg.eigvalsh(0.5 * (s.K + s.K.T))
    disp = None
    if body.wrench_increment is not None:
        try:
            disp = jsonable(s.displacement(np.asarray(body.wrench_increment, dtype=float)))
        except np.linalg.LinAlgError:
            disp = None  # K singular at this pose: no finite displacement
    return StiffnessResponse(tensions=jsonable(t), K=jsonable(s.K), K_p=jsonable(s.K_p),
                             K_a=jsonable(s.K_a), cable_stiffness=jsonable(s.cable_stiffness),
                             eigenvalues=jsonable(eig), displacement=disp)
