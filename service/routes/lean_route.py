"""A FastAPI route class for busy JSON routes: the body is validated once, from its bytes.

FastAPI's request handler reads the body, parses the content type with ``email.message``,
decodes the JSON into Python objects, resolves the endpoint's parameters through its dependency
machinery and validates the decoded dict against the body model: about as much CPU per request
as the tension solve behind ``/distribute`` itself. :class:`JsonBodyRoute` answers a request
whose content type is ``application/json`` by validating the raw bytes with the model's
``model_validate_json`` (one pass in pydantic-core), checking the path parameters with the
route's own fields, and calling the endpoint directly. Every other request, and every request
whose body or path parameters do not validate, goes through FastAPI's own handler, so the
answers to bad input (422 with the field and message), to another content type and to an
empty body are FastAPI's, unchanged. The OpenAPI description is the route's as declared.

Only endpoints whose parameters are one body model, path parameters, ``Request`` and
``Response`` take the lean path; for any other signature (or dependencies declared on the
route or its router) the class is a plain :class:`fastapi.routing.APIRoute`.
"""

from __future__ import annotations

import inspect
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any, cast, get_type_hints

import fastapi.routing
from fastapi import Request, Response
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError

Handler = Callable[[Request], Coroutine[Any, Any, Response]]
JSON = "application/json"


def _route_state(route: APIRoute) -> Any:
    """The route as included (its router's prefix and dependencies folded in) while FastAPI
    builds the handler of an included copy, else the route itself."""
    var = getattr(fastapi.routing, "_effective_route_context_var", None)
    effective = var.get() if var is not None else None
    if effective is not None and getattr(effective, "original_route", None) is route:
        return effective
    return route


def lean_handler(route: Any, standard: Handler) -> Handler | None:
    """The lean handler of ``route`` (module doc), or None when its endpoint does not fit."""
    d = route.dependant
    call = d.call
    if (
        call is None
        or d.dependencies
        or d.query_params
        or d.header_params
        or d.cookie_params
        or len(d.body_params) != 1
        or d.background_tasks_param_name
        or d.websocket_param_name
        or d.http_connection_param_name
        or d.security_scopes_param_name
        or route.body_field is None
        or getattr(route, "_embed_body_fields", False)
    ):
        return None
    model = d.body_params[0].field_info.annotation
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return None
    body_name = d.body_params[0].name
    paths = [(f.alias, f.name, f) for f in d.path_params]
    request_name, response_name = d.request_param_name, d.response_param_name
    endpoint = cast(Callable[..., Awaitable[Response]], call)
    validate_json = model.model_validate_json

    async def handler(request: Request) -> Response:
        if request.headers.get("content-type") == JSON:
            raw = await request.body()
            try:
                body = validate_json(raw) if raw else None
            except ValidationError:
                body = None  # FastAPI's handler answers with its own 422
            if body is not None:
                values: dict[str, Any] = {body_name: body}
                params = request.path_params
                for alias, name, field in paths:
                    value, errors = field.validate(params.get(alias), loc=("path", alias))
                    if errors:
                        return await standard(request)
                    values[name] = value
                if request_name:
                    values[request_name] = request
                if response_name:
                    sub = Response()
                    del sub.headers["content-length"]
                    sub.status_code = None  # type: ignore[assignment]  # as FastAPI's own
                    values[response_name] = sub
                return await endpoint(**values)
        return await standard(request)

    return handler


class JsonBodyRoute(APIRoute):
    """An :class:`APIRoute` for an ``async`` endpoint annotated to return a :class:`Response`
    (it serialises its own answer: FastAPI's response model stays the route's documentation)
    that takes one JSON body model: the lean path of the module doc."""

    def get_route_handler(self) -> Handler:
        standard = super().get_route_handler()
        state = _route_state(self)
        call = state.dependant.call
        if not (inspect.iscoroutinefunction(call) and _returns_response(call)):
            return standard
        return lean_handler(state, standard) or standard


def _returns_response(call: Callable[..., Any]) -> bool:
    try:
        ret = get_type_hints(call).get("return")
    except (NameError, TypeError):
        return False
    return isinstance(ret, type) and issubclass(ret, Response)
