"""Raw tension problems: POST /tension/solve (a user's own W, w, bounds, stiffness model).

Thin: parse (:class:`api_schemas.tension.SolveRequest`), call
:func:`solvers.tension.problem.solve_problem`, shape the answer. The safety contract of the
robot routes holds (design §9): a numerical library failing inside the solver, or a non-finite
answer, is ``status: "solver_error"`` with ``action: "emergency_stop"`` (never a 500); bad
input and methods that do not apply are 422 naming the field (service/errors.py).
"""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np
from fastapi import APIRouter

from api_schemas.tension import SolveRequest, SolveResponse
from service.convert import finite_or, jsonable, reply_tensions, safe_tensions
from service.routes.tension import SOLVER_ERROR, SolverFailure, guarded
from service.routes.tension import _details as details_wire
from solvers.tension import Distribution
from solvers.tension.polytope import Polytope
from solvers.tension.problem import StiffnessModel, solve_problem

router = APIRouter(prefix="/tension", tags=["tension"])


def _stiffness(body: SolveRequest) -> StiffnessModel | None:
    k = body.stiffness
    if k is None:
        return None
    return StiffnessModel(
        probe=np.asarray(k.probe, dtype=float),
        constant=None if k.constant is None else np.asarray(k.constant, dtype=float),
        cable_stiffness=None if k.cable_stiffness is None else np.asarray(k.cable_stiffness),
        per_tension=None if k.per_tension is None else np.asarray(k.per_tension, dtype=float),
    )


def _details(details: dict[str, Any]) -> dict[str, Any]:
    """Wire form of the details: a polytope as its kind, size and vertices (the rest as the
    robot route shapes it)."""
    polytopes = {k: v for k, v in details.items() if isinstance(v, Polytope)}
    out = details_wire({k: v for k, v in details.items() if k not in polytopes})
    for key, p in polytopes.items():
        out[key] = {
            "kind": p.kind,
            "dimension": p.dimension,
            "volume": finite_or(p.volume),
            "vertices": jsonable(p.vertices),
        }
    return out


def solve_response(d: Distribution | SolverFailure, m: int, compute_us: float) -> SolveResponse:
    """The wire answer under the reply rule (service/convert.py ``reply_tensions``);
    non-finite tensions or wrench turn it into solver_error + stop."""
    if isinstance(d, SolverFailure):
        return SolveResponse(
            method=d.method,
            status=SOLVER_ERROR,
            feasible=False,
            action="emergency_stop",
            tensions=None,
            motor_torques=None,
            residual=1e300,
            scaled_residual=1e300,
            margin_min=-1e300,
            margin_max=-1e300,
            wrench=[],
            redundancy=0,
            message=d.message,
            compute_us=compute_us,
        )
    tensions, ok_t = safe_tensions(d.tensions.tolist(), m)
    wrench, ok_w = safe_tensions(d.wrench.tolist(), d.wrench.shape[0])
    status, feasible, message = d.status.value, d.feasible and ok_t and ok_w, d.message
    if not (ok_t and ok_w):
        status, message = SOLVER_ERROR, (message + "; " if message else "") + "non-finite result"
    action: Literal["none", "emergency_stop"] = "none" if feasible else "emergency_stop"
    command, torques, diagnostic = reply_tensions(status, action, tensions, [])
    return SolveResponse(
        method=d.method.value,
        status=status,
        feasible=feasible,
        action=action,
        tensions=command,
        motor_torques=torques,
        diagnostic_tensions=diagnostic,
        residual=finite_or(d.residual, 1e300),
        scaled_residual=finite_or(d.scaled_residual, 1e300),
        margin_min=finite_or(d.margin_min, -1e300),
        margin_max=finite_or(d.margin_max, -1e300),
        wrench=wrench,
        redundancy=int(d.details.get("redundancy", 0)),
        message=message,
        details=_details(d.details),
        compute_us=compute_us,
    )


@router.post(
    "/solve",
    response_model=SolveResponse,
    summary="Tension distribution of a raw problem (own W, w, bounds, stiffness)",
)
def solve_route(body: SolveRequest) -> SolveResponse:
    t0 = time.perf_counter()
    d = guarded(
        body.method,
        lambda: solve_problem(
            body.W,
            body.wrench,
            body.t_min,
            body.t_max,
            method=body.method,
            nu=body.nu,
            stiffness=_stiffness(body),
            reference=body.reference,
            sotda_form=body.sotda_form,
            grid_resolution=body.grid_resolution,
        ),
    )
    return solve_response(d, len(body.W[0]), (time.perf_counter() - t0) * 1e6)
