"""Make the OpenAPI say exactly which errors each operation answers, and what they look like.

FastAPI documents 200 and a 422 of its own shape (``HTTPValidationError {detail}``) on every
operation with a parameter; this service answers every error with
:class:`api_schemas.ErrorResponse` ``{error, errors, request_id}`` (service/errors.py), and an
operation can only answer some statuses. :func:`document_errors` rewrites the schema once,
after the routes (and the security marks of service/security/auth.py) are in, so that each operation
documents the statuses it can return and no other, each with a description of its causes:

* **401** every route with a scope (service/security/scopes.py): a bad, rotated or revoked token;
* **403** routes whose scope some token lacks (every scope grants ``read``, so not the
  ``read`` routes; nor the stateless computations under ``CDPR_ANONYMOUS=compute``, which are
  open to every caller then), and the causes of :data:`CAUSES` (a read-only built-in robot,
  another caller's job);
* **404** a path parameter that names a resource (robot, job, session, token, calibration,
  version), and the causes of :data:`CAUSES` (an id or version in the body);
* **409**, **503** and the other extra causes: :data:`CAUSES`, per operation;
* **413** every POST / PUT / PATCH (the body limit ``CDPR_MAX_REQUEST_BYTES``, and the
  per-request limits of batch and map routes); methods without a body do not read one;
* **422** an operation with a request body or a parameter that can be invalid (a typed,
  bounded or patterned one: a plain string cannot be);
* **429** the expensive routes of service/security/scopes.py (per-token rate and concurrency
limits),
  job submissions (queue full) and the causes of :data:`CAUSES`;
* **500** every operation: an unexpected failure, logged under ``request_id``. No request is
  meant to produce it (:data:`RESERVED` says so; the tests drive every other status).

The route table below is the one place these rules live; ``tests/service/
test_service_openapi_statuses.py`` drives a request for each documented status of each
operation and fails on a status that none produces.
"""

from __future__ import annotations

import re
from typing import Any

from fastapi import FastAPI

from api_schemas.common import ErrorResponse
from api_schemas.paths import API_PREFIX
from service.security.scopes import Scope, route_rule

REF = "#/components/schemas/{model}"
#: the general cause of each status (the first line of its description)
DESCRIPTIONS = {
    "401": "missing, invalid, rotated or revoked token",
    "403": "the token lacks the scope this route needs",
    "404": "no such resource",
    "409": "conflict",
    "413": "request too large: the body is over CDPR_MAX_REQUEST_BYTES, or the request is "
    "over a per-request limit (then `error.field` names it; use the job route)",
    "422": "invalid input: `error.field` names the offending field",
    "429": "too many requests: per-token rate or concurrency limit of this expensive route "
    "(retry after `Retry-After` seconds)",
    "500": "internal error: logged under `request_id` (also the X-Request-ID header)",
    "503": "service unavailable",
}
#: statuses documented on every operation that no request is meant to produce, and why
RESERVED = {
    "500": "an unexpected failure (a bug): answered as an ErrorResponse with a request id by "
    "service/errors.py UnexpectedErrorMiddleware; physics and solver failures are 200 "
    "with a status, so no valid or invalid request produces it by design",
}
_NOT_FOUND = {
    "robot_id": "no robot with this id",
    "job_id": "no job with this id",
    "session_id": "no estimation session with this id",
    "name": "no token with this name",
    "calibration_id": "no calibration with this id for this robot",
    "a": "the robot has no version `a`",
    "b": "the robot has no version `b`",
}
_READ_ONLY = "the robot is a built-in preset (read-only)"
_JOB_QUEUE = "the job queue is full (in total or for this caller)"
_BUDGET = (
    "the synchronous work would exceed CDPR_SYNC_BUDGET_S (cancelled; submit the job route instead)"
)
#: (method, path below the API prefix) -> {status: cause} beyond the general rules
CAUSES: dict[tuple[str, str], dict[str, str]] = {
    ("get", "/ready"): {
        "503": "not ready: warming up, the database, the stream plane or the "
        "cluster is unavailable (body: the Health detail)"
    },
    ("post", "/robots"): {"409": "a robot with this id exists", "403": _READ_ONLY},
    ("put", "/robots/{robot_id}"): {
        "409": "stale version: If-Match or expected_version is not the current version",
        "403": _READ_ONLY,
    },
    ("delete", "/robots/{robot_id}"): {
        "409": "stale version: If-Match is not the current version",
        "403": _READ_ONLY,
        "422": "If-Match is not a version ETag",
    },
    ("get", "/robots/{robot_id}"): {"404": "the robot has no such `version`"},
    ("put", "/robots/{robot_id}/payload"): {"409": "stale expected_version: the payload moved on"},
    ("post", "/robots/{robot_id}/payload/rollback"): {
        "404": "the robot has no payload version `to_version`"
    },
    ("post", "/robots/{robot_id}/rollback"): {
        "404": "the robot has no version `to_version`",
        "403": _READ_ONLY,
    },
    ("post", "/robots/{robot_id}/calibrations/{calibration_id}/apply"): {
        "409": "the calibration ran on an older robot version (give force=true to apply anyway)",
        "403": _READ_ONLY,
    },
    ("get", "/jobs/{job_id}/result"): {
        "409": "the job has not finished (queued, running, failed or cancelled)"
    },
    ("get", "/jobs/{job_id}/plot.png"): {
        "409": "the job has not finished (queued, running, failed or cancelled)",
        "404": "the job has no plot (submit it with plot=true)",
    },
    ("delete", "/jobs/{job_id}"): {"403": "the job belongs to another caller (needs admin)"},
    ("post", "/tokens"): {"409": "a token with this name exists"},
    ("post", "/stream-tickets"): {
        "404": "no robot with this id",
        "429": "too many unused stream tickets outstanding",
    },
    ("post", "/robots/{robot_id}/workspace"): {"503": _BUDGET},
    ("post", "/robots/{robot_id}/workspace/plot"): {"503": _BUDGET},
    ("post", "/robots/{robot_id}/workspace/orientation"): {"503": _BUDGET},
    ("post", "/robots/{robot_id}/trajectories/point-to-point"): {"503": _BUDGET},
    ("post", "/robots/{robot_id}/trajectories/path"): {"503": _BUDGET},
}
_BODY_METHODS = ("post", "put", "patch")
_HTTP_METHODS = ("get", "put", "post", "delete", "options", "head", "patch", "trace")
_CONSTRAINTS = (
    "maxLength",
    "minLength",
    "pattern",
    "enum",
    "const",
    "format",
    "minimum",
    "maximum",
    "exclusiveMinimum",
    "exclusiveMaximum",
    "minItems",
    "maxItems",
)


