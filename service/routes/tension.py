"""Tension distribution, feasible polygon and stiffness (solvers.tension, models.stiffness).

These routes keep the safety contract (design §9): every answer is 200 with a ``status``; a
failure of a numerical library inside a solver (:func:`service.errors.is_solver_failure`) or a
non-finite result is answered as ``status: "solver_error"``, ``action: "emergency_stop"`` (logged
once with the request id), never as a 500 and never with NaN sent as null.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np
import orjson
from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from api_schemas.tension import (
    DistributionRequest,
    DistributionResponse,
    LiteratureParameters,
    PointSolution,
    PolygonFacet,
    PolygonKind,
    PolygonRequest,
    PolygonResponse,
    StiffnessRequest,
    StiffnessResponse,
    WrenchInputs,
)
from models.catenary import cable_catenaries
from models.catenary_stiffness import catenary_stiffness
from models.errors import InvalidInputError, UnsupportedError
from models.robot import Robot
from models.stiffness import stiffness_matrix
from service.convert import (
    NonFinite,
    finite_or,
    jsonable,
    numbers,
    reply_tensions,
    safe_tensions,
    with_own_model,
)
from service.deps import (
    MODEL_HEADER,
    RobotDep,
    RobotIdPath,
    StateDep,
    active_model,
    requires,
)
from service.errors import current_request_id, is_solver_failure
from service.registry import RobotRecord
from service.routes.lean_route import JsonBodyRoute
from service.settings import STREAM_METHODS
from service.state import AppState
from solvers.interference.worst import check_pose
from solvers.tension import (
    Distribution,
    DistributionContext,
    KernelDistribution,
    Polygon,
    distribute,
)
from solvers.tension.polytope import (
    Polytope,
    active_bounds,
    bound_label,
    facets,
)
from solvers.tension.result import Status
from solvers.tension.sag import distribute_sag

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
        log.warning(
            "solver failed (%s: %s)",
            type(exc).__name__,
            exc,
            exc_info=exc,
            extra={"request_id": rid, "method": method},
        )
        return SolverFailure(
            method, f"solver failed ({type(exc).__name__}: {str(exc)[:160]}; request id {rid})"
        )


def _bound(value: float | list[float] | None, robot: Robot, name: str) -> Any:
    if isinstance(value, list) and len(value) != robot.m:
        raise InvalidInputError(f"expected a scalar or {robot.m} values", field=name)
    return value


def wrench_kwargs(body: WrenchInputs, robot: Robot, context: DistributionContext) -> dict[str, Any]:
    """Common keyword arguments of ``distribute`` from a request (``context`` from the
    per-thread pool: warm, with no previous tensions, so REST calls stay stateless)."""
    return {
        "context": context,
        "wrench": body.wrench,
        "external_wrench": body.external_wrench,
        "twist": body.twist,
        "acceleration": body.acceleration,
        "controller_force": body.controller_force,
        "model": body.model or robot.own_model,
        "t_min": _bound(body.t_min, robot, "t_min"),
        "t_max": _bound(body.t_max, robot, "t_max"),
    }


def literature_kwargs(body: LiteratureParameters) -> dict[str, Any]:
    """The analytic-centre / smooth-slack parameters of ``distribute`` from a request."""
    return {
        "barrier_weights": body.barrier_weights,
        "stiffness_gain": body.stiffness_gain,
        "penalty": body.penalty,
        "wrench_error_threshold": body.wrench_error_threshold,
    }


def pose_of(body: WrenchInputs, robot: Robot) -> np.ndarray:
    return np.asarray(robot.home_pose if body.pose is None else body.pose, dtype=float)


def _details(details: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in details.items():
        if isinstance(value, Polygon):
            out[key] = {
                "kind": value.kind,
                "area": finite_or(value.area),
                "vertices": jsonable(value.vertices),
            }
        else:
            out[key] = jsonable(value)
    return out


def failure_response(f: SolverFailure, m: int, compute_us: float) -> DistributionResponse:
    """The answer of a distribution that could not be computed: no tensions, a stop."""
    return DistributionResponse(
        method=f.method,
        status=SOLVER_ERROR,
        feasible=False,
        action="emergency_stop",
        tensions=None,
        motor_torques=None,
        residual=1e300,
        scaled_residual=1e300,
        margin_min=-1e300,
        margin_max=-1e300,
        wrench=[0.0] * 6,
        message=f.message,
        details={},
        compute_us=compute_us,
    )


def distribution_fields(d: Distribution, compute_us: float, m: int) -> dict[str, Any]:
    """The fields of a distribution's wire answer under the reply rule (service/convert.py
    ``reply_tensions``), ``details`` excepted, in :class:`DistributionResponse`'s order;
    non-finite tensions, torques or wrench turn it into ``solver_error`` +
    ``emergency_stop``."""
    tensions, ok_t = safe_tensions(d.tensions.tolist(), m)
    torques, ok_q = safe_tensions(d.motor_torques.tolist(), m)
    wrench, ok_w = safe_tensions(d.wrench.tolist(), d.wrench.size)  # 6, or a 3-DoF robot's 3
    status, action, message, feasible = d.status.value, d.action, d.message, d.feasible
    if not (ok_t and ok_q and ok_w):
        status, action, feasible = SOLVER_ERROR, "emergency_stop", False
        message = (message + "; " if message else "") + "non-finite result"
    if not feasible and status != WRENCH_ERROR:  # the contract: tensions that cannot be
        action = "emergency_stop"  # applied ask for a stop (wrench_error: the caller's rule)
    command, command_torques, diagnostic = reply_tensions(status, action, tensions, torques)
    return {
        "method": d.method.value,
        "status": status,
        "feasible": feasible,
        "action": action,
        "tensions": command,
        "motor_torques": command_torques,
        "diagnostic_tensions": diagnostic,
        "residual": finite_or(d.residual, 1e300),
        "scaled_residual": finite_or(d.scaled_residual, 1e300),
        "margin_min": finite_or(d.margin_min, -1e300),
        "margin_max": finite_or(d.margin_max, -1e300),
        "wrench": wrench,
        "message": message,
    }


def distribution_response(
    d: Distribution | SolverFailure, compute_us: float, m: int
) -> DistributionResponse:
    """The wire answer of a distribution (:func:`distribution_fields`, its ``details``
    converted by :func:`_details`)."""
    if isinstance(d, SolverFailure):
        return failure_response(d, m, compute_us)
    return DistributionResponse(
        **distribution_fields(d, compute_us, m), details=_details(d.details), compute_us=compute_us
    )


def distribution_json(
    d: Distribution | SolverFailure, compute_us: float, m: int, model: str
) -> bytes | None:
    """The JSON of :func:`distribution_response` for a straight-cable robot (with
    ``geometric_model`` = ``model``), the same bytes, built without the answer model: the
    fields as a dict of plain values serialised by orjson (the float format of the model's
    serialiser, NaN and ±inf as null, at a third of its cost; the tests compare the bytes),
    ``details`` read straight from the kernel's record (``KernelDistribution.plain_details``:
    no Polygon, no conversion of arrays).
    None for any other distribution (a failure, a reference-path answer): the caller
    builds the model."""
    if type(d) is not KernelDistribution:
        return None
    details = d.plain_details()
    if details is None:
        return None
    polygon = details["polygon"]
    polygon["area"] = finite_or(polygon["area"])  # as _details
    fields = distribution_fields(d, compute_us, m)
    fields["details"] = details
    fields["compute_us"] = compute_us
    fields["geometric_model"] = model
    fields["clearance"] = None
    fields["clearance_pair"] = None
    fields["cable_model"] = "straight"
    return orjson.dumps(fields)


DISTRIBUTE_DESCRIPTION = (
    "The cable tensions that balance the wrench at the pose (gravity, external wrench, "
    "dynamics and controller force unless `wrench` gives the total), by `method`: "
    "pseudo-inverse, closed forms, barycenter of the feasible set, SOTDA, ν-intermediate, QP "
    "or LP. Physics is never an error: an infeasible, singular or unstable state is a 200 "
    'with its `status` and `action: "emergency_stop"`; `action: "none"` only with '
    "tensions inside [t_min, t_max]. The answer names the model that computed it in the "
    "`X-CDPR-Model` header."
)


async def distribute_route(
    body: DistributionRequest, robot_id: RobotIdPath, request: Request
) -> Response:
    """The busiest route, kept lean (profile: docs/service.md): no sub-dependencies (FastAPI's
    resolution of each costs about what the solve does; :func:`active_model` is what
    ``RobotDep`` does), and a :class:`JsonBodyRoute`: a JSON body is validated once from its
    bytes and this function called directly, anything else goes through FastAPI's handler
    (its 422s unchanged). The methods with a bounded per-call cost (those the stream serves, tens
    of µs) are solved on the event loop: a thread-pool hop (and FastAPI's second one, to
    validate a sync route's answer) would cost more than the solve; the others go to the thread
    pool. The answer is sent as its JSON bytes (:func:`_distribute_json`: FastAPI would
    validate it again), in the one response object (no ``Response`` parameter to merge).
    Its OpenAPI description is :data:`DISTRIBUTE_DESCRIPTION` (for users, not this note)."""
    state: AppState = request.app.state.cdpr
    rec, tag = await active_model(state, robot_id)
    if body.method in STREAM_METHODS and not rec.robot.sags:
        content = _distribute_json(body, rec, state)
    else:
        content = await run_in_threadpool(_distribute_json, body, rec, state)
    return Response(content, headers={MODEL_HEADER: tag}, media_type="application/json")


# the lean route class: the body validated once from its bytes, the endpoint called directly
# (service/routes/lean_route.py); bad input still gets FastAPI's own 422
router.add_api_route(
    "/distribute",
    distribute_route,
    methods=["POST"],
    response_model=DistributionResponse,
    summary="Tension distribution (all methods); infeasible is 200 with a status",
    description=DISTRIBUTE_DESCRIPTION,
    route_class_override=JsonBodyRoute,
)


def _solve(
    body: DistributionRequest, rec: RobotRecord, state: AppState
) -> tuple[Distribution | SolverFailure, float, Any]:
    """(the distribution of a straight-cable robot, its compute time [µs], the geometric
    model that computed it)."""
    robot = rec.robot
    t0 = time.perf_counter()
    kw = wrench_kwargs(body, robot, state.contexts.get(rec))
    d = guarded(
        body.method,
        lambda: distribute(
            robot,
            pose_of(body, robot),
            method=body.method,
            nu=body.nu,
            direction=body.direction,
            reference=body.reference,
            **literature_kwargs(body),
            **kw,
        ),
    )
    return d, (time.perf_counter() - t0) * 1e6, kw["model"]


def _distribute(
    body: DistributionRequest, rec: RobotRecord, state: AppState
) -> DistributionResponse:
    robot = rec.robot
    if robot.sags:
        if body.check_interference:  # the clearances are of straight cables
            raise UnsupportedError(
                "not served for catenary cables (clearances are of straight cables)",
                field="check_interference",
            )
        return _distribute_sag(body, robot)
    t0 = time.perf_counter()
    d, compute_us, model = _solve(body, rec, state)
    answer = distribution_response(d, compute_us, robot.m)
    answer.geometric_model = model
    answer.cable_model = "straight"
    if body.check_interference:
        answer = interference_checked(answer, body, robot, model, t0)
    return answer


def _distribute_json(body: DistributionRequest, rec: RobotRecord, state: AppState) -> bytes:
    """The JSON bytes of :func:`_distribute`'s answer: for a kernel answer without the
    interference check straight from the kernel's record (:func:`distribution_json`, the
    same bytes), else the answer model's."""
    if not (rec.robot.sags or body.check_interference):
        d, compute_us, model = _solve(body, rec, state)
        content = distribution_json(d, compute_us, rec.robot.m, model)
        if content is not None:
            return content
        answer = distribution_response(d, compute_us, rec.robot.m)
        answer.geometric_model = model
        answer.cable_model = "straight"
    else:
        answer = _distribute(body, rec, state)
    return answer.__pydantic_serializer__.to_json(answer)


