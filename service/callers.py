"""Who is calling: the identity per-caller limits count (the job queue, service/jobs.py).

One function, so named tokens (issue 21) can replace it: today a caller is a short hash of the
bearer token it presented, or ``anon:<client address>`` without one.
"""

from __future__ import annotations

import hashlib

from starlette.requests import HTTPConnection


def caller_id(conn: HTTPConnection) -> str:
    """The token's name once service/auth.py identified the caller (issue 21), else
    ``tok:<12 hex>`` (sha256 of the bearer token) or ``anon:<host>``; never the token."""
    from service.auth import caller_of

    identity = caller_of(conn)
    if identity is not None and identity.kind in ("token", "configured", "ticket"):
        return identity.name
    header = conn.headers.get("authorization", "")
    if header[:7].lower() == "bearer " and header[7:].strip():
        digest = hashlib.sha256(header[7:].strip().encode()).hexdigest()[:12]
        return f"tok:{digest}"
    host = conn.client.host if conn.client else "-"
    return f"anon:{host}"
