"""Every error the service answers, mapped to HTTP in one place.

    Exception
    ├── CdprError (models/errors.py)        422, ``field`` names the input (UnsupportedError too)
    ├── RegistryError (service/registry.py) 422
    │   ├── RobotNotFound                   404
    │   ├── VersionConflict                 409
    │   └── ReadOnlyRobot                   403
    ├── ServiceError (here)                 its own status: 401/403 auth, 404 job, 413 limits
    │   └── UndefinedResult                 422 ``undefined_result``: the answer would hold a
    │                                       non-finite number (e.g. the direction of a cable of
    │                                       zero length); ``field`` names the input that caused it
    ├── RequestValidationError (FastAPI)    422, field = dotted location of the first error
    ├── OverflowError, FloatingPointError   422 out_of_range (pathological magnitudes)
    ├── HTTPException (Starlette)           its status
    └── anything else                       500 ``internal_error`` with a ``request_id`` (body and
                                            ``X-Request-ID`` header), logged once with its trace

Physics is not an error: infeasible, singular or unstable answers are 200 with a ``status``. A
failure of a numerical library inside a solver (numpy ``LinAlgError``, cvxpy / proxsuite /
clarabel / casadi errors, ``FloatingPointError`` …, see :func:`is_solver_failure`) on a route that
answers a distribution becomes a 200 with ``status: "solver_error"`` and
``action: "emergency_stop"`` (service/routes/tension.py); anywhere else it is a 500 as above.

Unexpected errors are answered by :class:`UnexpectedErrorMiddleware`, not by an exception handler
on ``Exception``: Starlette's ``ServerErrorMiddleware`` re-raises after calling such a handler, so
uvicorn logged every 500 a second time and closed the keep-alive connection (the client's next
request on it was reset). The middleware answers and does not re-raise: the 500 is an ordinary
response and the connection stays usable.

Bodies are :class:`api_schemas.ErrorResponse`.
"""

from __future__ import annotations

import contextvars
import logging
import re
import sys
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api_schemas.common import ErrorDetail, ErrorResponse
from api_schemas.errors import ErrorCode, code_for_status
from models.errors import CdprError, UnsupportedError
from service.registry import ReadOnlyRobot, RegistryError, RobotNotFound, VersionConflict
from service.security.tokens import TokenError

log = logging.getLogger("cdpr.errors")

REQUEST_ID_HEADER = "X-Request-ID"
_REQUEST_ID_OK = re.compile(r"^[A-Za-z0-9._:-]{1,64}$")
_request_id: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "cdpr_request_id", default=None
)