# -- the optional interference check (check_interference) ------------------------------------
INTERFERENCE = "interference"


def interference_checked(
    answer: DistributionResponse,
    body: DistributionRequest,
    robot: Robot,
    model: Any,
    t0: float,
) -> DistributionResponse:
    """``answer`` with the pose's worst clearance and pair; below ``interference_margin`` the
    status ``interference``: no applicable tensions (tensions and motor torques null, the
    distribution's tensions as ``diagnostic_tensions``, its status in
    ``details.distribution_status``), ``action: "emergency_stop"``."""
    try:
        check = check_pose(
            robot, pose_of(body, robot), margin=body.interference_margin, model=model
        )
    except InvalidInputError as exc:  # no cable geometry at this pose (an anchor on a sheave)
        answer.details = {**answer.details, "clearance": exc.message}
        return answer
    answer.clearance = check.worst if math.isfinite(check.worst) else None
    answer.clearance_pair = check.pair
    if check.interference:
        candidate = answer.tensions if answer.tensions is not None else answer.diagnostic_tensions
        answer.details = {**answer.details, "distribution_status": answer.status}
        answer.message = (
            f"{check.pair} clearance {check.worst * 1e3:.3f} mm below the margin "
            f"{check.margin * 1e3:g} mm" + (f"; {answer.message}" if answer.message else "")
        )
        answer.status, answer.feasible, answer.action = INTERFERENCE, False, "emergency_stop"
        answer.tensions, answer.motor_torques, answer.diagnostic_tensions = None, None, candidate
    answer.compute_us = (time.perf_counter() - t0) * 1e6
    return answer


