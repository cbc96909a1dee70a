"""Who is calling, and who owns what: the keys per-caller limits count and resources belong to.

A caller's **owner key** (:func:`owner_key`) names a principal that cannot be inherited:

* a named token: ``id:<token id>`` — its id, never its name, so a token created with the name
  of a revoked one starts with nothing (its jobs and sessions stay with the old id, reachable by
  ``admin`` only); rotation keeps the id, so the holder keeps its resources;
* the configured ``CDPR_TOKEN``: ``cdpr-token``; the loopback operator without tokens:
  ``local``; a caller without credentials: ``anon:<client address>``.

Per-caller resources (estimation sessions; jobs submitted with a named token) are visible and
changeable only by their owner and by ``admin`` (:func:`may_access`); another caller is
answered 404 for a read (the resource's existence is not disclosed) and 403 for a change of a
job (the route says who may). Jobs of callers without a named token stay open to every caller
allowed on the route, as before named tokens existed.
"""

from __future__ import annotations

import hashlib

from starlette.requests import HTTPConnection

from service.security.scopes import Scope
from service.security.tokens import Identity

#: owner keys of unnamed callers: resources they own are shared
_SHARED_PREFIXES = ("anon:", "tok:")


def owner_key(identity: Identity, host: str = "-") -> str:
    """The owner key of ``identity`` (module docstring); ``host``: the client's address."""
    if identity.kind in ("token", "ticket") and identity.token_id is not None:
        return f"id:{identity.token_id}"
    if identity.kind == "anonymous":
        return f"anon:{host}"
    return identity.name


def caller_id(conn: HTTPConnection) -> str:
    """The owner key of this request's caller once service/security/auth.py identified it, else
    ``tok:<12 hex>`` (sha256 of the bearer token) or ``anon:<host>``; never the token."""
    from service.security.auth import caller_of  # noqa: PLC0415 - loads annotated_types, fastapi, numba, ... on first use

    host = conn.client.host if conn.client else "-"
    identity = caller_of(conn)
    if identity is not None and identity.kind in ("token", "configured", "ticket", "local"):
        return owner_key(identity, host)
    header = conn.headers.get("authorization", "")
    if header[:7].lower() == "bearer " and header[7:].strip():
        digest = hashlib.sha256(header[7:].strip().encode()).hexdigest()[:12]
        return f"tok:{digest}"
    return f"anon:{host}"


def is_admin(identity: Identity) -> bool:
    """The loopback operator (no token exists) or a holder of the ``admin`` scope."""
    return identity.kind == "local" or Scope.ADMIN in identity.scopes


def may_access(owner: str | None, identity: Identity, *, shared_unnamed: bool = False) -> bool:
    """May ``identity`` see and change a resource owned by ``owner``?

    ``owner`` None (a resource stored before owners were recorded): ``admin`` only, unless
    ``shared_unnamed`` (jobs), under which resources of unnamed callers (``-``, ``anon:…``,
    ``tok:…``) are everyone's. A job recorded under a bare token name (before owners were keyed
    by token id) is ``admin``'s to change: the name may belong to another token by now."""
    if is_admin(identity):
        return True
    if owner is None or owner == "-":
        return shared_unnamed
    if shared_unnamed and owner.startswith(_SHARED_PREFIXES):
        return True
    return owner == owner_key(identity)


__all__ = ["caller_id", "is_admin", "may_access", "owner_key"]
