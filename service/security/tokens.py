"""Named, scoped API tokens, stored hashed in SQLite: create, list, rotate, revoke.

A token reads ``cdprtk_<id>.<secret>``: ``id`` (12 hex digits) is public and names the row,
``secret`` (43 URL-safe characters, 256 bits) is shown once, when the token is created or
rotated, and only its ``hashlib.scrypt`` hash (n=2**14, r=8, p=1, 16-byte salt) is stored.
Verifying a token costs one scrypt (~20-50 ms); a verified token is remembered in memory (by the
SHA-256 of the full token) until the token table changes, so requests after the first pay a
dict lookup.

Guessing is throttled per client *address* (:meth:`TokenStore.verify`): an address with too
many failures is refused without hashing for a while; failures per token id only weigh more
against the guessing address and never refuse the right secret, so knowing a token's public id
cannot lock its holder out.

The configured ``CDPR_TOKEN`` keeps working: it is the ``admin`` identity named
``cdpr-token`` (compared in constant time, never stored).

Changes take effect without a restart, also in other processes sharing the database (the CLI,
the stream plane): every change bumps a generation counter in ``auth_generation``; each store
polls it (every ``poll_s``) and reloads the table when it moved. :attr:`TokenStore.generation`
is an in-memory integer that changes with every reload, so a stream compares one integer per
message and re-checks its identity only when it changed (:meth:`TokenStore.still_valid`).

Tables (created here, ``CREATE TABLE IF NOT EXISTS``, independent of service/db.py's numbered
migrations): ``api_tokens``, ``auth_generation``.
"""

from __future__ import annotations

import builtins
import collections
import hashlib
import hmac
import logging
import pathlib
import re
import secrets
import sqlite3
import threading
import time
from dataclasses import dataclass
from typing import Literal

from service.db import Database, utcnow
from service.security.redact import add_secret
from service.security.scopes import ALL_SCOPES, Scope, parse_scopes

log = logging.getLogger("cdpr.tokens")

PREFIX = "cdprtk_"
CONFIGURED_NAME = "cdpr-token"
RESERVED_NAMES = frozenset({CONFIGURED_NAME, "anonymous", "local"})
NAME_RE = re.compile(r"[a-z0-9][a-z0-9._-]{0,63}")
_TOKEN_RE = re.compile(r"cdprtk_([0-9a-f]{12})\.([A-Za-z0-9_\-]{20,128})")
_SCRYPT = {"n": 2**14, "r": 8, "p": 1, "dklen": 32}
_CACHE_MAX = 4096
#: the authentication throttle (docs/service.md, Authentication): wrong or unknown named tokens
#: per client address within the window refuse that address, without hashing, until the oldest
#: failure leaves the window; wrong secrets per token id are a softer signal (see
#: :meth:`TokenStore.verify`)
ADDRESS_FAIL_MAX = 10
TOKEN_ID_FAIL_MAX = 5
FAIL_WINDOW_S = 60.0  # [s]

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS api_tokens (
        id TEXT PRIMARY KEY,
        name TEXT NOT NULL UNIQUE,
        scopes TEXT NOT NULL,
        salt BLOB NOT NULL,
        hash BLOB NOT NULL,
        secret_version INTEGER NOT NULL DEFAULT 1,
        created_at TEXT NOT NULL,
        created_by TEXT,
        rotated_at TEXT,
        revoked_at TEXT
    )""",
    """CREATE TABLE IF NOT EXISTS auth_generation (
        id INTEGER PRIMARY KEY CHECK (id = 0),
        value INTEGER NOT NULL
    )""",
    "INSERT OR IGNORE INTO auth_generation (id, value) VALUES (0, 0)",
)

Kind = Literal["token", "configured", "local", "anonymous", "ticket"]


class TokenError(Exception):
    """A token operation that cannot be done (``code``: 'not_found', 'conflict', 'invalid')."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


@dataclass(frozen=True)
class Identity:
    """Who is calling: a name (what the audit trail records) and what it may do."""

    name: str
    scopes: frozenset[Scope]
    kind: Kind = "token"
    token_id: str | None = None
    secret_version: int = 0

    @property
    def scope_names(self) -> list[str]:
        return sorted(s.value for s in self.scopes)


ANONYMOUS = Identity("anonymous", frozenset(), kind="anonymous")
LOCAL = Identity("local", ALL_SCOPES, kind="local")