def _distribute_sag(body: DistributionRequest, robot: Robot) -> DistributionResponse:
    """/distribute for a robot with catenary cables (solvers.tension.sag): tensions at the
    anchors, motor torques from the exit tensions, the fixed point's figures (iterations,
    sag ratios, chord–tangent angles, exit tensions, unstrained lengths) in
    ``details.catenary``. The barrier parameters of the literature methods are the straight
    model's only: refused when set."""
    defaults = LiteratureParameters()
    for name in ("barrier_weights", "stiffness_gain", "penalty", "wrench_error_threshold"):
        if getattr(body, name) != getattr(defaults, name):
            raise UnsupportedError(
                "the catenary cable model takes the literature methods "
                "with their default parameters only",
                field=name,
            )
    t0 = time.perf_counter()
    model = body.model or robot.own_model
    d = guarded(
        body.method,
        lambda: (
            distribute_sag(
                robot,
                pose_of(body, robot),
                method=body.method,
                nu=body.nu,
                reference=body.reference,
                direction=body.direction,
                wrench=body.wrench,
                external_wrench=body.external_wrench,
                twist=body.twist,
                acceleration=body.acceleration,
                controller_force=body.controller_force,
                model=model,
                t_min=_bound(body.t_min, robot, "t_min"),
                t_max=_bound(body.t_max, robot, "t_max"),
            ).distribution
        ),
    )
    answer = distribution_response(d, (time.perf_counter() - t0) * 1e6, robot.m)
    answer.geometric_model = model
    answer.cable_model = "catenary"
    return answer


