"""Every error the service answers, mapped to HTTP in one place.

    Exception
    ├── CdprError (models/errors.py)        422, ``field`` names the input (UnsupportedError too)
    ├── RegistryError (service/registry.py) 422
    │   ├── RobotNotFound                   404
    │   ├── VersionConflict                 409
    │   └── ReadOnlyRobot                   403
    ├── ServiceError (here)                 its own status: 401/403 auth, 404 job, 413 limits
    ├── RequestValidationError (FastAPI)    422, field = dotted location of the first error
    ├── OverflowError, FloatingPointError   422 out_of_range (pathological magnitudes)
    ├── HTTPException (Starlette)           its status
    └── anything else                       500 "internal error" (logged; no stack trace sent)

Infeasible physics is not an error: those answers are 200 with a ``status``.
Bodies are :class:`api_schemas.ErrorResponse`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from api_schemas.common import ErrorDetail, ErrorResponse
from models.errors import CdprError, UnsupportedError
from service.registry import ReadOnlyRobot, RegistryError, RobotNotFound, VersionConflict

log = logging.getLogger("cdpr.errors")


class ServiceError(Exception):
    def __init__(self, status: int, code: str, message: str, field: str | None = None,
                 headers: dict[str, str] | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.field = field
        self.headers = headers


def not_found(message: str, field: str | None = None) -> ServiceError:
    return ServiceError(404, "not_found", message, field)


def limit_exceeded(message: str, field: str | None = None) -> ServiceError:
    return ServiceError(413, "limit_exceeded", message, field)


def _body(code: str, message: str, field: str | None,
          errors: Sequence[ErrorDetail] = ()) -> dict[str, Any]:
    detail = ErrorDetail(code=code, message=message, field=field)
    return ErrorResponse(error=detail, errors=list(errors) or [detail]).model_dump()


def error_response(status: int, code: str, message: str, field: str | None = None,
                   errors: Sequence[ErrorDetail] = (),
                   headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(_body(code, message, field, errors), status_code=status, headers=headers)


_TYPE_TAGS = frozenset({"float", "int", "str", "bool", "list", "dict", "none"})


def _is_field_part(p: Any) -> bool:
    """Drop pydantic's union-member tags ('constrained-float', 'list[...]', 'function-after')."""
    if isinstance(p, int):
        return True
    s = str(p)
    return s not in ("body", "query", "path", "header") and s not in _TYPE_TAGS and not any(
        ch in s for ch in "-[]() ")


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
        details.append(ErrorDetail(code="invalid_input", message=str(msg), field=loc_to_field(loc)))
    return details


def map_exception(exc: BaseException) -> tuple[int, str, str, str | None]:
    """(status, code, message, field) for a domain or service exception."""
    if isinstance(exc, ServiceError):
        return exc.status, exc.code, exc.message, exc.field
    if isinstance(exc, RobotNotFound):
        return 404, "not_found", exc.message, exc.field
    if isinstance(exc, VersionConflict):
        return 409, "version_conflict", exc.message, exc.field
    if isinstance(exc, ReadOnlyRobot):
        return 403, "read_only", exc.message, exc.field
    if isinstance(exc, RegistryError):
        return 422, "invalid_input", exc.message, exc.field
    if isinstance(exc, UnsupportedError):
        return 422, "unsupported", exc.message, exc.field
    if isinstance(exc, CdprError):
        return 422, "invalid_input", exc.message, exc.field
    if isinstance(exc, OverflowError | FloatingPointError):
        return 422, "out_of_range", "inputs outside the numerically representable range", None
    return 500, "internal_error", "internal error", None


def install_error_handlers(app: FastAPI) -> None:
    async def on_domain(request: Request, exc: Exception) -> JSONResponse:
        status, code, message, field = map_exception(exc)
        headers = exc.headers if isinstance(exc, ServiceError) else None
        return error_response(status, code, message, field, headers=headers)

    async def on_validation(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        details = validation_details(exc.errors())
        first = details[0] if details else ErrorDetail(code="invalid_input", message="invalid")
        return error_response(422, "invalid_input", first.message, first.field, details)

    async def on_http(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        code = {401: "unauthorized", 403: "forbidden", 404: "not_found",
                405: "method_not_allowed", 413: "limit_exceeded"}.get(exc.status_code, "http_error")
        return error_response(exc.status_code, code, str(exc.detail), None,
                              headers=getattr(exc, "headers", None))

    async def on_unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
        return error_response(500, "internal_error", "internal error", None)

    for cls in (ServiceError, RegistryError, CdprError, OverflowError, FloatingPointError):
        app.add_exception_handler(cls, on_domain)
    app.add_exception_handler(RequestValidationError, on_validation)
    app.add_exception_handler(StarletteHTTPException, on_http)
    app.add_exception_handler(Exception, on_unexpected)