@dataclass(frozen=True)
class TokenInfo:
    """A stored token as listed (never its secret nor its hash)."""

    id: str
    name: str
    scopes: tuple[str, ...]
    created_at: str
    created_by: str | None
    rotated_at: str | None
    revoked_at: str | None
    secret_version: int

    @property
    def active(self) -> bool:
        return self.revoked_at is None


@dataclass(frozen=True)
class _Row:
    info: TokenInfo
    salt: bytes
    hash: bytes


def hash_secret(secret: str, salt: bytes) -> bytes:
    """scrypt of ``secret`` with ``salt`` (the stored form of a token)."""
    return hashlib.scrypt(secret.encode(), salt=salt, maxmem=64 * 1024 * 1024, **_SCRYPT)


def new_secret() -> tuple[str, bytes, bytes]:
    """(secret, salt, digest): a fresh token secret with its salt and stored hash."""
    secret = secrets.token_urlsafe(32)
    salt = secrets.token_bytes(16)
    return secret, salt, hash_secret(secret, salt)


def ensure_schema(db: Database) -> None:
    with db.transaction() as cur:
        for statement in SCHEMA:
            cur.execute(statement)


def validate_name(name: str) -> str:
    if not NAME_RE.fullmatch(name) or name in RESERVED_NAMES:
        raise TokenError(
            "invalid",
            f"token name must match {NAME_RE.pattern} and not be one of {sorted(RESERVED_NAMES)}",
        )
    return name