def point_solution(
    status: str, action: str, tensions: Any = None, lam: Any = None
) -> PointSolution:
    """A selection on the wire under the reply rule (``convert.reply_tensions``): tensions
    only when ``action`` is ``none``, the candidate of a stop as ``diagnostic_tensions``."""
    t = None if tensions is None else numbers(tensions, "tensions")
    command, _, diagnostic = reply_tensions(status, action, t, None)
    return PointSolution(
        status=status,
        action="none" if action == "none" else "emergency_stop",
        tensions=command,
        diagnostic_tensions=diagnostic,
        lam=None if lam is None else numbers(lam, "lambda"),
    )


def _point(d: Distribution | SolverFailure, key: str, m: int) -> PointSolution:
    if isinstance(d, SolverFailure):
        return point_solution(SOLVER_ERROR, "emergency_stop")
    return point_solution(d.status.value, d.action, d.tensions, d.details.get(key))


def _empty_polygon(
    status: str,
    body: PolygonRequest,
    m: int,
    r: int,
    barycenter: PointSolution,
    particular: list[float],
    wrench: list[float],
) -> PolygonResponse:
    return PolygonResponse(
        kind="empty",
        status=status,
        redundancy=r,
        dimension=-1,
        vertices=[],
        corner_tensions=[],
        active=[],
        facets=[],
        area=0.0,
        volume=0.0,
        barycenter=barycenter,
        so=None,
        intermediate=None,
        nu=body.nu,
        particular=particular,
        null_basis=[[0.0] * r] * m,
        wrench=wrench,
    )


