"""Who is calling over OPC UA, and may they: the service's tokens and scopes on OPC UA sessions.

A session authenticates once, when it is activated (OPC UA Part 4 §5.6.3):

* **user name + password**: the password is a service token (a named ``cdprtk_…`` token or the
  configured ``CDPR_TOKEN``) and the user name is that token's name (``cdpr-token`` for the
  configured one); a token that is unknown, revoked or rotated, or a name that does not match,
  is refused (``BadUserAccessDenied``). The scopes are the token's (service/security/scopes.py).
* **anonymous**: without any token configured (the server then listens on loopback only) the
  caller is the local operator with every scope, as on REST; once a token exists, anonymous
  sessions are what ``CDPR_ANONYMOUS`` allows (``none``: refused at activation).

Each method call is then decided by the REST rule of the route it mirrors
(:func:`service.security.scopes.route_rule`, :func:`authorize_call`): ``Distribute`` is
``POST /robots/{id}/distribute`` (``operate``, stateless), ``PlanStop`` is
``POST /robots/{id}/emergency-stop`` (``operate``), ``SetPayload`` is
``PUT /robots/{id}/payload`` (``configure``, audited). Every call is written to the audit trail
with the caller (:func:`audit_call`).

The identity reaches the method through :class:`CallerRuleset`, the security policies'
permission check, which asyncua runs for every request of an activated session just before
it dispatches it, in the same task: it leaves the session's identity in a context variable
that the method reads (:func:`current_caller`). The ruleset also refuses every request that
would change the address space (add/delete nodes and references), writes from sessions that
may not compute a distribution (the only writable variables are the cycle inputs,
service/opcua/cycle.py), and every request of a session whose token was revoked or rotated after
the session began.
"""

from __future__ import annotations

import contextvars
from dataclasses import dataclass
from typing import Any

from asyncua import ua
from asyncua.crypto.permission_rules import PermissionRuleset, User, UserRole

from service.security.auth import Security
from service.security.scopes import Rule, anonymous_allows, grants, route_rule
from service.security.tokens import ANONYMOUS, LOCAL, Identity

#: the client label of OPC UA logins in the token store's guessing throttle
THROTTLE_CLIENT = "opcua"

_caller: contextvars.ContextVar[Identity | None] = contextvars.ContextVar(
    "cdpr_opcua_caller", default=None
)

#: requests no OPC UA client may make: the address space is the service's, not the client's
_REFUSED = frozenset(
    ua.NodeId(i)
    for i in (
        ua.ObjectIds.AddNodesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.DeleteNodesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.AddReferencesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.DeleteReferencesRequest_Encoding_DefaultBinary,
    )
)
_WRITE = ua.NodeId(ua.ObjectIds.WriteRequest_Encoding_DefaultBinary)
#: writes set the inputs of a cycle (service/opcua/cycle.py): a distribution's rule
_WRITE_RULE = route_rule("POST", "/robots/-/distribute")


@dataclass
class SessionUser(User):  # type: ignore[misc]
    """asyncua's session user carrying the service identity it stands for."""

    identity: Identity = ANONYMOUS

    def __repr__(self) -> str:  # asyncua logs the user: never more than the name
        return f"SessionUser({self.identity.name})"