class TokenStore:
    """The token table of one database, cached in memory (see the module docstring)."""

    def __init__(
        self, db: Database, configured: str | None = None, *, poll_s: float | None = 0.5
    ) -> None:
        self.db = db
        self._configured = configured
        add_secret(configured)
        self._lock = threading.RLock()
        self._active: dict[str, _Row] = {}
        self._verified: dict[str, Identity] = {}
        # monotonic times [s] of recent failures, by client address and by token id
        self._address_failures: collections.OrderedDict[str, list[float]] = (
            collections.OrderedDict()
        )
        self._id_failures: collections.OrderedDict[str, list[float]] = collections.OrderedDict()
        self._db_generation = -1
        self.generation = 0
        ensure_schema(db)
        self.reload()
        self._stop = threading.Event()
        self._poller: threading.Thread | None = None
        if poll_s is not None:
            self._poller = threading.Thread(
                target=self._poll, args=(poll_s,), daemon=True, name="cdpr-token-poll"
            )
            self._poller.start()

    # -- cache --------------------------------------------------------------------------------
    def reload(self) -> None:
        """Re-read the table (when its generation moved) and forget verified tokens."""
        with self._lock:
            value = int(self.db.query("SELECT value FROM auth_generation WHERE id = 0")[0][0])
            if value == self._db_generation:
                return
            rows = self.db.query("SELECT * FROM api_tokens WHERE revoked_at IS NULL")
            self._active = {
                r["id"]: _Row(_info(r), bytes(r["salt"]), bytes(r["hash"])) for r in rows
            }
            self._verified = {}
            self._db_generation = value
            self.generation += 1

    def _poll(self, period: float) -> None:
        while not self._stop.wait(period):
            try:
                self.reload()
            except sqlite3.ProgrammingError:  # the database was closed: the app stopped
                return
            except sqlite3.Error as exc:  # busy or locked: try again next period
                log.warning("token table poll failed", extra={"error": str(exc)})

    def close(self) -> None:
        self._stop.set()

    @property
    def configured(self) -> bool:
        """True when any credential exists (the configured token or an active named one)."""
        return self._configured is not None or bool(self._active)

    # -- verification ---------------------------------------------------------------------------
    def lookup(self, token: str) -> Identity | None | Literal[False]:
        """The identity of ``token`` when known without hashing; False when certainly invalid;
        None when :meth:`verify` must hash it."""
        if self._configured is not None and hmac.compare_digest(
            token.encode(), self._configured.encode()
        ):
            return Identity(CONFIGURED_NAME, ALL_SCOPES, kind="configured")
        key = hashlib.sha256(token.encode()).hexdigest()
        with self._lock:
            known = self._verified.get(key)
            if known is not None:
                return known
            if _TOKEN_RE.fullmatch(token) is None:
                return False
        return None

    def verify(self, token: str, client: str = "-") -> Identity | None:
        """The identity ``token`` stands for, or None (unknown, revoked, rotated, malformed,
        or ``client`` throttled). Costs one scrypt the first time a token is seen (call it off
        the event loop).

        The throttle (module constants): a named token that fails (unknown id or wrong secret)
        counts against the client *address*; an address with :data:`ADDRESS_FAIL_MAX` failures
        within :data:`FAIL_WINDOW_S` is refused without hashing until they age out, so guessing
        costs the server no scrypt and the holder, calling from elsewhere, is never locked
        out. Past :data:`TOKEN_ID_FAIL_MAX` wrong secrets for one token id, every further
        wrong secret for it counts twice against its address (and is logged), but the right
        secret is always hashed and accepted: knowing a public id gives no lock-out."""
        known = self.lookup(token)
        if known is not None:
            return known or None
        m = _TOKEN_RE.fullmatch(token)
        assert m is not None
        if self.throttled(client):
            return None
        if m.group(1) not in self._active:
            self.reload()  # created by another process since the last poll?
        with self._lock:
            row = self._active.get(m.group(1))
            generation = self.generation
        if row is None:
            self._failed(client, None)
            return None
        if not hmac.compare_digest(hash_secret(m.group(2), row.salt), row.hash):
            self._failed(client, row.info.id)
            return None
        identity = Identity(
            row.info.name,
            frozenset(Scope(s) for s in row.info.scopes),
            kind="token",
            token_id=row.info.id,
            secret_version=row.info.secret_version,
        )
        with self._lock:
            if generation == self.generation:
                if len(self._verified) >= _CACHE_MAX:
                    self._verified.clear()
                self._verified[hashlib.sha256(token.encode()).hexdigest()] = identity
        return identity

    @staticmethod
    def _recent(
        table: collections.OrderedDict[str, list[float]], key: str, now: float
    ) -> list[float]:
        """The failures of ``key`` still inside the window (the table's lock is held)."""
        recent = [t for t in table.get(key, ()) if now - t < FAIL_WINDOW_S]
        if recent:
            table[key] = recent
        else:
            table.pop(key, None)
        return recent

    def throttled(self, client: str) -> bool:
        """True while ``client`` (an address) has too many recent failures: its named tokens
        are refused without hashing (a token it verified before still works: cached)."""
        now = time.monotonic()
        with self._lock:
            return len(self._recent(self._address_failures, client, now)) >= ADDRESS_FAIL_MAX

    def _failed(self, client: str, token_id: str | None) -> None:
        now = time.monotonic()
        weight = 1
        with self._lock:
            if token_id is not None:
                hits = self._recent(self._id_failures, token_id, now)
                hits.append(now)
                self._id_failures[token_id] = hits
                self._id_failures.move_to_end(token_id)
                if len(hits) > TOKEN_ID_FAIL_MAX:
                    weight = 2
                while len(self._id_failures) > _CACHE_MAX:
                    self._id_failures.popitem(last=False)
            times = self._recent(self._address_failures, client, now)
            times.extend([now] * weight)
            self._address_failures[client] = times
            self._address_failures.move_to_end(client)
            while len(self._address_failures) > _CACHE_MAX:
                self._address_failures.popitem(last=False)
        log.warning(
            "a named token failed to verify",
            extra={"token_id": token_id, "client": client, "weight": weight},
        )

    def still_valid(self, identity: Identity) -> bool:
        """False once the named token behind ``identity`` was revoked or rotated (memory only:
        what the last reload saw)."""
        if identity.token_id is None:
            return True
        with self._lock:
            row = self._active.get(identity.token_id)
        return row is not None and row.info.secret_version == identity.secret_version

    def confirm_valid(self, identity: Identity) -> bool:
        """:meth:`still_valid`, re-reading the table first when the answer is no (the token may
        be newer than this process's last poll). Reads the database: off the event loop."""
        if self.still_valid(identity):
            return True
        self.reload()
        return self.still_valid(identity)

    # -- management ---------------------------------------------------------------------------
    def list(self, include_revoked: bool = True) -> builtins.list[TokenInfo]:
        sql = "SELECT * FROM api_tokens"
        if not include_revoked:
            sql += " WHERE revoked_at IS NULL"
        return [_info(r) for r in self.db.query(sql + " ORDER BY created_at, name")]

    def get(self, name: str) -> TokenInfo:
        rows = self.db.query("SELECT * FROM api_tokens WHERE name = ?", (name,))
        if not rows:
            raise TokenError("not_found", f"unknown token '{name}'")
        return _info(rows[0])

    def create(
        self,
        name: str,
        scopes: str | builtins.list[str] | tuple[str, ...],
        created_by: str | None = None,
    ) -> tuple[TokenInfo, str]:
        """A new token; returns its info and the token itself (shown once, never stored).
        A revoked token's name may be reused."""
        validate_name(name)
        try:
            wanted = parse_scopes(scopes)
        except ValueError as exc:
            raise TokenError("invalid", str(exc)) from None
        token_id = secrets.token_hex(6)
        secret, salt, digest = new_secret()
        with self.db.transaction() as cur:
            old = cur.execute(
                "SELECT revoked_at FROM api_tokens WHERE name = ?", (name,)
            ).fetchone()
            if old is not None and old["revoked_at"] is None:
                raise TokenError("conflict", f"token '{name}' exists (rotate or revoke it)")
            cur.execute("DELETE FROM api_tokens WHERE name = ?", (name,))
            cur.execute(
                "INSERT INTO api_tokens (id, name, scopes, salt, hash, created_at, "
                "created_by) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    token_id,
                    name,
                    ",".join(sorted(s.value for s in wanted)),
                    salt,
                    digest,
                    utcnow(),
                    created_by,
                ),
            )
            _bump(cur)
        self.reload()
        return self.get(name), self._issue(token_id, secret)

    def rotate(self, name: str) -> tuple[TokenInfo, str]:
        """A new secret for ``name`` (same id, name and scopes); the old one stops working
        at once, and streams opened with it are closed."""
        secret, salt, digest = new_secret()
        with self.db.transaction() as cur:
            row = cur.execute(
                "SELECT id FROM api_tokens WHERE name = ? AND revoked_at IS NULL", (name,)
            ).fetchone()
            if row is None:
                raise TokenError("not_found", f"no active token '{name}'")
            cur.execute(
                "UPDATE api_tokens SET salt = ?, hash = ?, rotated_at = ?, "
                "secret_version = secret_version + 1 WHERE id = ?",
                (salt, digest, utcnow(), row["id"]),
            )
            _bump(cur)
        self.reload()
        return self.get(name), self._issue(str(row["id"]), secret)

    def revoke(self, name: str) -> TokenInfo:
        """Revoke ``name`` now (idempotent); its open streams are closed."""
        with self.db.transaction() as cur:
            row = cur.execute("SELECT id FROM api_tokens WHERE name = ?", (name,)).fetchone()
            if row is None:
                raise TokenError("not_found", f"unknown token '{name}'")
            cur.execute(
                "UPDATE api_tokens SET revoked_at = COALESCE(revoked_at, ?) WHERE id = ?",
                (utcnow(), row["id"]),
            )
            _bump(cur)
        self.reload()
        return self.get(name)

    @staticmethod
    def _issue(token_id: str, secret: str) -> str:
        token = f"{PREFIX}{token_id}.{secret}"
        add_secret(token)
        return token