@router.post(
    "/polygon",
    dependencies=[requires("polygon")],
    response_model=PolygonResponse,
    summary="Feasible set of the distribution (segment, polygon or polytope): "
    "vertices, facets, barycenter, SO and IS",
)
def polygon_route(body: PolygonRequest, rec: RobotDep, state: StateDep) -> PolygonResponse:
    """The set of all feasible tensions at the pose, in the null-space coordinates λ of
    t = t_p + N λ, at redundancy 1 to 4: a segment at r = 1, the polygon at r = 2 (corners
    counter-clockwise), a polytope's vertices and facets at r = 3 and 4. The barycenter, the
    stiffness-oriented solution (``sotda``) and the ν-intermediate point are the ones
    ``/distribute`` answers for the same inputs; ``status`` is the barycenter's. A robot whose
    redundancy is 0 or above 4 is refused (422 on ``robot_id``)."""
    robot, m = rec.robot, rec.robot.m
    r = robot.redundancy  # 1 ≤ r ≤ 4: the capability table refused the others
    pose = pose_of(body, robot)
    ctx = state.contexts.get(rec)
    kw = wrench_kwargs(body, robot, ctx)
    bm = guarded("barycenter", lambda: distribute(robot, pose, method="barycenter", **kw))
    failed = _empty_polygon(
        SOLVER_ERROR,
        body,
        m,
        r,
        point_solution(SOLVER_ERROR, "emergency_stop"),
        [0.0] * m,
        [0.0] * 6,
    )
    failed.geometric_model = kw["model"]
    if isinstance(bm, SolverFailure):
        return failed
    try:
        answer = _polygon_answer(body, robot, pose, ctx, kw, bm)
    except NonFinite:  # a degenerate pose: no finite polygon to show
        return failed
    answer.geometric_model = kw["model"]
    return answer


def _selections(
    body: PolygonRequest,
    robot: Robot,
    pose: np.ndarray,
    ctx: DistributionContext,
    kw: dict[str, Any],
) -> tuple[PointSolution, PointSolution]:
    """The SO point and the ν-intermediate point, each solved without a previous answer."""
    m = robot.m
    ctx.previous = None
    d_so = guarded(
        body.sotda,
        lambda: distribute(robot, pose, method=body.sotda, direction=body.direction, **kw),
    )
    ctx.previous = None
    d_is = guarded(
        "intermediate",
        lambda: distribute(
            robot, pose, method="intermediate", nu=body.nu, direction=body.direction, **kw
        ),
    )
    return _point(d_so, "lambda", m), _point(d_is, "lambda", m)


