"""HTTP clients: :class:`Client` (sync) and :class:`AsyncClient` (async), httpx-based.

Both take ``transport=`` (e.g. ``httpx.ASGITransport(app)`` or ``httpx.MockTransport``), retry
idempotent calls on connection errors and 502/503/504 with exponential back-off, and return the
typed models of :mod:`api_schemas`.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Literal, TypeVar
from urllib.parse import urlencode, urlsplit, urlunsplit

import httpx
from pydantic import BaseModel

from api_schemas.auth import (
    AuditList,
    ScopeName,
    StreamTicket,
    StreamTicketRequest,
    TokenCreate,
    TokenList,
    TokenOut,
    TokenSecret,
)
from api_schemas.common import GeometricModel, Health
from api_schemas.estimation import (
    CalibrationList,
    CalibrationRequest,
    ForwardKinematicsRequest,
    ForwardKinematicsResponse,
    PayloadRequest,
    PayloadResponse,
    SessionCreateRequest,
    SessionInfo,
    SessionUpdateRequest,
)
from api_schemas.interference import ClearanceDetail, ClearanceRequest, ClearanceResponse
from api_schemas.jobs import TERMINAL_STATES, JobInfo, JobList, JobResult
from api_schemas.kinematics import (
    CableLengthsRequest,
    CableLengthsResponse,
    GeometryResponse,
    PoseRequest,
    WrenchMatrixResponse,
)
from api_schemas.model import (
    ActiveModelOut,
    ApplyCalibrationRequest,
    ApplyCalibrationResponse,
    PayloadOut,
    PayloadSetRequest,
    PayloadVersions,
    RollbackRequest,
    VersionDiff,
)
from api_schemas.paths import API_PREFIX
from api_schemas.robots import (
    Deleted,
    RobotCreateRequest,
    RobotDetail,
    RobotFileFormat,
    RobotList,
    RobotUpdateRequest,
    RobotVersions,
)
from api_schemas.stream import Encoding
from api_schemas.tension import (
    DistributionMethod,
    DistributionRequest,
    DistributionResponse,
    PolygonRequest,
    PolygonResponse,
    SolveRequest,
    SolveResponse,
    StiffnessModelSpec,
    StiffnessRequest,
    StiffnessResponse,
)
from api_schemas.trajectory import (
    EstopRequest,
    EstopResponse,
    MotionStateIn,
    PathRequest,
    PointToPointRequest,
    TrajectoryResponse,
)
from api_schemas.workspace import (
    GridRegion,
    OrientationWorkspaceRequest,
    OrientationWorkspaceResponse,
    PointsRegion,
    SliceRegion,
    WorkspaceRequest,
    WorkspaceResponse,
)
from cdpr_client._async_stream import AsyncStream
from cdpr_client._errors import (
    ApiError,
    JobFailed,
    JobTimeout,
    ResponseInvalid,
    TransportError,
)
from cdpr_client._stream import SansIOTransport, Stream, StreamTransport, WebsocketsTransport
from cdpr_client._version import USER_AGENT
from cdpr_client._wrap import contained

T = TypeVar("T", bound=BaseModel)
PolygonSotda = Literal["sotda_corners", "sotda_exact", "sotda_grid"]
EstopStrategy = Literal["time_optimal", "window", "immediate", "shortest_feasible", "optimal"]
StopObjective = Literal["distance", "time", "weighted"]
SotdaForm = Literal["corners", "exact", "grid"]
#: a workspace region: the wire model or its dict ({"kind": "grid" | "slice" | "points", …})
RegionArg = GridRegion | SliceRegion | PointsRegion | dict[str, Any]
RETRY_STATUS = frozenset({502, 503, 504})
ProgressCallback = Callable[[JobInfo], None]


@dataclass(frozen=True)
class _Req(Generic[T]):
    method: str
    path: str
    model: type[T] | None
    body: dict[str, Any] | bytes | None = None  # bytes: JSON a wire model serialised itself
    params: dict[str, Any] | None = None
    headers: dict[str, str] | None = None
    idempotent: bool = True
    raw: bool = False  # return bytes (PNG)


def _given(**fields: Any) -> dict[str, Any]:
    """The keyword arguments a caller gave (None: left to the wire model's default)."""
    return {k: v for k, v in fields.items() if v is not None}


def _state(
    state: MotionStateIn | dict[str, Any] | None,
    pose: Sequence[float] | None,
    twist: Sequence[float] | None,
) -> MotionStateIn | dict[str, Any] | None:
    """An emergency stop's motion state: ``state``, or one made of ``pose`` and ``twist``."""
    if state is not None or pose is None:
        return state
    return {"pose": pose, "twist": twist} if twist is not None else {"pose": pose}


def _body(obj: BaseModel | dict[str, Any] | None, **extra: Any) -> dict[str, Any]:
    data: dict[str, Any] = {}
    if isinstance(obj, BaseModel):
        data = obj.model_dump(mode="json", exclude_none=True)
    elif obj:
        data = dict(obj)
    data.update({k: v for k, v in extra.items() if v is not None})
    return data


def _wire(body: BaseModel) -> bytes:
    """A validated request model's JSON body (pydantic-core serialises it in one pass)."""
    return body.model_dump_json(exclude_none=True).encode()


def _payload(body: dict[str, Any] | bytes | None) -> dict[str, Any]:
    """httpx's arguments for a request body: JSON bytes as they are, a dict encoded by httpx."""
    if isinstance(body, bytes):
        return {"content": body}
    return {"json": body}


def _raise_for(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    code, message, field = "http_error", response.reason_phrase, None
    try:
        body = response.json()
        err = body.get("error", {})
        code, message, field = err.get("code", code), err.get("message", message), err.get("field")
        if body.get("request_id"):  # a 500: the id the server logged it under
            message = f"{message} (request id {body['request_id']})"
    except Exception:
        pass
    raise ApiError(response.status_code, str(code), str(message), field)


def _parse(model: type[T], response: httpx.Response) -> T:
    """The typed answer, or :class:`ResponseInvalid` (not JSON, or not the documented shape)."""
    from pydantic import ValidationError  # noqa: PLC0415 - optional or heavy, loaded on first use

    try:
        return model.model_validate_json(response.content)
    except (ValueError, ValidationError) as exc:  # a ValidationError is a ValueError
        raise ResponseInvalid(
            f"{response.request.method} {response.request.url.path}: the "
            f"answer is not a {model.__name__} ({str(exc)[:200]})"
        ) from exc


class _Api:
    """Request builders shared by both clients."""

    @staticmethod
    def robots() -> _Req[RobotList]:
        return _Req("GET", "/robots", RobotList)

    @staticmethod
    def robot(robot_id: str, version: int | None) -> _Req[RobotDetail]:
        return _Req(
            "GET",
            f"/robots/{robot_id}",
            RobotDetail,
            params={"version": version} if version else None,
        )

    @staticmethod
    def versions(robot_id: str) -> _Req[RobotVersions]:
        return _Req("GET", f"/robots/{robot_id}/versions", RobotVersions)

    @staticmethod
    def create(
        definition: dict[str, Any] | None,
        text: str | None,
        fmt: RobotFileFormat,
        robot_id: str | None,
    ) -> _Req[RobotDetail]:
        body = RobotCreateRequest(definition=definition, text=text, format=fmt, id=robot_id)
        return _Req("POST", "/robots", RobotDetail, _body(body), idempotent=False)

    @staticmethod
    def update(
        robot_id: str,
        definition: dict[str, Any] | None,
        text: str | None,
        fmt: RobotFileFormat,
        expected_version: int | None,
    ) -> _Req[RobotDetail]:
        body = RobotUpdateRequest(
            definition=definition, text=text, format=fmt, expected_version=expected_version
        )
        return _Req("PUT", f"/robots/{robot_id}", RobotDetail, _body(body), idempotent=False)

    @staticmethod
    def delete(robot_id: str, expected_version: int | None) -> _Req[Deleted]:
        headers = {"If-Match": f'"{expected_version}"'} if expected_version else None
        return _Req("DELETE", f"/robots/{robot_id}", Deleted, headers=headers)

    @staticmethod
    def compute(
        robot_id: str,
        path: str,
        model: type[T],
        body: BaseModel | dict[str, Any] | None,
        **extra: Any,
    ) -> _Req[T]:
        return _Req("POST", f"/robots/{robot_id}/{path}", model, _body(body, **extra))

    @staticmethod
    def typed(
        robot_id: str,
        path: str,
        req_model: type[BaseModel],
        model: type[T],
        request: BaseModel | None,
        fields: dict[str, Any],
        idempotent: bool = True,
    ) -> _Req[T]:
        """Validate ``request`` or ``fields`` client-side with the wire model, then POST."""
        body = request if request is not None else req_model.model_validate(fields)
        return _Req(
            "POST",
            f"/robots/{robot_id}/{path}",
            model,
            _wire(body),
            idempotent=idempotent,
        )

    @staticmethod
    def solve(request: SolveRequest | None, fields: dict[str, Any]) -> _Req[SolveResponse]:
        """POST /tension/solve: a raw problem (no robot), validated client-side."""
        body = request if request is not None else SolveRequest.model_validate(fields)
        return _Req("POST", "/tension/solve", SolveResponse, _wire(body))

    # -- the model lifecycle (payloads, calibrations applied, rollbacks, diffs)
    @staticmethod
    def active_model(robot_id: str) -> _Req[ActiveModelOut]:
        return _Req("GET", f"/robots/{robot_id}/model", ActiveModelOut)

    @staticmethod
    def set_payload(robot_id: str, fields: dict[str, Any]) -> _Req[PayloadOut]:
        body = PayloadSetRequest.model_validate(fields)
        return _Req(
            "PUT",
            f"/robots/{robot_id}/payload",
            PayloadOut,
            _wire(body),
            idempotent=False,
        )

    @staticmethod
    def payload_versions(robot_id: str) -> _Req[PayloadVersions]:
        return _Req("GET", f"/robots/{robot_id}/payload/versions", PayloadVersions)

    @staticmethod
    def rollback_payload(robot_id: str, to_version: int, reason: str) -> _Req[PayloadOut]:
        return _Api.typed(
            robot_id,
            "payload/rollback",
            RollbackRequest,
            PayloadOut,
            None,
            {"to_version": to_version, "reason": reason},
            idempotent=False,
        )

    @staticmethod
    def apply_calibration(
        robot_id: str,
        calibration_id: str,
        allow_not_converged: bool,
        allow_poorly_determined: bool,
        allow_version_change: bool,
        reason: str,
    ) -> _Req[ApplyCalibrationResponse]:
        return _Api.typed(
            robot_id,
            f"calibrations/{calibration_id}/apply",
            ApplyCalibrationRequest,
            ApplyCalibrationResponse,
            None,
            {
                "allow_not_converged": allow_not_converged,
                "allow_poorly_determined": allow_poorly_determined,
                "allow_version_change": allow_version_change,
                "reason": reason,
            },
            idempotent=False,
        )

    @staticmethod
    def rollback(robot_id: str, to_version: int, reason: str) -> _Req[RobotDetail]:
        return _Api.typed(
            robot_id,
            "rollback",
            RollbackRequest,
            RobotDetail,
            None,
            {"to_version": to_version, "reason": reason},
            idempotent=False,
        )

    @staticmethod
    def version_diff(robot_id: str, a: int, b: int) -> _Req[VersionDiff]:
        return _Req("GET", f"/robots/{robot_id}/versions/{a}/diff/{b}", VersionDiff)

    @staticmethod
    def job(job_id: str) -> _Req[JobInfo]:
        return _Req("GET", f"/jobs/{job_id}", JobInfo)

    @staticmethod
    def jobs(robot_id: str | None) -> _Req[JobList]:
        return _Req("GET", "/jobs", JobList, params={"robot_id": robot_id} if robot_id else None)

    @staticmethod
    def job_result(job_id: str) -> _Req[JobResult]:
        return _Req("GET", f"/jobs/{job_id}/result", JobResult)

    @staticmethod
    def cancel(job_id: str) -> _Req[JobInfo]:
        return _Req("DELETE", f"/jobs/{job_id}", JobInfo)

    # -- authentication (docs/service.md, Authentication) ----------------------------------
    @staticmethod
    def stream_ticket(robot_id: str) -> _Req[StreamTicket]:
        return _Req(
            "POST",
            "/stream-tickets",
            StreamTicket,
            _body(StreamTicketRequest(robot_id=robot_id)),
            idempotent=False,
        )

    @staticmethod
    def tokens() -> _Req[TokenList]:
        return _Req("GET", "/tokens", TokenList)

    @staticmethod
    def create_token(name: str, scopes: list[ScopeName]) -> _Req[TokenSecret]:
        body = TokenCreate(name=name, scopes=scopes)
        return _Req("POST", "/tokens", TokenSecret, _body(body), idempotent=False)

    @staticmethod
    def rotate_token(name: str) -> _Req[TokenSecret]:
        return _Req("POST", f"/tokens/{name}/rotate", TokenSecret, idempotent=False)

    @staticmethod
    def revoke_token(name: str) -> _Req[TokenOut]:
        return _Req("DELETE", f"/tokens/{name}", TokenOut)

    @staticmethod
    def audit(
        actor: str | None, robot_id: str | None, action: str | None, limit: int
    ) -> _Req[AuditList]:
        params = {
            k: v
            for k, v in (
                ("actor", actor),
                ("robot_id", robot_id),
                ("action", action),
                ("limit", limit),
            )
            if v is not None
        }
        return _Req("GET", "/audit", AuditList, params=params)


def _advertised_port(ready: httpx.Response) -> int | None:
    """``detail.stream_port`` of a ``/ready`` answer, or None (no plane, or not readable)."""
    try:
        port = ready.json().get("detail", {}).get("stream_port")
        return int(port) if port is not None else None
    except (ValueError, AttributeError, TypeError):
        return None


class _Base:
    def __init__(self, base_url: str, token: str | None, retries: int, backoff: float) -> None:
        self.base_url = base_url.rstrip("/")
        self.token = token
        self.retries = retries
        self.backoff = backoff

    def _headers(
        self, extra: dict[str, str] | None, body: dict[str, Any] | bytes | None = None
    ) -> dict[str, str]:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        if isinstance(body, bytes):
            headers["Content-Type"] = "application/json"
        headers.update(extra or {})
        return headers

    def _ws_url(self, robot_id: str, query: dict[str, Any], base: str | None = None) -> str:
        """ws(s):// URL of the stream; ``base`` (http(s)://host:port) defaults to the client's."""

        url = (base or self.base_url).rstrip("/")
        url = url.replace("https://", "wss://").replace("http://", "ws://")
        qs = urlencode({k: v for k, v in query.items() if v is not None})
        return f"{url}{API_PREFIX}/robots/{robot_id}/stream" + (f"?{qs}" if qs else "")

    def _stream_url(
        self, robot_id: str, query: dict[str, Any], stream_url: str | None, port: int | None
    ) -> str:
        """Where a stream connects: ``stream_url`` (an http(s):// base, e.g. behind a proxy),
        else the advertised stream-plane ``port`` on the client's host, else the base URL."""
        base = stream_url
        if base is None and port is not None:
            base = self._with_port(port)
        return self._ws_url(robot_id, query, base)

    def _with_port(self, port: int) -> str:
        """The client's base URL with another port (the server's advertised stream plane)."""

        parts = urlsplit(self.base_url)
        host = parts.hostname or "127.0.0.1"
        netloc = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
        return urlunsplit((parts.scheme, netloc, parts.path, "", ""))


@dataclass(frozen=True)
class _Post(Generic[T]):
    """A typed POST under ``/robots/{id}/``: the path, the wire request model (the body is
    validated client-side), the response model and whether a retry is safe."""

    path: str
    request_model: type[BaseModel]
    response_model: type[T]
    idempotent: bool = True

    def __call__(self, robot_id: str, request: BaseModel | None, fields: dict[str, Any]) -> _Req[T]:
        return _Api.typed(
            robot_id,
            self.path,
            self.request_model,
            self.response_model,
            request,
            fields,
            self.idempotent,
        )


class _Posts:
    """The typed POSTs of both clients, each defined once."""

    distribute = _Post("distribute", DistributionRequest, DistributionResponse)
    polygon = _Post("polygon", PolygonRequest, PolygonResponse)
    stiffness = _Post("stiffness", StiffnessRequest, StiffnessResponse)
    workspace = _Post("workspace", WorkspaceRequest, WorkspaceResponse)
    workspace_plot = _Post("workspace/plot", WorkspaceRequest, WorkspaceResponse)
    workspace_jobs = _Post("workspace/jobs", WorkspaceRequest, JobInfo, idempotent=False)
    workspace_orientation = _Post(
        "workspace/orientation", OrientationWorkspaceRequest, OrientationWorkspaceResponse
    )
    trajectories_point_to_point = _Post(
        "trajectories/point-to-point", PointToPointRequest, TrajectoryResponse
    )
    trajectories_path = _Post("trajectories/path", PathRequest, TrajectoryResponse)
    emergency_stop = _Post("emergency-stop", EstopRequest, EstopResponse)
    estimation_payload = _Post("estimation/payload", PayloadRequest, PayloadResponse)
    forward_kinematics = _Post(
        "forward-kinematics", ForwardKinematicsRequest, ForwardKinematicsResponse
    )
    estimation_sessions = _Post(
        "estimation/sessions", SessionCreateRequest, SessionInfo, idempotent=False
    )
    calibration_jobs = _Post("calibration/jobs", CalibrationRequest, JobInfo, idempotent=False)


@contained
class Client(_Base):
    """Synchronous client. ``Client("http://127.0.0.1:8000", token=...)``.

    Keyword-only options: ``transport`` (httpx transport), ``timeout`` [s], ``retries``
    (idempotent calls), ``backoff`` [s, doubled per retry]."""

    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8000",
        *,
        token: str | None = None,
        transport: httpx.BaseTransport | None = None,
        timeout: float = 30.0,
        retries: int = 3,
        backoff: float = 0.05,
    ) -> None:
        super().__init__(base_url, token, retries, backoff)
        self._http = httpx.Client(
            base_url=self.base_url + API_PREFIX,
            transport=transport,
            timeout=timeout,
            headers={"User-Agent": USER_AGENT},
        )

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _send(self, req: _Req[T]) -> httpx.Response:
        attempts = 1 + (self.retries if req.idempotent else 0)
        delay = self.backoff
        for attempt in range(attempts):
            try:
                response = self._http.request(
                    req.method,
                    req.path,
                    **_payload(req.body),
                    params=req.params,
                    headers=self._headers(req.headers, req.body),
                )
            except httpx.TransportError as exc:
                if attempt + 1 >= attempts:
                    raise TransportError(str(exc)) from exc
            else:
                if response.status_code not in RETRY_STATUS or attempt + 1 >= attempts:
                    _raise_for(response)
                    return response
            time.sleep(delay)
            delay *= 2
        raise TransportError("unreachable")  # pragma: no cover

    def _call(self, req: _Req[T]) -> T:
        response = self._send(req)
        assert req.model is not None
        return _parse(req.model, response)

    def get_bytes(self, path: str, params: dict[str, Any] | None = None) -> bytes:
        """GET a binary resource under /api/v1 (e.g. a PNG)."""
        return self._send(_Req("GET", path, None, params=params)).content

    def post_bytes(self, path: str, body: dict[str, Any] | None = None) -> bytes:
        """POST to a route under /api/v1 that answers a binary body (e.g. a PNG plot)."""
        return self._send(_Req("POST", path, None, body, raw=True)).content

    def request(
        self,
        method: str,
        path: str,
        model: type[T],
        body: dict[str, Any] | None = None,
        *,
        idempotent: bool = True,
    ) -> T:
        """Any endpoint under /api/v1, typed by ``model``."""
        return self._call(_Req(method, path, model, body, idempotent=idempotent))

    # operations
    def health(self) -> Health:
        return self._call(_Req("GET", "/health", Health))

    def ready(self) -> Health:
        return self._call(_Req("GET", "/ready", Health))

    # registry
    def list_robots(self) -> RobotList:
        return self._call(_Api.robots())

    def get_robot(self, robot_id: str, *, version: int | None = None) -> RobotDetail:
        return self._call(_Api.robot(robot_id, version))

    def robot_versions(self, robot_id: str) -> RobotVersions:
        return self._call(_Api.versions(robot_id))

    def create_robot(
        self,
        definition: dict[str, Any] | None = None,
        *,
        text: str | None = None,
        format: RobotFileFormat = "json",
        robot_id: str | None = None,
    ) -> RobotDetail:
        return self._call(_Api.create(definition, text, format, robot_id))

    def update_robot(
        self,
        robot_id: str,
        definition: dict[str, Any] | None = None,
        *,
        text: str | None = None,
        format: RobotFileFormat = "json",
        expected_version: int | None = None,
    ) -> RobotDetail:
        return self._call(_Api.update(robot_id, definition, text, format, expected_version))

    def delete_robot(self, robot_id: str, *, expected_version: int | None = None) -> Deleted:
        return self._call(_Api.delete(robot_id, expected_version))

    # kinematics
    def geometry(
        self, robot_id: str, pose: list[float] | None = None, *, model: GeometricModel | None = None
    ) -> GeometryResponse:
        return self._call(
            _Api.compute(
                robot_id, "geometry", GeometryResponse, PoseRequest(pose=pose, model=model)
            )
        )

    def wrench_matrix(
        self, robot_id: str, pose: list[float] | None = None, *, model: GeometricModel | None = None
    ) -> WrenchMatrixResponse:
        return self._call(
            _Api.compute(
                robot_id, "wrench-matrix", WrenchMatrixResponse, PoseRequest(pose=pose, model=model)
            )
        )

    def cable_lengths(
        self,
        robot_id: str,
        poses: list[list[float]],
        *,
        model: GeometricModel | None = None,
        method: DistributionMethod = "barycenter",
    ) -> CableLengthsResponse:
        """Geometric lengths and motor angles for poses (N, 6); for a robot with catenary
        cables also the unstrained lengths at the tensions of ``method``."""
        return self._call(
            _Api.compute(
                robot_id,
                "cable-lengths",
                CableLengthsResponse,
                CableLengthsRequest(poses=poses, model=model, method=method),
            )
        )

    def clearance(
        self,
        robot_id: str,
        poses: Sequence[Sequence[float]] | None = None,
        *,
        margin: float = 0.0,
        model: GeometricModel | None = None,
        detail: ClearanceDetail = "pairs",
    ) -> ClearanceResponse:
        """Clearances of every cable pair, cable against the platform and cable or platform
        against every obstacle of the robot definition, at poses.

        Args:
            robot_id: the robot.
            poses: poses (N, 6) [m, rad] (default: the robot's home pose).
            margin: a pose interferes when a clearance is below this [m] (default 0).
            model: geometric model "I" or "II" (default: the robot's own).
            detail: "pairs" (every pair's clearance per pose) or "worst" (the smallest only).
        """
        return self._call(
            _Api.compute(
                robot_id,
                "clearance",
                ClearanceResponse,
                _clearance_request(poses, margin, model, detail),
            )
        )

    # tension
    def distribute(
        self,
        robot_id: str,
        request: DistributionRequest | None = None,
        *,
        method: DistributionMethod | None = None,
        nu: float | None = None,
        pose: Sequence[float] | None = None,
        model: GeometricModel | None = None,
        external_wrench: Sequence[float] | None = None,
        wrench: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        acceleration: Sequence[float] | None = None,
        controller_force: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        direction: Sequence[float] | None = None,
        reference: Sequence[float] | None = None,
        barrier_weights: Sequence[float] | Sequence[Sequence[float]] | None = None,
        stiffness_gain: float | None = None,
        penalty: float | None = None,
        wrench_error_threshold: float | None = None,
    ) -> DistributionResponse:
        """Tension distribution at a pose (every method; infeasible is a status, not an error).

        Args:
            robot_id: the robot.
            request: a whole :class:`DistributionRequest` instead of the keywords.
            method: the distribution method (default ``barycenter``).
            nu: ν of the intermediate solution, in [0, 1).
            pose: [x, y, z, φx, φy, φz] [m, rad] (default: the robot's home pose).
            model: geometric model "I" or "II" (default: the robot's own, named in the answer).
            external_wrench: w_e [N, N·m] (6 values; 3 for a 3-DoF robot's rows).
            wrench: the total wrench to balance (replaces gravity and the rest) [N, N·m].
            twist, acceleration: the platform's motion [m/s, rad/s], [m/s², rad/s²] (dynamics).
            controller_force: f_c [N, N·m].
            t_min, t_max: tension bounds for this call [N], one value or one per cable.
            direction: SOTDA direction d (twist space, 6 values).
            reference: t_ref for ``qp_reference`` [N].
            barrier_weights: ``analytic_centre_weighted`` / ``smooth_slack``: one barrier
                weight per cable (m,) or lower / upper (2, m).
            stiffness_gain: ``analytic_centre_weighted``: γ, more pretension on stiff cables.
            penalty: ``smooth_slack``: ρ on the wrench error.
            wrench_error_threshold: ``smooth_slack``: continue up to this wrench error
                [N, N·m], else stop.

        Raises:
            RequestInvalid: an argument the wire model refuses (nothing sent).
            ApiError: the server refused (unknown robot, 422, …)."""
        return self._call(
            _Posts.distribute(
                robot_id,
                request,
                _given(
                    method=method,
                    nu=nu,
                    pose=pose,
                    model=model,
                    external_wrench=external_wrench,
                    wrench=wrench,
                    twist=twist,
                    acceleration=acceleration,
                    controller_force=controller_force,
                    t_min=t_min,
                    t_max=t_max,
                    direction=direction,
                    reference=reference,
                    barrier_weights=barrier_weights,
                    stiffness_gain=stiffness_gain,
                    penalty=penalty,
                    wrench_error_threshold=wrench_error_threshold,
                ),
            )
        )

    def solve(
        self,
        request: SolveRequest | None = None,
        *,
        W: Sequence[Sequence[float]] | None = None,
        wrench: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        method: DistributionMethod | None = None,
        nu: float | None = None,
        stiffness: StiffnessModelSpec | dict[str, Any] | None = None,
        reference: Sequence[float] | None = None,
        sotda_form: SotdaForm | None = None,
        grid_resolution: int | None = None,
    ) -> SolveResponse:
        """Tension distribution of a raw problem W t = −w (no robot definition).

        Args:
            request: a whole :class:`SolveRequest` instead of the keywords.
            W: the (d, m) wrench matrix, d ≤ 6 rows.
            wrench: w (d,) [N, N·m].
            t_min, t_max: tension bounds [N], one value or one per cable (both required).
            method: the distribution method (default ``barycenter``).
            nu: ν of the intermediate solution.
            stiffness: the affine stiffness model (SOTDA methods, intermediate, qp_stiffness).
            reference: t_ref for ``qp_reference`` [N].
            sotda_form: the SOTDA form behind ``intermediate``.
            grid_resolution: points per axis of ``sotda_grid``."""
        return self._call(
            _Api.solve(
                request,
                _given(
                    W=W,
                    wrench=wrench,
                    t_min=t_min,
                    t_max=t_max,
                    method=method,
                    nu=nu,
                    stiffness=stiffness,
                    reference=reference,
                    sotda_form=sotda_form,
                    grid_resolution=grid_resolution,
                ),
            )
        )

    def polygon(
        self,
        robot_id: str,
        request: PolygonRequest | None = None,
        *,
        nu: float | None = None,
        pose: Sequence[float] | None = None,
        model: GeometricModel | None = None,
        external_wrench: Sequence[float] | None = None,
        wrench: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        acceleration: Sequence[float] | None = None,
        controller_force: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        direction: Sequence[float] | None = None,
        sotda: PolygonSotda | None = None,
    ) -> PolygonResponse:
        """Feasible polygon (redundancy 2) with barycenter, SO and IS.

        Args:
            robot_id: the robot.
            request: a whole :class:`PolygonRequest` instead of the keywords.
            nu: ν of IS = BM + ν (SO − BM), in [0, 1) (default 0.5).
            pose: [x, y, z, φx, φy, φz] [m, rad] (default: the robot's home pose).
            model: geometric model "I" or "II" (default: the robot's own, named in the answer).
            external_wrench: w_e [N, N·m] (6 values; 3 for a 3-DoF robot's rows).
            wrench: the total wrench to balance (replaces gravity and the rest) [N, N·m].
            twist, acceleration: the platform's motion [m/s, rad/s], [m/s², rad/s²] (dynamics).
            controller_force: f_c [N, N·m].
            t_min, t_max: tension bounds for this call [N], one value or one per cable.
            direction: SOTDA direction d (6 values).
            sotda: the SOTDA form behind SO (default ``sotda_corners``)."""
        return self._call(
            _Posts.polygon(
                robot_id,
                request,
                _given(
                    nu=nu,
                    pose=pose,
                    model=model,
                    external_wrench=external_wrench,
                    wrench=wrench,
                    twist=twist,
                    acceleration=acceleration,
                    controller_force=controller_force,
                    t_min=t_min,
                    t_max=t_max,
                    direction=direction,
                    sotda=sotda,
                ),
            )
        )

    def stiffness(
        self, robot_id: str, request: StiffnessRequest | None = None, **fields: Any
    ) -> StiffnessResponse:
        return self._call(_Posts.stiffness(robot_id, request, fields))

    # workspace
    def workspace(
        self, robot_id: str, request: WorkspaceRequest | None = None, **fields: Any
    ) -> WorkspaceResponse:
        """Synchronous (small) workspace map; ``interference=True`` (and
        ``interference_margin`` [m]) adds the clearance layers."""
        return self._call(_Posts.workspace(robot_id, request, fields))

    def orientation_workspace(
        self, robot_id: str, request: OrientationWorkspaceRequest | None = None, **fields: Any
    ) -> OrientationWorkspaceResponse:
        """Synchronous (small) constant-/total-orientation or max-tilt map (``kind``,
        ``half_angle``, ``rings``, ``azimuths``, ``yaws``, ``interference``, …)."""
        return self._call(_Posts.workspace_orientation(robot_id, request, fields))

    def workspace_plot(
        self, robot_id: str, request: WorkspaceRequest | None = None, **fields: Any
    ) -> bytes:
        """PNG of a synchronous workspace map (with ``interference=True`` over a slice: the
        wrench-feasible, clear and feasible ∧ clear panels with the obstacles hatched)."""
        return self._send(_Posts.workspace_plot(robot_id, request, fields)).content

    def job_plot(self, job_id: str) -> bytes:
        """PNG of a finished workspace job submitted with ``plot=True``."""
        return self.get_bytes(f"/jobs/{job_id}/plot.png")

    def submit_workspace(
        self,
        robot_id: str,
        request: WorkspaceRequest | None = None,
        *,
        region: RegionArg | None = None,
        external_wrench_box: Sequence[Sequence[float]] | None = None,
        acceleration_box: Sequence[Sequence[float]] | None = None,
        remove_cable: int | None = None,
        wrench_closure: bool | None = None,
        model: GeometricModel | None = None,
        tolerance: float | None = None,
        include_points: bool | None = None,
        plot: bool | None = None,
        orientations: Sequence[Sequence[float]] | None = None,
        orientation_mode: Literal["all", "any"] | None = None,
        interference: bool | None = None,
        interference_margin: float | None = None,
    ) -> JobInfo:
        """Workspace map as a job; follow it with :meth:`wait_job`.

        Args:
            robot_id: the robot.
            request: a whole :class:`WorkspaceRequest` instead of the keywords.
            region: ``{"kind": "grid", "shape": [nx, ny, nz]}``, a slice
                ``{"kind": "slice", "axis": "z", "value": 1.5}`` or ``{"kind": "points", …}``
                (default: a 10³ grid over the frame).
            external_wrench_box, acceleration_box: (2, 6) lower/upper corners checked at
                their vertices [N, N·m], [m/s², rad/s²].
            remove_cable: 0-based index of a failed cable.
            wrench_closure: t_max → ∞.
            model: geometric model (default: the robot's own).
            tolerance: [N]; include_points: return the per-point arrays; plot: render a PNG.
            orientations: (K, 3) XYZ Euler [rad] tried at every point;
            orientation_mode: ``all`` (default) or ``any`` of them.
            interference: add the clearance layers (``clear``, ``feasible_and_clear``,
                ``worst_clearance`` per point and their fractions); interference_margin: a
                point is clear when no clearance is below it [m]."""
        return self._call(
            _Posts.workspace_jobs(
                robot_id,
                request,
                _given(
                    region=region,
                    external_wrench_box=external_wrench_box,
                    acceleration_box=acceleration_box,
                    remove_cable=remove_cable,
                    wrench_closure=wrench_closure,
                    model=model,
                    tolerance=tolerance,
                    include_points=include_points,
                    plot=plot,
                    orientations=orientations,
                    orientation_mode=orientation_mode,
                    interference=interference,
                    interference_margin=interference_margin,
                ),
            )
        )

    def submit_orientation_workspace(
        self, robot_id: str, request: OrientationWorkspaceRequest | None = None, **fields: Any
    ) -> JobInfo:
        """Constant-/total-orientation or max-tilt map as a job (``kind``, ``half_angle``,
        ``rings``, ``azimuths``, ``yaws``); its result is an OrientationWorkspaceResponse."""
        return self._call(
            _Api.typed(
                robot_id,
                "workspace/orientation/jobs",
                OrientationWorkspaceRequest,
                JobInfo,
                request,
                fields,
                idempotent=False,
            )
        )

    def point_to_point(
        self, robot_id: str, request: PointToPointRequest | None = None, **fields: Any
    ) -> TrajectoryResponse:
        """Jerk-limited point-to-point trajectory, sampled at the control period."""
        return self._call(_Posts.trajectories_point_to_point(robot_id, request, fields))

    def path_trajectory(
        self, robot_id: str, request: PathRequest | None = None, **fields: Any
    ) -> TrajectoryResponse:
        """Trajectory along a path, G-code or reference path: ``timing="ruckig"`` (jerk-limited,
        default) or ``"time_optimal"`` (fastest with the tensions feasible at every node)."""
        return self._call(_Posts.trajectories_path(robot_id, request, fields))

    def emergency_stop(
        self,
        robot_id: str,
        request: EstopRequest | None = None,
        *,
        state: MotionStateIn | dict[str, Any] | None = None,
        pose: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        strategy: EstopStrategy | None = None,
        max_jerk: float | None = None,
        max_acceleration: float | None = None,
        window: float | None = None,
        feasibility: bool | None = None,
        period: float | None = None,
        model: GeometricModel | None = None,
        mass: float | None = None,
        elastic: bool | None = None,
        include_samples: bool | None = None,
        max_velocity: float | None = None,
        stop_objective: StopObjective | None = None,
        time_weight: float | None = None,
        intervals: int | None = None,
        interference: bool | None = None,
        interference_margin: float | None = None,
    ) -> EstopResponse:
        """Emergency-stop plan from the current state.

        Args:
            robot_id: the robot.
            request: a whole :class:`EstopRequest` instead of the keywords.
            state: the current motion state ({pose, twist, acceleration}); or give
                ``pose`` [m, rad] and ``twist`` [m/s, rad/s] apart.
            strategy: ``time_optimal`` (default), ``window``, ``immediate``,
                ``shortest_feasible`` or ``optimal`` (the optimal-control stop).
            max_jerk, max_acceleration: limits of the deceleration [m/s³], [m/s²].
            window: the stop duration of ``window`` [s].
            feasibility: check the tensions along the stop (default true).
            period: sampling period [s]; model: geometric model; mass: load [kg];
            elastic: elastic cables; include_samples: return the sampled profiles.
            max_velocity, stop_objective, time_weight, intervals: ``optimal`` only: the
                per-axis speed limit [m/s], what it minimises (``distance``, ``time`` or
                ``weighted``), the time weight w of ``weighted``, the jerk intervals.
            interference: also check cables, platform and obstacles along the stop (a stop
                that hits something is not feasible); interference_margin: the clearance it
                must keep [m] (default 0)."""
        return self._call(
            _Posts.emergency_stop(
                robot_id,
                request,
                _given(
                    state=_state(state, pose, twist),
                    strategy=strategy,
                    max_jerk=max_jerk,
                    max_acceleration=max_acceleration,
                    window=window,
                    feasibility=feasibility,
                    period=period,
                    model=model,
                    mass=mass,
                    elastic=elastic,
                    include_samples=include_samples,
                    max_velocity=max_velocity,
                    stop_objective=stop_objective,
                    time_weight=time_weight,
                    intervals=intervals,
                    interference=interference,
                    interference_margin=interference_margin,
                ),
            )
        )

    estop = emergency_stop  # the CLI's name for it

    def estimate_payload(
        self, robot_id: str, request: PayloadRequest | None = None, **fields: Any
    ) -> PayloadResponse:
        """Payload mass and CoM (one shot)."""
        return self._call(_Posts.estimation_payload(robot_id, request, fields))

    def forward_kinematics(
        self, robot_id: str, request: ForwardKinematicsRequest | None = None, **fields: Any
    ) -> ForwardKinematicsResponse:
        """Pose from measured cable lengths."""
        return self._call(_Posts.forward_kinematics(robot_id, request, fields))

    def create_session(
        self, robot_id: str, request: SessionCreateRequest | None = None, **fields: Any
    ) -> SessionInfo:
        """Open a streaming payload-estimation session."""
        return self._call(_Posts.estimation_sessions(robot_id, request, fields))

    def submit_calibration(
        self, robot_id: str, request: CalibrationRequest | None = None, **fields: Any
    ) -> JobInfo:
        """Self-calibration job; follow it with wait_job."""
        return self._call(_Posts.calibration_jobs(robot_id, request, fields))

    def add_samples(self, session_id: str, samples: list[dict[str, Any]]) -> SessionInfo:
        body = SessionUpdateRequest.model_validate({"samples": samples})
        return self._call(
            _Req(
                "POST",
                f"/estimation/sessions/{session_id}/samples",
                SessionInfo,
                _wire(body),
                idempotent=False,
            )
        )

    def get_session(self, session_id: str) -> SessionInfo:
        return self._call(_Req("GET", f"/estimation/sessions/{session_id}", SessionInfo))

    def delete_session(self, session_id: str) -> Deleted:
        return self._call(_Req("DELETE", f"/estimation/sessions/{session_id}", Deleted))

    def calibrations(self, robot_id: str) -> CalibrationList:
        return self._call(_Req("GET", f"/robots/{robot_id}/calibrations", CalibrationList))

    # the model lifecycle
    def model(self, robot_id: str) -> ActiveModelOut:
        """The active model (robot version + payload version) that computes answers."""
        return self._call(_Api.active_model(robot_id))

    def set_payload(self, robot_id: str, **fields: Any) -> PayloadOut:
        """The next payload version: ``mass``/``com``/``inertia`` by hand, or ``estimate``
        {mass, com} of the total; ``reason``, ``expected_version``."""
        return self._call(_Api.set_payload(robot_id, fields))

    def payload_versions(self, robot_id: str) -> PayloadVersions:
        return self._call(_Api.payload_versions(robot_id))

    def rollback_payload(self, robot_id: str, to_version: int, reason: str = "") -> PayloadOut:
        return self._call(_Api.rollback_payload(robot_id, to_version, reason))

    def apply_calibration(
        self,
        robot_id: str,
        calibration_id: str,
        *,
        allow_not_converged: bool = False,
        allow_poorly_determined: bool = False,
        allow_version_change: bool = False,
        reason: str = "",
    ) -> ApplyCalibrationResponse:
        """The next robot version with a stored calibration's exit points (and the diff).

        Each ``allow_*`` lifts one named check (status not converged, exit-point coordinates
        poorly determined, robot changed since the calibration); none lifts a failed one."""
        return self._call(
            _Api.apply_calibration(
                robot_id,
                calibration_id,
                allow_not_converged,
                allow_poorly_determined,
                allow_version_change,
                reason,
            )
        )

    def rollback(self, robot_id: str, to_version: int, reason: str = "") -> RobotDetail:
        return self._call(_Api.rollback(robot_id, to_version, reason))

    def version_diff(self, robot_id: str, a: int, b: int) -> VersionDiff:
        return self._call(_Api.version_diff(robot_id, a, b))

    # jobs
    def job(self, job_id: str) -> JobInfo:
        return self._call(_Api.job(job_id))

    def jobs(self, robot_id: str | None = None) -> JobList:
        return self._call(_Api.jobs(robot_id))

    def job_result(self, job_id: str) -> JobResult:
        return self._call(_Api.job_result(job_id))

    def cancel_job(self, job_id: str) -> JobInfo:
        return self._call(_Api.cancel(job_id))

    def stream_ticket(self, robot_id: str) -> StreamTicket:
        """A single-use ticket to open ``robot_id``'s stream as ``?ticket=`` within seconds
        (for a browser or a process that must not hold the token); needs ``operate``."""
        return self._call(_Api.stream_ticket(robot_id))

    def tokens(self) -> TokenList:
        """Named tokens (admin), never their secrets."""
        return self._call(_Api.tokens())

    def create_token(self, name: str, scopes: list[ScopeName]) -> TokenSecret:
        """A new named token (admin); ``.token`` is shown this once."""
        return self._call(_Api.create_token(name, scopes))

    def rotate_token(self, name: str) -> TokenSecret:
        return self._call(_Api.rotate_token(name))

    def revoke_token(self, name: str) -> TokenOut:
        return self._call(_Api.revoke_token(name))

    def audit(
        self,
        *,
        actor: str | None = None,
        robot_id: str | None = None,
        action: str | None = None,
        limit: int = 100,
    ) -> AuditList:
        """Who acted, newest first (admin)."""
        return self._call(_Api.audit(actor, robot_id, action, limit))

    def wait_job(
        self,
        job_id: str,
        callback: ProgressCallback | None = None,
        *,
        poll: float = 0.1,
        timeout: float | None = None,
    ) -> JobResult:
        """Poll until the job is terminal, calling ``callback(info)`` on each poll; return the
        result or raise :class:`JobFailed` (failed / cancelled) or TimeoutError."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            info = self.job(job_id)
            if callback is not None:
                callback(info)
            if info.state in TERMINAL_STATES:
                if info.state != "succeeded":
                    raise JobFailed(job_id, info.state, info.error)
                return self.job_result(job_id)
            if deadline is not None and time.monotonic() > deadline:
                raise JobTimeout(job_id, info.state, timeout)
            time.sleep(poll)

    # stream
    def stream(
        self,
        robot_id: str,
        *,
        encoding: Encoding = "json",
        method: DistributionMethod | None = None,
        nu: float | None = None,
        model: GeometricModel | None = None,
        deadline: float | None = 0.002,
        transport: StreamTransport | None = None,
        stream_url: str | None = None,
        discover: bool = True,
    ) -> Stream:
        """Open the control stream (a real websocket unless ``transport`` is given).

        Where: ``stream_url`` (an http(s):// base, e.g. behind a proxy), else the server's
        dedicated stream plane when ``/ready`` advertises one (``discover``), else the client's
        base URL.

        Args:
            robot_id: the robot.
            encoding: ``json`` (text frames) or ``msgpack`` (binary frames).
            method: the session's distribution method (a stream method: pseudo_inverse,
                closed_form, closed_form_improved, barycenter, sotda_corners, intermediate).
            nu: ν of the intermediate solution, in [0, 1).
            model: geometric model "I" or "II" (default: the robot's own; the first reply
                names it in ``geometric_model``).
            deadline: seconds a step waits for its reply (StreamTimeout past it; None: no
                limit).
            transport: a StreamTransport to use instead of a websocket (tests).
            stream_url, discover: where to connect (above)."""
        if transport is None:
            port = self.stream_port() if stream_url is None and discover else None
            url = self._stream_url(
                robot_id, {"method": method, "nu": nu, "model": model}, stream_url, port
            )
            if url.startswith("wss://"):
                transport = WebsocketsTransport(url, encoding=encoding, token=self.token)
            else:
                transport = SansIOTransport(url, encoding=encoding, token=self.token)
        return Stream(transport, encoding=encoding, deadline=deadline)

    def stream_port(self) -> int | None:
        """The port of the server's dedicated stream plane (``/ready`` → ``detail.stream_port``),
        or None: streams are served on the HTTP port (or the server could not tell)."""
        try:
            return _advertised_port(self._http.get("/ready", headers=self._headers(None)))
        except httpx.HTTPError:
            return None


@contained
class AsyncClient(_Base):
    """Asynchronous twin of :class:`Client` (same methods, awaitable)."""

    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8000",
        *,
        token: str | None = None,
        transport: httpx.AsyncBaseTransport | None = None,
        timeout: float = 30.0,
        retries: int = 3,
        backoff: float = 0.05,
    ) -> None:
        super().__init__(base_url, token, retries, backoff)
        self._http = httpx.AsyncClient(
            base_url=self.base_url + API_PREFIX,
            transport=transport,
            timeout=timeout,
            headers={"User-Agent": USER_AGENT},
        )

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def _send(self, req: _Req[T]) -> httpx.Response:
        attempts = 1 + (self.retries if req.idempotent else 0)
        delay = self.backoff
        for attempt in range(attempts):
            try:
                response = await self._http.request(
                    req.method,
                    req.path,
                    **_payload(req.body),
                    params=req.params,
                    headers=self._headers(req.headers, req.body),
                )
            except httpx.TransportError as exc:
                if attempt + 1 >= attempts:
                    raise TransportError(str(exc)) from exc
            else:
                if response.status_code not in RETRY_STATUS or attempt + 1 >= attempts:
                    _raise_for(response)
                    return response
            await asyncio.sleep(delay)
            delay *= 2
        raise TransportError("unreachable")  # pragma: no cover

    async def _call(self, req: _Req[T]) -> T:
        response = await self._send(req)
        assert req.model is not None
        return _parse(req.model, response)

    async def get_bytes(self, path: str, params: dict[str, Any] | None = None) -> bytes:
        return (await self._send(_Req("GET", path, None, params=params))).content

    async def request(
        self,
        method: str,
        path: str,
        model: type[T],
        body: dict[str, Any] | None = None,
        *,
        idempotent: bool = True,
    ) -> T:
        return await self._call(_Req(method, path, model, body, idempotent=idempotent))

    async def health(self) -> Health:
        return await self._call(_Req("GET", "/health", Health))

    async def ready(self) -> Health:
        return await self._call(_Req("GET", "/ready", Health))

    async def list_robots(self) -> RobotList:
        return await self._call(_Api.robots())

    async def get_robot(self, robot_id: str, *, version: int | None = None) -> RobotDetail:
        return await self._call(_Api.robot(robot_id, version))

    async def robot_versions(self, robot_id: str) -> RobotVersions:
        return await self._call(_Api.versions(robot_id))

    async def create_robot(
        self,
        definition: dict[str, Any] | None = None,
        *,
        text: str | None = None,
        format: RobotFileFormat = "json",
        robot_id: str | None = None,
    ) -> RobotDetail:
        return await self._call(_Api.create(definition, text, format, robot_id))

    async def update_robot(
        self,
        robot_id: str,
        definition: dict[str, Any] | None = None,
        *,
        text: str | None = None,
        format: RobotFileFormat = "json",
        expected_version: int | None = None,
    ) -> RobotDetail:
        return await self._call(_Api.update(robot_id, definition, text, format, expected_version))

    async def delete_robot(self, robot_id: str, *, expected_version: int | None = None) -> Deleted:
        return await self._call(_Api.delete(robot_id, expected_version))

    async def geometry(
        self, robot_id: str, pose: list[float] | None = None, *, model: GeometricModel | None = None
    ) -> GeometryResponse:
        return await self._call(
            _Api.compute(
                robot_id, "geometry", GeometryResponse, PoseRequest(pose=pose, model=model)
            )
        )

    async def wrench_matrix(
        self, robot_id: str, pose: list[float] | None = None, *, model: GeometricModel | None = None
    ) -> WrenchMatrixResponse:
        return await self._call(
            _Api.compute(
                robot_id, "wrench-matrix", WrenchMatrixResponse, PoseRequest(pose=pose, model=model)
            )
        )

    async def cable_lengths(
        self,
        robot_id: str,
        poses: list[list[float]],
        *,
        model: GeometricModel | None = None,
        method: DistributionMethod = "barycenter",
    ) -> CableLengthsResponse:
        """As :meth:`Client.cable_lengths`."""
        return await self._call(
            _Api.compute(
                robot_id,
                "cable-lengths",
                CableLengthsResponse,
                CableLengthsRequest(poses=poses, model=model, method=method),
            )
        )

    async def clearance(
        self,
        robot_id: str,
        poses: Sequence[Sequence[float]] | None = None,
        *,
        margin: float = 0.0,
        model: GeometricModel | None = None,
        detail: ClearanceDetail = "pairs",
    ) -> ClearanceResponse:
        """Clearances of every cable pair, cable against the platform and cable or platform
        against every obstacle of the robot definition, at poses.

        Args:
            robot_id: the robot.
            poses: poses (N, 6) [m, rad] (default: the robot's home pose).
            margin: a pose interferes when a clearance is below this [m] (default 0).
            model: geometric model "I" or "II" (default: the robot's own).
            detail: "pairs" (every pair's clearance per pose) or "worst" (the smallest only).
        """
        return await self._call(
            _Api.compute(
                robot_id,
                "clearance",
                ClearanceResponse,
                _clearance_request(poses, margin, model, detail),
            )
        )

    async def distribute(
        self,
        robot_id: str,
        request: DistributionRequest | None = None,
        *,
        method: DistributionMethod | None = None,
        nu: float | None = None,
        pose: Sequence[float] | None = None,
        model: GeometricModel | None = None,
        external_wrench: Sequence[float] | None = None,
        wrench: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        acceleration: Sequence[float] | None = None,
        controller_force: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        direction: Sequence[float] | None = None,
        reference: Sequence[float] | None = None,
        barrier_weights: Sequence[float] | Sequence[Sequence[float]] | None = None,
        stiffness_gain: float | None = None,
        penalty: float | None = None,
        wrench_error_threshold: float | None = None,
    ) -> DistributionResponse:
        """Tension distribution at a pose (every method; infeasible is a status, not an error).

        Args:
            robot_id: the robot.
            request: a whole :class:`DistributionRequest` instead of the keywords.
            method: the distribution method (default ``barycenter``).
            nu: ν of the intermediate solution, in [0, 1).
            pose: [x, y, z, φx, φy, φz] [m, rad] (default: the robot's home pose).
            model: geometric model "I" or "II" (default: the robot's own, named in the answer).
            external_wrench: w_e [N, N·m] (6 values; 3 for a 3-DoF robot's rows).
            wrench: the total wrench to balance (replaces gravity and the rest) [N, N·m].
            twist, acceleration: the platform's motion [m/s, rad/s], [m/s², rad/s²] (dynamics).
            controller_force: f_c [N, N·m].
            t_min, t_max: tension bounds for this call [N], one value or one per cable.
            direction: SOTDA direction d (twist space, 6 values).
            reference: t_ref for ``qp_reference`` [N].
            barrier_weights: ``analytic_centre_weighted`` / ``smooth_slack``: one barrier
                weight per cable (m,) or lower / upper (2, m).
            stiffness_gain: ``analytic_centre_weighted``: γ, more pretension on stiff cables.
            penalty: ``smooth_slack``: ρ on the wrench error.
            wrench_error_threshold: ``smooth_slack``: continue up to this wrench error
                [N, N·m], else stop.

        Raises:
            RequestInvalid: an argument the wire model refuses (nothing sent).
            ApiError: the server refused (unknown robot, 422, …)."""
        return await self._call(
            _Posts.distribute(
                robot_id,
                request,
                _given(
                    method=method,
                    nu=nu,
                    pose=pose,
                    model=model,
                    external_wrench=external_wrench,
                    wrench=wrench,
                    twist=twist,
                    acceleration=acceleration,
                    controller_force=controller_force,
                    t_min=t_min,
                    t_max=t_max,
                    direction=direction,
                    reference=reference,
                    barrier_weights=barrier_weights,
                    stiffness_gain=stiffness_gain,
                    penalty=penalty,
                    wrench_error_threshold=wrench_error_threshold,
                ),
            )
        )

    async def solve(
        self,
        request: SolveRequest | None = None,
        *,
        W: Sequence[Sequence[float]] | None = None,
        wrench: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        method: DistributionMethod | None = None,
        nu: float | None = None,
        stiffness: StiffnessModelSpec | dict[str, Any] | None = None,
        reference: Sequence[float] | None = None,
        sotda_form: SotdaForm | None = None,
        grid_resolution: int | None = None,
    ) -> SolveResponse:
        """Tension distribution of a raw problem W t = −w (no robot definition).

        Args:
            request: a whole :class:`SolveRequest` instead of the keywords.
            W: the (d, m) wrench matrix, d ≤ 6 rows.
            wrench: w (d,) [N, N·m].
            t_min, t_max: tension bounds [N], one value or one per cable (both required).
            method: the distribution method (default ``barycenter``).
            nu: ν of the intermediate solution.
            stiffness: the affine stiffness model (SOTDA methods, intermediate, qp_stiffness).
            reference: t_ref for ``qp_reference`` [N].
            sotda_form: the SOTDA form behind ``intermediate``.
            grid_resolution: points per axis of ``sotda_grid``."""
        return await self._call(
            _Api.solve(
                request,
                _given(
                    W=W,
                    wrench=wrench,
                    t_min=t_min,
                    t_max=t_max,
                    method=method,
                    nu=nu,
                    stiffness=stiffness,
                    reference=reference,
                    sotda_form=sotda_form,
                    grid_resolution=grid_resolution,
                ),
            )
        )

    async def polygon(
        self,
        robot_id: str,
        request: PolygonRequest | None = None,
        *,
        nu: float | None = None,
        pose: Sequence[float] | None = None,
        model: GeometricModel | None = None,
        external_wrench: Sequence[float] | None = None,
        wrench: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        acceleration: Sequence[float] | None = None,
        controller_force: Sequence[float] | None = None,
        t_min: float | Sequence[float] | None = None,
        t_max: float | Sequence[float] | None = None,
        direction: Sequence[float] | None = None,
        sotda: PolygonSotda | None = None,
    ) -> PolygonResponse:
        """Feasible polygon (redundancy 2) with barycenter, SO and IS.

        Args:
            robot_id: the robot.
            request: a whole :class:`PolygonRequest` instead of the keywords.
            nu: ν of IS = BM + ν (SO − BM), in [0, 1) (default 0.5).
            pose: [x, y, z, φx, φy, φz] [m, rad] (default: the robot's home pose).
            model: geometric model "I" or "II" (default: the robot's own, named in the answer).
            external_wrench: w_e [N, N·m] (6 values; 3 for a 3-DoF robot's rows).
            wrench: the total wrench to balance (replaces gravity and the rest) [N, N·m].
            twist, acceleration: the platform's motion [m/s, rad/s], [m/s², rad/s²] (dynamics).
            controller_force: f_c [N, N·m].
            t_min, t_max: tension bounds for this call [N], one value or one per cable.
            direction: SOTDA direction d (6 values).
            sotda: the SOTDA form behind SO (default ``sotda_corners``)."""
        return await self._call(
            _Posts.polygon(
                robot_id,
                request,
                _given(
                    nu=nu,
                    pose=pose,
                    model=model,
                    external_wrench=external_wrench,
                    wrench=wrench,
                    twist=twist,
                    acceleration=acceleration,
                    controller_force=controller_force,
                    t_min=t_min,
                    t_max=t_max,
                    direction=direction,
                    sotda=sotda,
                ),
            )
        )

    async def stiffness(
        self, robot_id: str, request: StiffnessRequest | None = None, **fields: Any
    ) -> StiffnessResponse:
        return await self._call(_Posts.stiffness(robot_id, request, fields))

    async def workspace(
        self, robot_id: str, request: WorkspaceRequest | None = None, **fields: Any
    ) -> WorkspaceResponse:
        return await self._call(_Posts.workspace(robot_id, request, fields))

    async def orientation_workspace(
        self, robot_id: str, request: OrientationWorkspaceRequest | None = None, **fields: Any
    ) -> OrientationWorkspaceResponse:
        return await self._call(_Posts.workspace_orientation(robot_id, request, fields))

    async def workspace_plot(
        self, robot_id: str, request: WorkspaceRequest | None = None, **fields: Any
    ) -> bytes:
        return (await self._send(_Posts.workspace_plot(robot_id, request, fields))).content

    async def job_plot(self, job_id: str) -> bytes:
        return await self.get_bytes(f"/jobs/{job_id}/plot.png")

    async def submit_workspace(
        self,
        robot_id: str,
        request: WorkspaceRequest | None = None,
        *,
        region: RegionArg | None = None,
        external_wrench_box: Sequence[Sequence[float]] | None = None,
        acceleration_box: Sequence[Sequence[float]] | None = None,
        remove_cable: int | None = None,
        wrench_closure: bool | None = None,
        model: GeometricModel | None = None,
        tolerance: float | None = None,
        include_points: bool | None = None,
        plot: bool | None = None,
        orientations: Sequence[Sequence[float]] | None = None,
        orientation_mode: Literal["all", "any"] | None = None,
        interference: bool | None = None,
        interference_margin: float | None = None,
    ) -> JobInfo:
        """Workspace map as a job; follow it with :meth:`wait_job`.

        Args:
            robot_id: the robot.
            request: a whole :class:`WorkspaceRequest` instead of the keywords.
            region: ``{"kind": "grid", "shape": [nx, ny, nz]}``, a slice
                ``{"kind": "slice", "axis": "z", "value": 1.5}`` or ``{"kind": "points", …}``
                (default: a 10³ grid over the frame).
            external_wrench_box, acceleration_box: (2, 6) lower/upper corners checked at
                their vertices [N, N·m], [m/s², rad/s²].
            remove_cable: 0-based index of a failed cable.
            wrench_closure: t_max → ∞.
            model: geometric model (default: the robot's own).
            tolerance: [N]; include_points: return the per-point arrays; plot: render a PNG.
            orientations: (K, 3) XYZ Euler [rad] tried at every point;
            orientation_mode: ``all`` (default) or ``any`` of them.
            interference: add the clearance layers (``clear``, ``feasible_and_clear``,
                ``worst_clearance`` per point and their fractions); interference_margin: a
                point is clear when no clearance is below it [m]."""
        return await self._call(
            _Posts.workspace_jobs(
                robot_id,
                request,
                _given(
                    region=region,
                    external_wrench_box=external_wrench_box,
                    acceleration_box=acceleration_box,
                    remove_cable=remove_cable,
                    wrench_closure=wrench_closure,
                    model=model,
                    tolerance=tolerance,
                    include_points=include_points,
                    plot=plot,
                    orientations=orientations,
                    orientation_mode=orientation_mode,
                    interference=interference,
                    interference_margin=interference_margin,
                ),
            )
        )

    async def submit_orientation_workspace(
        self, robot_id: str, request: OrientationWorkspaceRequest | None = None, **fields: Any
    ) -> JobInfo:
        return await self._call(
            _Api.typed(
                robot_id,
                "workspace/orientation/jobs",
                OrientationWorkspaceRequest,
                JobInfo,
                request,
                fields,
                idempotent=False,
            )
        )

    async def point_to_point(
        self, robot_id: str, request: PointToPointRequest | None = None, **fields: Any
    ) -> TrajectoryResponse:
        """Jerk-limited point-to-point trajectory, sampled at the control period."""
        return await self._call(_Posts.trajectories_point_to_point(robot_id, request, fields))

    async def path_trajectory(
        self, robot_id: str, request: PathRequest | None = None, **fields: Any
    ) -> TrajectoryResponse:
        """Trajectory along a path, G-code or reference path: ``timing="ruckig"`` (jerk-limited,
        default) or ``"time_optimal"`` (fastest with the tensions feasible at every node)."""
        return await self._call(_Posts.trajectories_path(robot_id, request, fields))

    async def emergency_stop(
        self,
        robot_id: str,
        request: EstopRequest | None = None,
        *,
        state: MotionStateIn | dict[str, Any] | None = None,
        pose: Sequence[float] | None = None,
        twist: Sequence[float] | None = None,
        strategy: EstopStrategy | None = None,
        max_jerk: float | None = None,
        max_acceleration: float | None = None,
        window: float | None = None,
        feasibility: bool | None = None,
        period: float | None = None,
        model: GeometricModel | None = None,
        mass: float | None = None,
        elastic: bool | None = None,
        include_samples: bool | None = None,
        max_velocity: float | None = None,
        stop_objective: StopObjective | None = None,
        time_weight: float | None = None,
        intervals: int | None = None,
        interference: bool | None = None,
        interference_margin: float | None = None,
    ) -> EstopResponse:
        """Emergency-stop plan from the current state.

        Args:
            robot_id: the robot.
            request: a whole :class:`EstopRequest` instead of the keywords.
            state: the current motion state ({pose, twist, acceleration}); or give
                ``pose`` [m, rad] and ``twist`` [m/s, rad/s] apart.
            strategy: ``time_optimal`` (default), ``window``, ``immediate``,
                ``shortest_feasible`` or ``optimal`` (the optimal-control stop).
            max_jerk, max_acceleration: limits of the deceleration [m/s³], [m/s²].
            window: the stop duration of ``window`` [s].
            feasibility: check the tensions along the stop (default true).
            period: sampling period [s]; model: geometric model; mass: load [kg];
            elastic: elastic cables; include_samples: return the sampled profiles.
            max_velocity, stop_objective, time_weight, intervals: ``optimal`` only: the
                per-axis speed limit [m/s], what it minimises (``distance``, ``time`` or
                ``weighted``), the time weight w of ``weighted``, the jerk intervals.
            interference: also check cables, platform and obstacles along the stop (a stop
                that hits something is not feasible); interference_margin: the clearance it
                must keep [m] (default 0)."""
        return await self._call(
            _Posts.emergency_stop(
                robot_id,
                request,
                _given(
                    state=_state(state, pose, twist),
                    strategy=strategy,
                    max_jerk=max_jerk,
                    max_acceleration=max_acceleration,
                    window=window,
                    feasibility=feasibility,
                    period=period,
                    model=model,
                    mass=mass,
                    elastic=elastic,
                    include_samples=include_samples,
                    max_velocity=max_velocity,
                    stop_objective=stop_objective,
                    time_weight=time_weight,
                    intervals=intervals,
                    interference=interference,
                    interference_margin=interference_margin,
                ),
            )
        )

    estop = emergency_stop  # the CLI's name for it

    async def estimate_payload(
        self, robot_id: str, request: PayloadRequest | None = None, **fields: Any
    ) -> PayloadResponse:
        """Payload mass and CoM (one shot)."""
        return await self._call(_Posts.estimation_payload(robot_id, request, fields))

    async def forward_kinematics(
        self, robot_id: str, request: ForwardKinematicsRequest | None = None, **fields: Any
    ) -> ForwardKinematicsResponse:
        """Pose from measured cable lengths."""
        return await self._call(_Posts.forward_kinematics(robot_id, request, fields))

    async def create_session(
        self, robot_id: str, request: SessionCreateRequest | None = None, **fields: Any
    ) -> SessionInfo:
        """Open a streaming payload-estimation session."""
        return await self._call(_Posts.estimation_sessions(robot_id, request, fields))

    async def submit_calibration(
        self, robot_id: str, request: CalibrationRequest | None = None, **fields: Any
    ) -> JobInfo:
        """Self-calibration job; follow it with wait_job."""
        return await self._call(_Posts.calibration_jobs(robot_id, request, fields))

    async def add_samples(self, session_id: str, samples: list[dict[str, Any]]) -> SessionInfo:
        body = SessionUpdateRequest.model_validate({"samples": samples})
        return await self._call(
            _Req(
                "POST",
                f"/estimation/sessions/{session_id}/samples",
                SessionInfo,
                _wire(body),
                idempotent=False,
            )
        )

    async def get_session(self, session_id: str) -> SessionInfo:
        return await self._call(_Req("GET", f"/estimation/sessions/{session_id}", SessionInfo))

    async def delete_session(self, session_id: str) -> Deleted:
        return await self._call(_Req("DELETE", f"/estimation/sessions/{session_id}", Deleted))

    async def calibrations(self, robot_id: str) -> CalibrationList:
        return await self._call(_Req("GET", f"/robots/{robot_id}/calibrations", CalibrationList))

    async def model(self, robot_id: str) -> ActiveModelOut:
        return await self._call(_Api.active_model(robot_id))

    async def set_payload(self, robot_id: str, **fields: Any) -> PayloadOut:
        return await self._call(_Api.set_payload(robot_id, fields))

    async def payload_versions(self, robot_id: str) -> PayloadVersions:
        return await self._call(_Api.payload_versions(robot_id))

    async def rollback_payload(
        self, robot_id: str, to_version: int, reason: str = ""
    ) -> PayloadOut:
        return await self._call(_Api.rollback_payload(robot_id, to_version, reason))

    async def apply_calibration(
        self,
        robot_id: str,
        calibration_id: str,
        *,
        allow_not_converged: bool = False,
        allow_poorly_determined: bool = False,
        allow_version_change: bool = False,
        reason: str = "",
    ) -> ApplyCalibrationResponse:
        """As :meth:`Client.apply_calibration`."""
        return await self._call(
            _Api.apply_calibration(
                robot_id,
                calibration_id,
                allow_not_converged,
                allow_poorly_determined,
                allow_version_change,
                reason,
            )
        )

    async def rollback(self, robot_id: str, to_version: int, reason: str = "") -> RobotDetail:
        return await self._call(_Api.rollback(robot_id, to_version, reason))

    async def version_diff(self, robot_id: str, a: int, b: int) -> VersionDiff:
        return await self._call(_Api.version_diff(robot_id, a, b))

    async def job(self, job_id: str) -> JobInfo:
        return await self._call(_Api.job(job_id))

    async def jobs(self, robot_id: str | None = None) -> JobList:
        return await self._call(_Api.jobs(robot_id))

    async def job_result(self, job_id: str) -> JobResult:
        return await self._call(_Api.job_result(job_id))

    async def cancel_job(self, job_id: str) -> JobInfo:
        return await self._call(_Api.cancel(job_id))

    async def stream_ticket(self, robot_id: str) -> StreamTicket:
        """See :meth:`Client.stream_ticket`."""
        return await self._call(_Api.stream_ticket(robot_id))

    async def tokens(self) -> TokenList:
        return await self._call(_Api.tokens())

    async def create_token(self, name: str, scopes: list[ScopeName]) -> TokenSecret:
        return await self._call(_Api.create_token(name, scopes))

    async def rotate_token(self, name: str) -> TokenSecret:
        return await self._call(_Api.rotate_token(name))

    async def revoke_token(self, name: str) -> TokenOut:
        return await self._call(_Api.revoke_token(name))

    async def audit(
        self,
        *,
        actor: str | None = None,
        robot_id: str | None = None,
        action: str | None = None,
        limit: int = 100,
    ) -> AuditList:
        return await self._call(_Api.audit(actor, robot_id, action, limit))

    async def wait_job(
        self,
        job_id: str,
        callback: ProgressCallback | None = None,
        *,
        poll: float = 0.1,
        timeout: float | None = None,
    ) -> JobResult:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            info = await self.job(job_id)
            if callback is not None:
                callback(info)
            if info.state in TERMINAL_STATES:
                if info.state != "succeeded":
                    raise JobFailed(job_id, info.state, info.error)
                return await self.job_result(job_id)
            if deadline is not None and time.monotonic() > deadline:
                raise JobTimeout(job_id, info.state, timeout)
            await asyncio.sleep(poll)

    def stream(
        self,
        robot_id: str,
        *,
        encoding: Encoding = "json",
        method: DistributionMethod | None = None,
        nu: float | None = None,
        model: GeometricModel | None = None,
        deadline: float | None = 0.002,
        stream_url: str | None = None,
        discover: bool = True,
    ) -> _AsyncStreamOpener:
        """The control stream, opened with ``async with client.stream(...) as s`` (then
        ``await s.step(state)``); where it connects: as :meth:`Client.stream`.

        Args:
            robot_id: the robot.
            encoding: ``json`` (text frames) or ``msgpack`` (binary frames).
            method: the session's distribution method (a stream method: pseudo_inverse,
                closed_form, closed_form_improved, barycenter, sotda_corners, intermediate).
            nu: ν of the intermediate solution, in [0, 1).
            model: geometric model "I" or "II" (default: the robot's own; the first reply
                names it in ``geometric_model``).
            deadline: seconds a step waits for its reply (StreamTimeout past it; None: no
                limit).
            stream_url, discover: where to connect (as :meth:`Client.stream`)."""
        return _AsyncStreamOpener(
            self,
            robot_id,
            {"method": method, "nu": nu, "model": model},
            encoding,
            deadline,
            stream_url,
            discover,
        )

    async def stream_port(self) -> int | None:
        """The port of the server's dedicated stream plane, or None (see Client.stream_port)."""
        try:
            return _advertised_port(await self._http.get("/ready", headers=self._headers(None)))
        except httpx.HTTPError:
            return None


@contained
class _AsyncStreamOpener:
    """``async with`` target of :meth:`AsyncClient.stream`: discovers the stream plane (an
    awaited ``/ready``), then opens an :class:`AsyncStream`."""

    def __init__(
        self,
        client: AsyncClient,
        robot_id: str,
        query: dict[str, Any],
        encoding: Encoding,
        deadline: float | None,
        stream_url: str | None,
        discover: bool,
    ) -> None:
        self._args = (client, robot_id, query, encoding, deadline, stream_url, discover)
        self._stream: AsyncStream | None = None

    async def __aenter__(self) -> AsyncStream:
        client, robot_id, query, encoding, deadline, stream_url, discover = self._args
        port = await client.stream_port() if stream_url is None and discover else None
        url = client._stream_url(robot_id, query, stream_url, port)
        self._stream = AsyncStream(url, encoding=encoding, token=client.token, deadline=deadline)
        await self._stream.open()
        return self._stream

    async def __aexit__(self, *exc: object) -> None:
        if self._stream is not None:
            await self._stream.close()


def _clearance_request(
    poses: Sequence[Sequence[float]] | None,
    margin: float,
    model: GeometricModel | None,
    detail: ClearanceDetail,
) -> ClearanceRequest:
    return ClearanceRequest(
        poses=None if poses is None else [list(p) for p in poses],
        margin=margin,
        model=model,
        detail=detail,
    )
