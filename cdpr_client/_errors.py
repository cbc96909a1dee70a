"""Client exceptions.

CdprClientError
├── RequestInvalid        the arguments fail the wire model (checked before sending; also
│                         a ValueError): ``field``, ``errors``
├── ResponseInvalid       the server's answer is not what the API promises
├── ApiError              the server answered 4xx/5xx (status, code, field, message)
├── TransportError        the server could not be reached (after retries)
├── JobFailed             a job ended failed or cancelled
├── JobTimeout            ``wait_job(timeout=)`` ran out (also a TimeoutError)
└── StreamError
    ├── StreamTimeout     no reply within the step deadline
    ├── StreamReplyError  the server answered this message with an error reply
    └── StreamClosed      the connection is gone
"""

from __future__ import annotations

from typing import Any

from api_schemas.errors import ErrorCode


class CdprClientError(Exception):
    """Base of every client error."""


class RequestInvalid(CdprClientError, ValueError):
    """Arguments the wire model refuses; nothing was sent. ``field`` is the dotted path of the
    first bad value (``pose.0``), ``errors`` pydantic's list of every error."""

    def __init__(
        self, message: str, field: str | None = None, errors: list[dict[str, Any]] | None = None
    ) -> None:
        super().__init__(
            f"invalid input: {field}: {message}" if field else f"invalid input: {message}"
        )
        self.message = message
        self.field = field
        self.errors = errors or []


class ResponseInvalid(CdprClientError):
    """An answer that does not parse as the documented response (a proxy's error page, a
    server of another version)."""


class ApiError(CdprClientError):
    """The server's refusal: HTTP ``status``, ``code`` as sent, ``message``, the ``field`` it
    is about; ``error_code`` is the code as an :class:`api_schemas.errors.ErrorCode` (None for
    a code this client does not know, e.g. a proxy's answer)."""

    def __init__(self, status: int, code: str, message: str, field: str | None = None) -> None:
        super().__init__(f"{status} {code}: {message}" + (f" (field {field})" if field else ""))
        self.status = status
        self.code = code
        self.message = message
        self.field = field
        known = ErrorCode._value2member_map_.get(code)
        self.error_code = known if isinstance(known, ErrorCode) else None


class TransportError(CdprClientError):
    pass


class JobFailed(CdprClientError):
    def __init__(self, job_id: str, state: str, error: str | None) -> None:
        super().__init__(f"job {job_id} {state}: {error or ''}".rstrip(": "))
        self.job_id = job_id
        self.state = state
        self.error = error


class JobTimeout(CdprClientError, TimeoutError):
    def __init__(self, job_id: str, state: str, timeout: float | None) -> None:
        super().__init__(f"job {job_id} still {state} after {timeout} s")
        self.job_id = job_id
        self.state = state
        self.timeout = timeout


class StreamError(CdprClientError):
    pass


class StreamTimeout(StreamError):
    def __init__(self, seq: int, deadline: float) -> None:
        super().__init__(f"no reply to seq {seq} within {deadline * 1e3:.3f} ms")
        self.seq = seq
        self.deadline = deadline


class StreamReplyError(StreamError):
    def __init__(self, seq: int | None, code: str, message: str, field: str | None) -> None:
        super().__init__(f"seq {seq}: {code}: {message}" + (f" (field {field})" if field else ""))
        self.seq = seq
        self.code = code
        self.message = message
        self.field = field


class StreamClosed(StreamError):
    pass