def _polygon_answer(
    body: PolygonRequest,
    robot: Robot,
    pose: np.ndarray,
    ctx: DistributionContext,
    kw: dict[str, Any],
    bm: Distribution,
) -> PolygonResponse:
    m = robot.m
    poly = bm.details.get("polygon")
    if poly is None:
        polytope = bm.details.get("polytope")
        if isinstance(polytope, Polytope):
            return _polytope_answer(body, robot, pose, ctx, kw, bm, polytope)
        return _empty_polygon(
            bm.status.value,
            body,
            m,
            max(robot.redundancy, 0),
            _point(bm, "lambda", m),
            numbers(bm.tensions, "tensions"),
            numbers(bm.wrench, "wrench"),
        )
    so = is_ = None
    if not poly.is_empty:
        so, is_ = _selections(body, robot, pose, ctx, kw)
    dimension = {"empty": -1, "point": 0, "segment": 1, "polygon": 2}[poly.kind]
    return PolygonResponse(
        kind=poly.kind,
        status=bm.status.value,
        redundancy=2,
        dimension=dimension,
        vertices=numbers(poly.vertices, "vertices"),
        corner_tensions=numbers(poly.tensions, "corner_tensions"),
        active=[list(p) for p in poly.active_labels()],
        facets=_polygon_edges(poly),
        area=numbers(poly.area, "area"),
        volume=numbers(poly.area, "area")
        if dimension == 2
        else 0.0
        if dimension < 1
        else _segment_length(poly.vertices),
        barycenter=(
            point_solution(bm.status.value, bm.action, bm.tensions)
            if poly.is_empty
            else point_solution(
                bm.status.value, bm.action, poly.barycenter_tensions, poly.barycenter
            )
        ),
        so=so,
        intermediate=is_,
        nu=body.nu,
        particular=numbers(poly.particular, "particular"),
        null_basis=numbers(poly.null_basis, "null_basis"),
        wrench=numbers(bm.wrench, "wrench"),
    )


def _segment_length(V: np.ndarray) -> float:
    """Length of a segment given by its corners (k, r) in λ."""
    return numbers(float(np.max(np.linalg.norm(V - V[0], axis=1))), "volume")


def _polygon_edges(poly: Polygon) -> list[PolygonFacet]:
    """The edges of a polygon (corner k → k+1, made by the bound active at both), or the end
    points of a segment (each made by a bound active there and not at the other end)."""
    codes = [{int(a) for a in pair} for pair in poly.active]
    k = len(codes)
    pairs: list[tuple[set[int], tuple[int, ...]]] = []
    if poly.kind == "polygon":
        pairs = [(codes[i] & codes[(i + 1) % k], (i, (i + 1) % k)) for i in range(k)]
    elif poly.kind == "segment" and k == 2:
        pairs = [(codes[0] - codes[1], (0,)), (codes[1] - codes[0], (1,))]
    return [
        _facet_wire(
            min(shared), poly.null_basis, poly.particular, poly.tensions, tuple(sorted(idx))
        )
        for shared, idx in pairs
        if shared
    ]


def _facet_wire(
    code: int, N: np.ndarray, t_p: np.ndarray, corner_t: np.ndarray, idx: tuple[int, ...]
) -> PolygonFacet:
    """One bound as a facet: n·λ ≤ offset with n = ±N_i, offset = ±(bound − t_p,i)."""
    i = code if code >= 0 else ~code
    sign = 1.0 if code < 0 else -1.0
    bound = float(corner_t[idx[0], i])
    return PolygonFacet(
        bound=bound_label(code),
        normal=numbers(sign * N[i], "normal"),
        offset=numbers(sign * (bound - t_p[i]), "offset"),
        vertices=list(idx),
    )


