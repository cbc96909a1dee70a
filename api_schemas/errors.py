"""Every error code the service answers, with its HTTP status: the one table the server raises
from, the documentation lists and the client reads.

    from api_schemas.errors import ErrorCode
    ErrorCode.NOT_FOUND.status        # 404
    ErrorCode("rate_limited").status  # 429

A code names one cause and always travels with the same status; a status may carry several codes
(422 is ``invalid_input``, ``unsupported``, ``out_of_range`` or ``undefined_result``). The stream
answers a message it could not serve with one of these codes too (``malformed``,
``invalid_input``, ``internal_error``), without an HTTP status.
"""

from __future__ import annotations

from enum import StrEnum


class ErrorCode(StrEnum):
    """A machine-readable error code (``error.code`` of every 4xx/5xx body) with its HTTP
    ``status`` and what it means."""

    status: int
    meaning: str

    def __new__(cls, code: str, status: int, meaning: str) -> ErrorCode:
        member = str.__new__(cls, code)
        member._value_ = code
        member.status = status
        member.meaning = meaning
        return member

    INVALID_INPUT = (
        "invalid_input",
        422,
        "pydantic validation (`field` is the dotted path, e.g. "
        "`cables[3].exit_point`) and domain input errors (`field` names the input)",
    )
    UNSUPPORTED = (
        "unsupported",
        422,
        "this robot or method cannot be asked this (e.g. a polygon method at "
        "redundancy ≠ 2 → `method`); the message says why",
    )
    OUT_OF_RANGE = ("out_of_range", 422, "inputs outside the numerically representable range")
    UNDEFINED_RESULT = (
        "undefined_result",
        422,
        "the answer would hold NaN/inf where its schema requires a number; "
        "`field` names the input that caused it",
    )
    MALFORMED = (
        "malformed",
        400,
        "a stream message that cannot be decoded (the stream only: its reply says "
        "`action: emergency_stop`)",
    )
    UNAUTHORIZED = (
        "unauthorized",
        401,
        "missing, wrong, rotated or revoked token (`WWW-Authenticate: Bearer`)",
    )
    FORBIDDEN = ("forbidden", 403, "a mutation off loopback while no token is configured")
    INSUFFICIENT_SCOPE = (
        "insufficient_scope",
        403,
        "the token lacks the route's scope (`WWW-Authenticate: Bearer "
        'error="insufficient_scope"`), or the job is another caller\'s',
    )
    READ_ONLY = ("read_only", 403, "mutation of a built-in robot (a preset)")
    NOT_FOUND = (
        "not_found",
        404,
        "unknown robot (`field: robot_id`), job, session, token, calibration; a robot "
        "or payload version the robot does not have (`field` names the version field)",
    )
    METHOD_NOT_ALLOWED = ("method_not_allowed", 405, "the route does not take this HTTP method")
    VERSION_CONFLICT = (
        "version_conflict",
        409,
        "the stored version is not the one the request names (stale `If-Match`)",
    )
    CONFLICT = ("conflict", 409, "a token of this name exists already")
    NOT_FINISHED = ("not_finished", 409, "a job's result asked for before the job succeeded")
    LIMIT_EXCEEDED = (
        "limit_exceeded",
        413,
        "body size (POST / PUT / PATCH: GET and DELETE bodies are not read), batch "
        "size, grid size, sample count (`field` names the limited input)",
    )
    RATE_LIMITED = (
        "rate_limited",
        429,
        "per-caller rate or concurrency limit of an expensive route, or too many "
        "unused stream tickets (`Retry-After`)",
    )
    QUEUE_FULL = (
        "queue_full",
        429,
        "too many queued or running jobs, in total or for this caller (`Retry-After`)",
    )
    BUDGET_EXCEEDED = (
        "budget_exceeded",
        503,
        "a synchronous map or trajectory past `CDPR_SYNC_BUDGET_S` (submit the job route instead)",
    )
    INTERNAL_ERROR = (
        "internal_error",
        500,
        "anything else: logged once with its trace under a `request_id`, which the "
        "body carries and the `X-Request-ID` header repeats; no stack trace",
    )
    HTTP_ERROR = ("http_error", 400, "another refusal at the HTTP level (its own status)")


def code_for_status(status: int) -> ErrorCode:
    """The code of a refusal that carries only an HTTP status (the framework's own)."""
    return _BY_STATUS.get(status, ErrorCode.HTTP_ERROR)


_BY_STATUS = {
    401: ErrorCode.UNAUTHORIZED,
    403: ErrorCode.FORBIDDEN,
    404: ErrorCode.NOT_FOUND,
    405: ErrorCode.METHOD_NOT_ALLOWED,
    413: ErrorCode.LIMIT_EXCEEDED,
}

__all__ = ["ErrorCode", "code_for_status"]