def _bump(cur: sqlite3.Cursor) -> None:
    cur.execute("UPDATE auth_generation SET value = value + 1 WHERE id = 0")


def _info(r: sqlite3.Row) -> TokenInfo:
    return TokenInfo(
        id=str(r["id"]),
        name=str(r["name"]),
        scopes=tuple(s for s in str(r["scopes"]).split(",") if s),
        created_at=str(r["created_at"]),
        created_by=r["created_by"],
        rotated_at=r["rotated_at"],
        revoked_at=r["revoked_at"],
        secret_version=int(r["secret_version"]),
    )


def has_active_tokens(db_path: str) -> bool:
    """True when the database file holds an active named token (read-only peek, for the bind
    check before the app starts); False when the file or the table does not exist."""

    if not pathlib.Path(db_path).exists():
        return False
    try:
        conn = sqlite3.connect(f"file:{db_path}?mode=ro", uri=True, timeout=5.0)
        try:
            row = conn.execute(
                "SELECT COUNT(*) FROM api_tokens WHERE revoked_at IS NULL"
            ).fetchone()
        finally:
            conn.close()
    except sqlite3.Error:
        return False
    return bool(row and row[0])


__all__ = [
    "ANONYMOUS",
    "CONFIGURED_NAME",
    "LOCAL",
    "Identity",
    "TokenError",
    "TokenInfo",
    "TokenStore",
    "has_active_tokens",
    "hash_secret",
]
