"""Authentication, authorisation, audit and per-caller limits for every HTTP route and stream.

One ASGI middleware (:class:`AuthMiddleware`, installed by :func:`install_security`) does, for
each request under ``/api/v1``: look up the route's rule (service/security/scopes.py), identify the
caller from the ``Authorization: Bearer`` header (service/security/tokens.py), refuse with 401 (no
or bad
credentials) or 403 (``insufficient_scope``) before any work, apply the per-caller limits of
expensive routes (429 + ``Retry-After``, service/security/limits.py), record audited routes with the
caller's name and the answer's status (service/security/audit.py: committed before the answer's
first
byte is sent, so no change is acknowledged off the record), and leave the identity in the request
state (``request.state.cdpr_identity``, :func:`caller_of`) for the routes (job ownership, the
per-caller job queue).

The control stream authenticates in :func:`authorize_stream` (header, single-use ``?ticket=``,
or the ``?token=`` fallback) and gets a :class:`StreamAccess`, whose :meth:`StreamAccess.revoked`
costs one integer comparison per message until the token table changes.

:func:`install_security` also marks each OpenAPI operation with its scope (``x-scope``, a
``security`` requirement and a line in the description) and declares the bearer scheme, so
``/docs`` has an *Authorize* button.
"""

from __future__ import annotations

import asyncio
import functools
import ipaddress
import logging
import re
import threading
from dataclasses import dataclass
from typing import Any

from fastapi import FastAPI
from starlette.requests import HTTPConnection
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api_schemas.errors import ErrorCode
from api_schemas.paths import API_PREFIX
from api_schemas.stream import CLOSE_REVOKED
from service.errors import ServiceError, error_response
from service.security.audit import AuditLog
from service.security.limits import CallerLimits
from service.security.scopes import Rule, anonymous_allows, grants, route_rule
from service.security.tickets import TicketBook, TicketError
from service.security.tokens import ANONYMOUS, LOCAL, Identity, TokenStore
from service.state import AppState

log = logging.getLogger("cdpr.auth")

IDENTITY_KEY = "cdpr_identity"
_ROBOT_RE = re.compile(r"/robots/([^/]+)")
#: routes served at the root as well as under /api/v1, authorised by the /api/v1 rule
ROOT_ALIASES: frozenset[str] = frozenset({"/metrics"})
_create_lock = threading.Lock()
_warned_query: set[str] = set()  # identities already warned about ?token= (once per process)


@dataclass
class Security:
    """The authentication state of one app (or stream plane): created on first use."""

    tokens: TokenStore
    tickets: TicketBook
    audit: AuditLog
    limits: CallerLimits
    anonymous: str


def security_of(state: AppState) -> Security:
    """The app's :class:`Security`, created (tables included) the first time it is needed."""
    sec: Security | None = state.security
    if sec is not None:
        return sec
    with _create_lock:
        if state.security is None:
            s = state.settings
            state.security = Security(
                tokens=TokenStore(state.db, state.token),
                tickets=TicketBook(state.db, s.stream_ticket_ttl_s),
                audit=AuditLog(state.db, s.audit_max_rows),
                limits=CallerLimits(s.token_rate_per_s, s.token_burst, s.token_concurrency),
                anonymous=s.anonymous,
            )
        result: Security = state.security
    return result


def _server_is_public(conn: HTTPConnection) -> bool:
    server = conn.scope.get("server")
    return _is_public_address(str(server[0])) if server else False


@functools.lru_cache(maxsize=64)
def _is_public_address(host: str) -> bool:
    """The server's own address is not loopback (an address per listening socket: cached)."""
    try:
        return not ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # in-process transports ('testserver')


def _unauthorized(message: str = "a valid bearer token is required") -> ServiceError:
    return ServiceError(ErrorCode.UNAUTHORIZED, message, headers={"WWW-Authenticate": "Bearer"})