class TokenUserManager:
    """asyncua user manager: a session's credentials -> :class:`SessionUser` (module doc)."""

    def __init__(self, sec: Security) -> None:
        self.sec = sec

    def get_user(
        self,
        iserver: Any,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> SessionUser | None:
        """The session's user, or None (the session is refused: ``BadUserAccessDenied``)."""
        identity = self.identify(username, password)
        if identity is None:
            return None
        role = UserRole.Anonymous if identity.kind == "anonymous" else UserRole.User
        return SessionUser(role=role, name=identity.name, identity=identity)

    def identify(self, username: str | None, password: str | bytes | None) -> Identity | None:
        """The identity of a session's credentials (None: refused). Blocking: the first use of
        a named token costs one scrypt (the OPC UA loop has its own thread)."""
        tokens = self.sec.tokens
        secret = password.decode("utf-8", "replace") if isinstance(password, bytes) else password
        if not username and not secret:
            if not tokens.configured:
                return LOCAL
            if self.sec.anonymous == "none":
                return None
            return ANONYMOUS
        if not secret:
            return None
        identity = tokens.verify(secret, THROTTLE_CLIENT)
        if identity is None or (username and username != identity.name):
            return None
        return identity


class CallerRuleset(PermissionRuleset):  # type: ignore[misc]
    """The permission check of every security policy: remembers the caller (module doc) and
    refuses every request of a session whose token was revoked or rotated since it was
    activated (``BadUserAccessDenied``; a dictionary lookup per request)."""

    def __init__(self, sec: Security) -> None:
        self.sec = sec

    def check_validity(self, user: Any, action_type_id: ua.NodeId, body: Any) -> bool:
        identity = user.identity if isinstance(user, SessionUser) else ANONYMOUS
        _caller.set(identity)
        if identity.kind == "token" and not self.sec.tokens.still_valid(identity):
            return False
        if action_type_id == _WRITE:  # only the cycle inputs are writable (AccessLevel)
            try:
                authorize_call(identity, _WRITE_RULE, self.sec.anonymous)
            except CallRefused:
                return False
            return True
        return action_type_id not in _REFUSED


def current_caller() -> Identity:
    """The identity of the session whose request is being served (anonymous outside one)."""
    return _caller.get() or ANONYMOUS


class CallRefused(Exception):
    """A method call the caller may not make: the OPC UA status and its reason."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def authorize_call(identity: Identity, rule: Rule, anonymous: str) -> None:
    """Refuse ``identity`` a call whose REST counterpart has ``rule`` (the REST decision:
    service/security/auth.py).

    Raises:
        CallRefused: ``BadUserAccessDenied`` naming the scope that is needed.
    """
    if rule.scope is None or identity.kind == "local":
        return
    if identity.kind == "anonymous":
        if anonymous_allows(anonymous, rule):
            return
        raise CallRefused(
            ua.StatusCodes.BadUserAccessDenied,
            f"this method needs the '{rule.scope.value}' scope: connect with a user name and token",
        )
    if grants(identity.scopes, rule.scope) or anonymous_allows(anonymous, rule):
        return
    raise CallRefused(
        ua.StatusCodes.BadUserAccessDenied,
        f"this method needs the '{rule.scope.value}' scope; token "
        f"'{identity.name}' has {identity.scope_names}",
    )


#: HTTP-like status of the audit trail -> OPC UA status code of a refused or failed call
STATUS_CODES: dict[int, int] = {
    401: ua.StatusCodes.BadUserAccessDenied,
    403: ua.StatusCodes.BadUserAccessDenied,
    404: ua.StatusCodes.BadNotFound,
    409: ua.StatusCodes.BadInvalidState,
    422: ua.StatusCodes.BadInvalidArgument,
    500: ua.StatusCodes.BadInternalError,
}


def http_status_of(code: int) -> int:
    """The audit trail's status of an OPC UA status code (200 Good; 403, 404, 409, 422, 500)."""
    if ua.StatusCode(code).is_good():
        return 200
    for status, c in STATUS_CODES.items():
        if c == code and status != 401:
            return status
    return 500


def audit_call(
    sec: Security, identity: Identity, call: str, robot_id: str | None, code: int, **detail: Any
) -> None:
    """One audit entry for a method call (queued: the call acknowledges no change)."""
    sec.audit.record(
        identity,
        f"opcua.call {call}",
        robot_id=robot_id,
        status=http_status_of(code),
        opcua_status=ua.StatusCode(code).name,
        **detail,
    )


def commit_call(
    sec: Security, identity: Identity, call: str, robot_id: str | None, code: int, **detail: Any
) -> None:
    """One audit entry for a method call that changes something, committed before the answer
    (service/security/audit.py ``commit``; blocking).

    Raises:
        sqlite3.Error: the entry is not stored (the call must not be acknowledged).
    """
    sec.audit.commit(
        identity,
        f"opcua.call {call}",
        robot_id=robot_id,
        status=http_status_of(code),
        opcua_status=ua.StatusCode(code).name,
        **detail,
    )


__all__ = [
    "CallRefused",
    "CallerRuleset",
    "SessionUser",
    "TokenUserManager",
    "audit_call",
    "authorize_call",
    "commit_call",
    "current_caller",
]