def _polytope_answer(
    body: PolygonRequest,
    robot: Robot,
    pose: np.ndarray,
    ctx: DistributionContext,
    kw: dict[str, Any],
    bm: Distribution,
    p: Polytope,
) -> PolygonResponse:
    """The answer at redundancy 1, 3 or 4 from the distribution's own feasible polytope."""
    m, r = robot.m, p.redundancy
    status = bm.status.value
    if p.is_empty:
        return _empty_polygon(
            status,
            body,
            m,
            r,
            point_solution(status, bm.action, bm.tensions),
            numbers(p.particular, "particular"),
            numbers(bm.wrench, "wrench"),
        )
    order = (
        np.argsort(p.vertices[:, 0], kind="stable") if r == 1 else np.arange(p.vertices.shape[0])
    )
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    V, T = p.vertices[order], p.tensions[order]
    active = active_bounds(p)
    kind: PolygonKind = ("point", "segment", "polygon", "polytope", "polytope")[p.dimension]
    so, is_ = _selections(body, robot, pose, ctx, kw)
    return PolygonResponse(
        kind=kind,
        status=status,
        redundancy=r,
        dimension=p.dimension,
        vertices=numbers(V, "vertices"),
        corner_tensions=numbers(T, "corner_tensions"),
        active=[[bound_label(c) for c in active[int(i)]] for i in order],
        facets=[
            PolygonFacet(
                bound=bound_label(f.bound),
                normal=numbers(f.normal, "normal"),
                offset=numbers(f.offset, "offset"),
                vertices=sorted(int(rank[v]) for v in f.vertices),
            )
            for f in facets(p)
        ],
        area=0.0,
        volume=(p.volume if math.isfinite(p.volume) else None) if p.dimension > 0 else 0.0,
        barycenter=point_solution(status, bm.action, p.barycenter_tensions, p.barycenter),
        so=so,
        intermediate=is_,
        nu=body.nu,
        particular=numbers(p.particular, "particular"),
        null_basis=numbers(p.null_basis, "null_basis"),
        wrench=numbers(bm.wrench, "wrench"),
    )


StiffnessStop = Literal["singular", "solver_error", "infeasible", "out_of_bounds", "unstable"]


def _stiffness_failure(
    status: StiffnessStop, message: str, t: list[float] | None, m: int
) -> StiffnessResponse:
    """A stiffness answer that asks for a stop: no tensions (the reply rule)."""
    return StiffnessResponse(
        status=status, action="emergency_stop", message=message, tensions=None, stable=None
    )


@router.post(
    "/stiffness",
    dependencies=[requires("distribute")],
    response_model=StiffnessResponse,
    summary="Stiffness K = K_p + K_a and the displacement δX = K⁻¹ δw",
)
def stiffness_route(body: StiffnessRequest, rec: RobotDep, state: StateDep) -> StiffnessResponse:
    robot = rec.robot
    body = with_own_model(body, robot)
    if robot.sags:
        answer = _stiffness_sag(body, robot)
        answer.cable_model = "catenary"
    else:
        answer = _stiffness(body, rec, state)
        answer.cable_model = "straight"
    answer.geometric_model = body.model
    return answer


def _stiffness(body: StiffnessRequest, rec: RobotDep, state: StateDep) -> StiffnessResponse:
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
            return _stiffness_failure(SOLVER_ERROR, "the distribution is not finite", None, robot.m)
        if d.action != "none":  # the reply rule: no K (nor tensions) for a stop's candidate
            stop: StiffnessStop = d.status.value  # type: ignore[assignment]
            return _stiffness_failure(
                stop, d.message or f"the distribution is {stop}", None, robot.m
            )
        t = d.tensions
    model = body.model or robot.own_model
    s = guarded("stiffness", lambda: stiffness_matrix(robot, pose, t, model))
    tl = t.tolist()
    if isinstance(s, SolverFailure):
        return _stiffness_failure(SOLVER_ERROR, s.message, tl, robot.m)
    if not (
        np.isfinite(s.K).all()
        and np.isfinite(s.K_p).all()
        and np.isfinite(s.K_a).all()
        and np.isfinite(s.cable_stiffness).all()
    ):
        return _stiffness_failure(
            "singular", "K is not finite at this pose (a cable of zero length?)", tl, robot.m
        )
    eig = np.linalg.eigvalsh(0.5 * (s.K + s.K.T))
    disp = None
    if body.wrench_increment is not None:
        try:
            dx = s.displacement(np.asarray(body.wrench_increment, dtype=float))
            disp = dx.tolist() if np.isfinite(dx).all() else None
        except np.linalg.LinAlgError:
            disp = None  # K singular at this pose: no finite displacement
    return StiffnessResponse(
        status="ok",
        action="none",
        tensions=tl,
        K=s.K.tolist(),
        K_p=s.K_p.tolist(),
        K_a=s.K_a.tolist(),
        cable_stiffness=s.cable_stiffness.tolist(),
        eigenvalues=eig.tolist(),
        stable=bool(eig[0] > 0.0),
        displacement=disp,
    )