def supplied_token(conn: HTTPConnection, allow_query: bool = False) -> str | None:
    """The credential the caller presented: ``Authorization: Bearer …`` (or ``?token=`` when
    allowed); '' for a malformed header; None when nothing was presented."""
    header = conn.headers.get("authorization")
    if header is not None:
        if header[:7].lower() == "bearer ":
            return header[7:].strip()
        return ""
    if allow_query and "token" in conn.query_params:
        return conn.query_params.get("token", "")
    return None


def _known(token: str | None, sec: Security) -> Identity | None | bool:
    if token is None:
        return ANONYMOUS
    return sec.tokens.lookup(token) if token else False


async def identify(conn: HTTPConnection, sec: Security, allow_query: bool = False) -> Identity:
    """The caller's identity (:data:`ANONYMOUS` when no credential was presented).

    Raises:
        ServiceError: 401 for a credential that is malformed, unknown, rotated or revoked.
    """
    token = supplied_token(conn, allow_query)
    known = _known(token, sec)
    if known is None and token:  # a named token seen for the first time: one scrypt, off loop
        known = await asyncio.to_thread(sec.tokens.verify, token, _host(conn)) or False
    if not isinstance(known, Identity):
        raise _unauthorized()
    return known


def identify_sync(conn: HTTPConnection, sec: Security, allow_query: bool = False) -> Identity:
    """:func:`identify` for synchronous callers (hashes in the calling thread)."""
    token = supplied_token(conn, allow_query)
    known = _known(token, sec)
    if known is None and token:
        known = sec.tokens.verify(token, _host(conn)) or False
    if not isinstance(known, Identity):
        raise _unauthorized()
    return known


def _without_tokens(conn: HTTPConnection, rule: Rule) -> Identity:
    """No token exists: the loopback operator does everything; off loopback, anonymous."""
    if not _server_is_public(conn):
        return LOCAL
    if anonymous_allows("compute", rule):
        return ANONYMOUS
    raise ServiceError(
        ErrorCode.FORBIDDEN, "no token configured: mutations are refused off loopback"
    )


def _decide(sec: Security, rule: Rule, identity: Identity) -> Identity:
    assert rule.scope is not None
    if identity.kind == "anonymous":
        if anonymous_allows(sec.anonymous, rule):
            return identity
        raise _unauthorized()
    if grants(identity.scopes, rule.scope) or anonymous_allows(sec.anonymous, rule):
        return identity
    raise ServiceError(
        ErrorCode.INSUFFICIENT_SCOPE,
        f"this route needs the '{rule.scope.value}' scope; token '{identity.name}' has "
        f"{identity.scope_names}",
        headers={
            "WWW-Authenticate": f'Bearer error="insufficient_scope", scope="{rule.scope.value}"'
        },
    )


async def authorize(
    conn: HTTPConnection, state: AppState, rule: Rule, allow_query: bool = False
) -> Identity:
    """The identity allowed to use a route with ``rule``.

    Raises:
        ServiceError: 401 (credentials missing or invalid), 403 (``insufficient_scope``, or
            ``forbidden``: a public address without any token configured).
    """
    if rule.scope is None:
        return ANONYMOUS
    sec = security_of(state)
    if not sec.tokens.configured:
        return _without_tokens(conn, rule)
    return _decide(sec, rule, await identify(conn, sec, allow_query))


def authorize_sync(
    conn: HTTPConnection, state: AppState, rule: Rule, allow_query: bool = False
) -> Identity:
    """:func:`authorize` for synchronous callers."""
    if rule.scope is None:
        return ANONYMOUS
    sec = security_of(state)
    if not sec.tokens.configured:
        return _without_tokens(conn, rule)
    return _decide(sec, rule, identify_sync(conn, sec, allow_query))


def caller_of(conn: HTTPConnection) -> Identity | None:
    """The identity the middleware (or the stream) established for this connection."""
    state = conn.scope.get("state")
    if isinstance(state, dict):
        ident = state.get(IDENTITY_KEY)
        if isinstance(ident, Identity):
            return ident
    return None


def _robot_of(path: str) -> str | None:
    m = _ROBOT_RE.match(path)
    return m.group(1) if m else None


