"""Make the OpenAPI say what errors really look like (every 4xx/5xx body is an ErrorResponse).

FastAPI documents only 200 and a 422 of its own shape (``HTTPValidationError {detail}``); this
service answers every error with :class:`api_schemas.ErrorResponse` ``{error, errors,
request_id}`` (service/errors.py). :func:`document_errors` rewrites the schema once, after the
routes (and the security marks of service/auth.py) are in:

* 422 points to ErrorResponse; FastAPI's ``HTTPValidationError`` / ``ValidationError`` go;
* every operation documents 500 (internal error, with ``request_id``);
* an operation with a request body: 413 (body over ``CDPR_MAX_REQUEST_BYTES`` or a size limit
  of the request), and POSTs that compute: 429 (queue / per-token limits, ``Retry-After``) and
  503 (not ready, or past the server's time budget for a synchronous request);
* an operation with a path parameter: 404 (no such robot / job / session / token);
* PUT / DELETE of robots, robot creation and job results: 409 (stale ``If-Match``, duplicate
  id, job not finished);
* the 401 / 403 that service/auth.py adds get the ErrorResponse body.

The route table below is the one place these rules live; ``tests/service/test_service_openapi_
errors.py`` checks real error answers against it.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

from api_schemas.common import ErrorResponse

REF = "#/components/schemas/{model}"
DESCRIPTIONS = {
    "401": "missing or invalid token",
    "403": "the token lacks the scope, or the robot is read-only",
    "404": "no such resource (robot, job, session, token)",
    "409": "conflict: stale If-Match version, or the job has not finished",
    "413": "request too large (body size or a per-request limit; use the job route)",
    "422": "invalid input: `error.field` names the offending field",
    "429": "too many requests or jobs queued: retry after `Retry-After` seconds",
    "500": "internal error: logged under `request_id` (also the X-Request-ID header)",
    "503": "not ready (warming up) or past the time budget of a synchronous request",
}
_FASTAPI_ERROR_SCHEMAS = ("HTTPValidationError", "ValidationError")


def _content() -> dict[str, Any]:
    return {"application/json": {"schema": {"$ref": REF.format(model="ErrorResponse")}}}


def error_statuses(method: str, path: str, has_body: bool) -> set[str]:
    """The error statuses an operation documents (besides any already there)."""
    out = {"500"}
    if has_body:
        out |= {"413", "422"}
        if method == "post":
            out |= {"429", "503"}
    if "{" in path:
        out.add("404")
    if (method in ("put", "delete") and "/robots/" in path) or path.endswith("/result") or (
            method == "post" and path.endswith("/robots")):  # stale version, unfinished job,
        out.add("409")                                        # duplicate robot id
    return out


def _rewrite(schema: dict[str, Any]) -> dict[str, Any]:
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    error_schema = ErrorResponse.model_json_schema(ref_template=REF)
    components.update(error_schema.pop("$defs", {}))
    components["ErrorResponse"] = error_schema
    for name in _FASTAPI_ERROR_SCHEMAS:
        components.pop(name, None)
    for path, item in schema.get("paths", {}).items():
        for method, op in item.items():
            if not isinstance(op, dict) or method in ("parameters", "summary", "description"):
                continue
            responses = op.setdefault("responses", {})
            has_body = "requestBody" in op or "422" in responses
            for status in error_statuses(method, path, has_body) | {
                    s for s in responses if s[0] in "45"}:
                entry = responses.setdefault(status, {})
                entry.setdefault("description", DESCRIPTIONS.get(status, "error"))
                entry["content"] = _content()
    return schema


def document_errors(app: FastAPI) -> None:
    """Wrap ``app.openapi`` so the schema documents the real error answers (see module doc)."""
    original = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _rewrite(original())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


__all__ = ["DESCRIPTIONS", "document_errors", "error_statuses"]