class ServiceError(Exception):
    """An error answered with ``code``'s status (api_schemas/errors.py), ``message`` and the
    ``field`` it is about."""

    def __init__(
        self,
        code: ErrorCode,
        message: str,
        field: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.status = code.status
        self.code = code
        self.message = message
        self.field = field
        self.headers = headers


class UndefinedResult(ServiceError):
    """The answer would hold NaN/inf where its schema requires a number (422, never null)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(ErrorCode.UNDEFINED_RESULT, message, field)


def not_found(message: str, field: str | None = None) -> ServiceError:
    return ServiceError(ErrorCode.NOT_FOUND, message, field)


def limit_exceeded(message: str, field: str | None = None) -> ServiceError:
    return ServiceError(ErrorCode.LIMIT_EXCEEDED, message, field)


# -- numerical-library failures ------------------------------------------------------------
_SOLVER_MODULES = (
    "numpy",
    "scipy",
    "cvxpy",
    "proxsuite",
    "clarabel",
    "casadi",
    "ruckig",
    "qpoases",
    "osqp",
    "ecos",
    "scs",
)


def is_solver_failure(exc: BaseException) -> bool:
    """True for an exception a numerical library raised from inside a solver: numpy's
    ``LinAlgError``, arithmetic errors, ``ValueError`` / ``RuntimeError`` (how cvxpy, proxsuite
    and casadi report bad data or no convergence) and any exception class defined in one of
    those libraries. Input errors (:class:`CdprError`) and service errors are not."""
    if isinstance(exc, CdprError | ServiceError | RegistryError):
        return False
    if isinstance(exc, np.linalg.LinAlgError | ArithmeticError | ValueError | RuntimeError):
        return True
    return type(exc).__module__.split(".")[0] in _SOLVER_MODULES


# -- request ids ---------------------------------------------------------------------------
def current_request_id() -> str:
    """The id of the HTTP request being answered (set by :class:`UnexpectedErrorMiddleware`;
    a fresh one outside a request)."""
    return _request_id.get() or uuid.uuid4().hex


def _incoming_request_id(scope: Scope) -> str:
    for name, value in scope.get("headers", ()):
        if name == b"x-request-id":
            text = value.decode("latin-1")
            if _REQUEST_ID_OK.match(text):
                return text
    return uuid.uuid4().hex


# -- bodies --------------------------------------------------------------------------------
def _body(
    code: str,
    message: str,
    field: str | None,
    errors: Sequence[ErrorDetail] = (),
    request_id: str | None = None,
) -> dict[str, Any]:
    detail = ErrorDetail(code=code, message=message, field=field)
    return ErrorResponse(
        error=detail, errors=list(errors) or [detail], request_id=request_id
    ).model_dump(exclude_none=request_id is None)


def error_response(
    status: int,
    code: str,
    message: str,
    field: str | None = None,
    errors: Sequence[ErrorDetail] = (),
    headers: dict[str, str] | None = None,
    request_id: str | None = None,
) -> JSONResponse:
    if request_id is not None:
        headers = {**(headers or {}), REQUEST_ID_HEADER: request_id}
    return JSONResponse(
        _body(code, message, field, errors, request_id), status_code=status, headers=headers
    )


_TYPE_TAGS = frozenset({"float", "int", "str", "bool", "list", "dict", "none"})


def _is_field_part(p: Any) -> bool:
    """Drop pydantic's union-member tags ('constrained-float', 'list[...]', 'function-after')."""
    if isinstance(p, int):
        return True
    s = str(p)
    return (
        s not in ("body", "query", "path", "header")
        and s not in _TYPE_TAGS
        and not any(ch in s for ch in "-[]() ")
    )


def loc_to_field(loc: Sequence[Any]) -> str:
    """('body', 'cables', 3, 'exit_point') -> 'cables[3].exit_point'."""
    parts = [p for p in loc if _is_field_part(p)]
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or (str(loc[0]) if loc else "<request>")


def validation_details(errors: Sequence[Any]) -> list[ErrorDetail]:
    details = []
    for e in errors:
        loc = e.get("loc", ()) if isinstance(e, dict) else ()
        msg = e.get("msg", "invalid") if isinstance(e, dict) else str(e)
        details.append(
            ErrorDetail(code=ErrorCode.INVALID_INPUT, message=str(msg), field=loc_to_field(loc))
        )
    return details


#: domain exception -> (HTTP status, error code), most specific class first; the message and the
#: field are the exception's own
_CODE_OF: tuple[tuple[type[CdprError | RegistryError], ErrorCode], ...] = (
    (RobotNotFound, ErrorCode.NOT_FOUND),
    (VersionConflict, ErrorCode.VERSION_CONFLICT),
    (ReadOnlyRobot, ErrorCode.READ_ONLY),
    (RegistryError, ErrorCode.INVALID_INPUT),
    (UnsupportedError, ErrorCode.UNSUPPORTED),
    (CdprError, ErrorCode.INVALID_INPUT),
)
#: TokenError.code -> error code; any other code is an invalid input
_TOKEN_CODE = {"not_found": ErrorCode.NOT_FOUND, "conflict": ErrorCode.CONFLICT}


def map_exception(exc: BaseException) -> tuple[int, ErrorCode, str, str | None]:
    """(status, code, message, field) for a domain or service exception."""
    if isinstance(exc, ServiceError):
        return exc.status, exc.code, exc.message, exc.field
    if isinstance(exc, TokenError):  # a token operation: the field is always the token's name
        code = _TOKEN_CODE.get(exc.code, ErrorCode.INVALID_INPUT)
        return code.status, code, exc.message, "name"
    for cls, code in _CODE_OF:
        if isinstance(exc, cls):
            return code.status, code, exc.message, exc.field
    if isinstance(exc, OverflowError | FloatingPointError):
        return (
            422,
            ErrorCode.OUT_OF_RANGE,
            "inputs outside the numerically representable range",
            None,
        )
    return 500, ErrorCode.INTERNAL_ERROR, "internal error", None


class UnexpectedErrorMiddleware:
    """Pure-ASGI: an exception that escapes the app becomes a JSON 500 with a request id, logged
    once; nothing is re-raised, so the server keeps the keep-alive connection (see the module
    docstring). The request id is the client's ``X-Request-ID`` when it is a plain token of at
    most 64 characters, else a fresh uuid4 hex."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request_id = _incoming_request_id(scope)
        token = _request_id.set(request_id)
        started = False

        async def send_wrapper(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        except Exception as exc:
            log.error(
                "unhandled error on %s %s",
                scope.get("method"),
                scope.get("path"),
                exc_info=exc,
                extra={"request_id": request_id},
            )
            if not started:  # else the answer is half sent: nothing more can be said on it
                response = error_response(
                    500, ErrorCode.INTERNAL_ERROR, "internal error", request_id=request_id
                )
                await response(scope, receive, send)
        finally:
            _request_id.reset(token)


TABLE_START = "<!-- error table: generated by `python -m service.errors --write "
TABLE_END = "<!-- end of the error table -->"


def error_table() -> str:
    """The Markdown table of every error code (api_schemas/errors.py): status, code, when."""
    rows = ["| status | code | when |", "|---|---|---|"]
    for code in sorted(ErrorCode, key=lambda c: (c is ErrorCode.MALFORMED, c.status, c.value)):
        status = "stream" if code is ErrorCode.MALFORMED else str(code.status)
        meaning = code.meaning.replace("|", "\\|")
        rows.append(f"| {status} | `{code.value}` | {meaning} |")
    return "\n".join(rows)


def write_table(path: Path) -> bool:
    """Replace the generated table in ``path`` (between its markers); True when it changed."""
    text = path.read_text(encoding="utf-8")
    body_start = text.index("\n", text.index(TABLE_START)) + 1
    end = text.index(TABLE_END)
    new = text[:body_start] + error_table() + "\n" + text[end:]
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def install_error_handlers(app: FastAPI) -> None:
    """Handlers for the mapped exceptions; unexpected ones are left to
    :class:`UnexpectedErrorMiddleware` (added by service/app.py)."""

    async def on_domain(request: Request, exc: Exception) -> JSONResponse:
        status, code, message, field = map_exception(exc)
        headers = exc.headers if isinstance(exc, ServiceError) else None
        return error_response(status, code, message, field, headers=headers)

    async def on_validation(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        details = validation_details(exc.errors())
        first = (
            details[0] if details else ErrorDetail(code=ErrorCode.INVALID_INPUT, message="invalid")
        )
        return error_response(422, ErrorCode.INVALID_INPUT, first.message, first.field, details)

    async def on_http(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        code = code_for_status(exc.status_code)
        return error_response(
            exc.status_code, code, str(exc.detail), None, headers=getattr(exc, "headers", None)
        )

    for cls in (
        ServiceError,
        RegistryError,
        CdprError,
        TokenError,
        OverflowError,
        FloatingPointError,
    ):
        app.add_exception_handler(cls, on_domain)
    app.add_exception_handler(RequestValidationError, on_validation)
    app.add_exception_handler(StarletteHTTPException, on_http)


if __name__ == "__main__":  # python -m service.errors [--write docs/service.md]
    if len(sys.argv) == 3 and sys.argv[1] == "--write":
        print("updated" if write_table(Path(sys.argv[2])) else "up to date")
    else:
        print(error_table())