class AuthMiddleware:
    """Pure ASGI middleware: authorise, limit and audit every ``/api/v1`` HTTP request."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        path: str = scope.get("path", "")
        state = getattr(getattr(scope.get("app"), "state", None), "cdpr", None)
        if scope["type"] != "http" or state is None:
            await self.app(scope, receive, send)
            return
        if path.startswith(API_PREFIX + "/"):
            sub = path[len(API_PREFIX) :]
        elif path in ROOT_ALIASES:  # served at the root too, under the same rule
            sub = path
        else:
            await self.app(scope, receive, send)
            return
        method: str = scope["method"]
        rule = route_rule(method, sub)
        if rule.scope is None:
            await self.app(scope, receive, send)
            return
        conn = HTTPConnection(scope)
        sec = security_of(state)
        action = f"{method} {sub}"
        try:
            identity = await authorize(conn, state, rule)
        except ServiceError as exc:
            if rule.audited:
                sec.audit.record(
                    ANONYMOUS if exc.status == 401 else _presented(conn, sec),
                    action,
                    robot_id=_robot_of(sub),
                    status=exc.status,
                    refused=exc.code,
                    mask=_credentials(conn),
                )
            await error_response(exc.status, exc.code, exc.message, exc.field, headers=exc.headers)(
                scope, receive, send
            )
            return
        scope.setdefault("state", {})[IDENTITY_KEY] = identity
        caller = identity.name if identity.kind != "anonymous" else f"anonymous@{_host(conn)}"
        if rule.expensive:
            retry = sec.limits.acquire(caller, f"{method} {sub}")
            if retry is not None:
                await error_response(
                    429,
                    ErrorCode.RATE_LIMITED,
                    f"too many expensive requests for '{caller}' "
                    f"(limits: {sec.limits.rate_per_s:g}/s per route, "
                    f"{sec.limits.concurrency} at a time); retry in {retry:g} s",
                    headers={"Retry-After": str(int(retry))},
                )(scope, receive, send)
                return
        if not rule.audited:
            try:
                await self.app(scope, receive, send)
            finally:
                if rule.expensive:
                    sec.limits.release(caller)
            return
        audited = _AuditedSend(send, sec, identity, action, _robot_of(sub), _credentials(conn))
        try:
            await self.app(scope, receive, audited)
        except BaseException:
            if not audited.started:  # the outer error handler answers 500: on the record too
                sec.audit.record(
                    identity, action, robot_id=_robot_of(sub), status=500, mask=_credentials(conn)
                )
            raise
        finally:
            if rule.expensive:
                sec.limits.release(caller)


class _AuditedSend:
    """The ``send`` of an audited request: the answer's ``http.response.start`` is held until
    its audit entry is committed (service/security/audit.py ``commit``, in a worker thread), so no
    client ever sees a change acknowledged that the audit trail lacks. If the entry cannot be
    written, the client gets a 500 instead and the app's own answer is dropped."""

    def __init__(
        self,
        send: Send,
        sec: Security,
        identity: Identity,
        action: str,
        robot_id: str | None,
        mask: tuple[str, ...],
    ) -> None:
        self._send = send
        self._sec = sec
        self._identity = identity
        self._action = action
        self._robot_id = robot_id
        self._mask = mask
        self._failed = False
        self.started = False  # the answer's start went through this send

    async def __call__(self, message: Message) -> None:
        if self._failed:
            return
        if message["type"] == "http.response.start":
            self.started = True
            try:
                await asyncio.to_thread(
                    self._sec.audit.commit,
                    self._identity,
                    self._action,
                    robot_id=self._robot_id,
                    status=int(message["status"]),
                    mask=self._mask,
                )
            except Exception:
                log.exception(
                    "audit write failed: the change is not acknowledged",
                    extra={"action": self._action},
                )
                self._failed = True
                await self._send(
                    {
                        "type": "http.response.start",
                        "status": 500,
                        "headers": [(b"content-type", b"application/json")],
                    }
                )
                await self._send(
                    {
                        "type": "http.response.body",
                        "body": (
                            b'{"error":{"code":"internal_error","message":"the audit entry of this '
                            b'change could not be written","field":null},"errors":[]}'
                        ),
                    }
                )
                return
        await self._send(message)