def _stiffness_sag(body: StiffnessRequest, robot: Robot) -> StiffnessResponse:
    """/stiffness for a robot with catenary cables (models.catenary_stiffness): K at the
    unstrained lengths the anchor tensions fix (given, or the sagging statics' by
    ``method``); K_p is the cables' end stiffness part, K_a the anchors' rotation, and
    ``cable_stiffness`` each cable's end stiffness along its anchor tangent."""
    pose = pose_of(body, robot)
    model = body.model or robot.own_model
    if body.tensions is not None:
        if len(body.tensions) != robot.m:
            raise InvalidInputError(f"expected {robot.m} tensions", field="tensions")
        t = np.asarray(body.tensions, dtype=float)
        if not np.all(t > 0.0):
            raise InvalidInputError("a catenary's anchor tension must be > 0", field="tensions")
        cables = cable_catenaries(robot, pose, t, model)
        if not cables.converged:
            return _stiffness_failure(
                "infeasible",
                "no catenary: a cable's tension is too small to hold its own weight over "
                "its span at this pose",
                None,
                robot.m,
            )
    else:
        d = guarded(
            body.method,
            lambda: distribute_sag(
                robot,
                pose,
                method=body.method,
                wrench=body.wrench,
                external_wrench=body.external_wrench,
                twist=body.twist,
                acceleration=body.acceleration,
                controller_force=body.controller_force,
                model=model,
                t_min=_bound(body.t_min, robot, "t_min"),
                t_max=_bound(body.t_max, robot, "t_max"),
            ),
        )
        if isinstance(d, SolverFailure):
            return _stiffness_failure(SOLVER_ERROR, d.message, None, robot.m)
        dist = d.distribution
        if dist.action != "none" or d.cables is None:
            stop: StiffnessStop = dist.status.value  # type: ignore[assignment]
            return _stiffness_failure(
                stop, dist.message or f"the distribution is {stop}", None, robot.m
            )
        cables = d.cables
    s = guarded("stiffness", lambda: catenary_stiffness(robot, pose, cables, model))
    if isinstance(s, SolverFailure):
        return _stiffness_failure(SOLVER_ERROR, s.message, None, robot.m)
    if not (np.isfinite(s.K).all() and np.isfinite(s.axial_stiffness).all()):
        return _stiffness_failure("singular", "K is not finite at this pose", None, robot.m)
    eig = np.linalg.eigvalsh(0.5 * (s.K + s.K.T))
    disp = None
    if body.wrench_increment is not None:
        try:
            dx = s.displacement(np.asarray(body.wrench_increment, dtype=float))
            disp = dx.tolist() if np.isfinite(dx).all() else None
        except np.linalg.LinAlgError:
            disp = None
    return StiffnessResponse(
        status="ok",
        action="none",
        tensions=cables.catenary.tension_anchor.tolist(),
        K=s.K.tolist(),
        K_p=s.K_c.tolist(),
        K_a=s.K_r.tolist(),
        cable_stiffness=s.axial_stiffness.tolist(),
        eigenvalues=eig.tolist(),
        stable=bool(eig[0] > 0.0),
        displacement=disp,
    )