def _can_fail(schema: dict[str, Any]) -> bool:
    """True when some value of a parameter with this JSON schema is refused (422)."""
    if "anyOf" in schema:
        return all(_can_fail(s) for s in schema["anyOf"] if s.get("type") != "null")
    return schema.get("type", "string") != "string" or any(k in schema for k in _CONSTRAINTS)


def _job_submission(path: str) -> bool:
    return path.endswith("/jobs") and path.startswith("/robots/")


def error_statuses(
    method: str, path: str, op: dict[str, Any], anonymous: str = "compute"
) -> dict[str, list[str]]:
    """The error statuses operation ``op`` (``method`` on ``path`` below the API prefix, a
    template) can answer under the ``CDPR_ANONYMOUS`` policy ``anonymous``, each with its
    causes (module doc)."""
    rule = route_rule(method, path)
    out: dict[str, list[str]] = {"500": [DESCRIPTIONS["500"]]}

    def add(status: str, cause: str) -> None:
        out.setdefault(status, []).append(cause)

    params = [p for p in op.get("parameters", []) if isinstance(p, dict)]
    if rule.scope is not None:
        add("401", DESCRIPTIONS["401"])
        if rule.scope is not Scope.READ and not (rule.stateless and anonymous == "compute"):
            add("403", f"the token lacks the `{rule.scope.value}` scope")
    for p in params:
        if p.get("in") == "path" and p.get("name") in _NOT_FOUND:
            add("404", _NOT_FOUND[p["name"]])
    if method in _BODY_METHODS:
        add("413", DESCRIPTIONS["413"])
    if "requestBody" in op or any(_can_fail(p.get("schema", {})) for p in params):
        add("422", DESCRIPTIONS["422"])
    if rule.expensive:
        add("429", DESCRIPTIONS["429"])
    if method == "post" and _job_submission(path):
        add("429", _JOB_QUEUE)
    for status, cause in CAUSES.get((method, path), {}).items():
        add(status, cause)
    return out


def _content() -> dict[str, Any]:
    return {"application/json": {"schema": {"$ref": REF.format(model="ErrorResponse")}}}


def _rewrite(schema: dict[str, Any], anonymous: str) -> dict[str, Any]:
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    error_schema = ErrorResponse.model_json_schema(ref_template=REF)
    components.update(error_schema.pop("$defs", {}))
    components["ErrorResponse"] = error_schema
    for name in ("HTTPValidationError", "ValidationError"):
        components.pop(name, None)
    for path, item in schema.get("paths", {}).items():
        sub = path.removeprefix(API_PREFIX) or "/"
        for method, op in item.items():
            if method not in _HTTP_METHODS or not isinstance(op, dict):
                continue
            responses = op.setdefault("responses", {})
            statuses = error_statuses(method, sub, op, anonymous)
            for status in [s for s in responses if s[0] in "45" and s not in statuses]:
                del responses[status]  # FastAPI's automatic 422 where nothing can be invalid
            for status, causes in sorted(statuses.items()):
                entry = responses.setdefault(status, {})
                entry["description"] = "; ".join(dict.fromkeys(causes))
                if status == "503" and sub == "/ready":
                    continue  # /ready answers its Health body, documented by the route
                entry["content"] = _content()
    return schema


def document_errors(app: FastAPI, anonymous: str = "compute") -> None:
    """Wrap ``app.openapi`` so the schema documents the real error answers of an app whose
    ``CDPR_ANONYMOUS`` policy is ``anonymous`` (see module doc)."""
    original = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _rewrite(original(), anonymous)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


def template_of(schema: dict[str, Any], method: str, url: str) -> str | None:
    """The path template of ``schema`` that ``url`` matches for ``method`` (None: none)."""
    for template, item in schema.get("paths", {}).items():
        pattern = "^" + re.sub(r"\{[^}]+\}", "[^/]+", template) + "$"
        if method in item and re.match(pattern, url):
            return str(template)
    return None


__all__ = ["CAUSES", "DESCRIPTIONS", "RESERVED", "document_errors", "error_statuses", "template_of"]