def _credentials(conn: HTTPConnection) -> tuple[str, ...]:
    """Literal credentials the caller presented (masked in its audit entry wherever they
    appear, also when they have no token's shape)."""
    token = supplied_token(conn, allow_query=True)
    return (token,) if token else ()


def _host(conn: HTTPConnection) -> str:
    return conn.client.host if conn.client else "-"


def _presented(conn: HTTPConnection, sec: Security) -> Identity:
    """For the audit line of a 403: the identity behind the (valid) presented token."""
    known = _known(supplied_token(conn), sec)
    return known if isinstance(known, Identity) else ANONYMOUS


# -- the control stream -------------------------------------------------------------------------
class StreamAccess:
    """The authenticated identity of one stream; :meth:`revoked` is checked every message."""

    def __init__(
        self, identity: Identity, sec: Security | None, robot_id: str, via: str = "header"
    ) -> None:
        self.identity = identity
        self.robot_id = robot_id
        self.via = via  # how the stream authenticated: header, ticket, query, none
        self._sec = sec
        self._generation = sec.tokens.generation if sec is not None else 0
        self._revoked = False
        #: the most replies the connection held unread at once (service/stream/flow.py)
        self.held_peak = 0

    def revoked(self) -> bool:
        """True once the token behind this stream was revoked or rotated (one int compare per
        call until the token table changes)."""
        sec = self._sec
        if sec is None or self._revoked:
            return self._revoked
        generation = sec.tokens.generation
        if generation != self._generation:
            self._generation = generation
            self._revoked = not sec.tokens.still_valid(self.identity)
        return self._revoked

    def opened(self, **detail: Any) -> None:
        """Audit: the stream was accepted."""
        if self._sec is not None:
            self._sec.audit.record(
                self.identity,
                "stream.open",
                robot_id=self.robot_id,
                status=101,
                auth=self.via,
                **detail,
            )

    def closed(self, messages: int, code: int = 1000, reason: str = "") -> None:
        """Audit: the stream ended (``code``: the close code, 4401 on revocation)."""
        if self._sec is not None:
            if not reason and code == REVOKED_CLOSE_CODE:
                reason = REVOKED_REASON
            elif not reason and code == SLOW_READER_CLOSE_CODE:
                reason = "slow reader"
            self._sec.audit.record(
                self.identity,
                "stream.close",
                robot_id=self.robot_id,
                status=code,
                messages=messages,
                reason=reason,
                held_peak=self.held_peak,
            )


REVOKED_CLOSE_CODE = CLOSE_REVOKED
REVOKED_REASON = "token revoked"
SLOW_READER_CLOSE_CODE = 4408  # api_schemas.stream.CLOSE_SLOW_READER


async def authorize_stream(ws: HTTPConnection, state: AppState, robot_id: str) -> StreamAccess:
    """Authenticate a stream open: ``?ticket=`` (single use, this robot), else the
    ``Authorization`` header, else the ``?token=`` fallback. Needs the ``operate`` scope.

    Raises:
        ServiceError: 401 (no, bad, used or expired credentials), 403 (insufficient scope).
    """
    sec = security_of(state)
    try:
        return await _authorize_stream(ws, state, sec, robot_id)
    except ServiceError as exc:
        sec.audit.record(
            ANONYMOUS, "stream.refused", robot_id=robot_id, status=exc.status, refused=exc.code
        )
        raise


async def _authorize_stream(
    ws: HTTPConnection, state: AppState, sec: Security, robot_id: str
) -> StreamAccess:
    rule = route_rule("WEBSOCKET", f"/robots/{robot_id}/stream")
    ticket = ws.query_params.get("ticket")
    if ticket is not None:

        def redeem() -> tuple[Identity, bool]:
            identity = sec.tickets.redeem(ticket, robot_id)
            return identity, sec.tokens.confirm_valid(identity)

        try:
            identity, valid = await asyncio.to_thread(redeem)
        except TicketError as exc:
            raise _unauthorized(exc.message) from None
        if not valid:
            raise _unauthorized("the token behind this ticket was revoked")
        via = "ticket"
    else:
        identity = await authorize(ws, state, rule, allow_query=True)
        via = (
            "header"
            if "authorization" in ws.headers
            else ("query" if "token" in ws.query_params else "none")
        )
        if via == "query" and identity.name not in _warned_query:
            _warned_query.add(identity.name)
            log.warning(
                "a stream was opened with ?token= (the token travels in the URL): "
                "prefer the Authorization header or a stream ticket",
                extra={"actor": identity.name, "robot": robot_id},
            )
    if (
        rule.scope is not None
        and identity.kind not in ("local",)
        and not grants(identity.scopes, rule.scope)
    ):
        raise (
            _unauthorized()
            if identity.kind == "anonymous"
            else ServiceError(
                ErrorCode.INSUFFICIENT_SCOPE,
                f"streams need the 'operate' scope; '{identity.name}' has {identity.scope_names}",
            )
        )
    ws.scope.setdefault("state", {})[IDENTITY_KEY] = identity
    return StreamAccess(identity, sec, robot_id, via)


# -- OpenAPI --------------------------------------------------------------------------------------
SCHEME = "bearer"


def _mark_openapi(schema: dict[str, Any], anonymous: str) -> dict[str, Any]:
    components = schema.setdefault("components", {})
    components.setdefault("securitySchemes", {})[SCHEME] = {
        "type": "http",
        "scheme": "bearer",
        "description": "A named token (`cdprtk_<id>.<secret>`, scopes read / operate / "
        "configure / admin) or the configured CDPR_TOKEN (admin). "
        "See docs/service.md, Authentication.",
    }
    for path, item in schema.get("paths", {}).items():
        sub = path[len(API_PREFIX) :] if path.startswith(API_PREFIX) else path
        for method, op in item.items():
            if not isinstance(op, dict) or method.startswith("x-") or method == "parameters":
                continue
            rule = route_rule(method, sub)
            scope = rule.scope.value if rule.scope is not None else None
            op["x-scope"] = scope
            if scope is None:
                op["security"] = []
                note = "Public: no token needed."
            else:
                open_ = anonymous_allows(anonymous, rule)
                op["security"] = [{SCHEME: []}, {}] if open_ else [{SCHEME: []}]
                note = f"Scope: `{scope}`" + (
                    f" (also open to callers without a token under CDPR_ANONYMOUS={anonymous})."
                    if open_
                    else "."
                )
                if rule.expensive:
                    note += " Per-token rate and concurrency limits apply (429 + Retry-After)."
                op.setdefault("responses", {}).setdefault(
                    "401", {"description": "missing or invalid token"}
                )
                op["responses"].setdefault("403", {"description": "token lacks the scope"})
            op["description"] = (op.get("description", "") + "\n\n" + note).strip()
    return schema


def install_security(app: FastAPI, anonymous: str = "compute") -> None:
    """Add :class:`AuthMiddleware` to ``app`` and mark its OpenAPI with each route's scope."""
    app.add_middleware(AuthMiddleware)
    original = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = _mark_openapi(original(), anonymous)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]


__all__ = [
    "IDENTITY_KEY",
    "REVOKED_CLOSE_CODE",
    "REVOKED_REASON",
    "Security",
    "StreamAccess",
    "authorize",
    "authorize_stream",
    "authorize_sync",
    "caller_of",
    "identify",
    "identify_sync",
    "install_security",
    "security_of",
]


def auth_mode(state: AppState) -> str:
    """What ``/ready`` says about authentication: 'token' (any token exists; callers without
    one get ``CDPR_ANONYMOUS``) or 'none (loopback only)'."""
    sec = security_of(state)
    if not sec.tokens.configured:
        return "none (loopback only)"
    return f"token (anonymous: {sec.anonymous})"
