"""Secrets never reach a log line: :func:`redact` and the logging filter :class:`RedactFilter`.

What is masked (replaced by ``***``), wherever it appears in a message, its arguments or the
extra fields of a record:

* the configured token (``CDPR_TOKEN`` / ``CDPR_TOKEN_FILE``) and any other literal secret
  registered with :func:`add_secret` (named tokens when they are created or rotated in this
  process);
* every named token and stream ticket by its shape (``cdprtk_<id>.<secret>``,
  ``cdprst_<secret>``: see service/security/tokens.py and service/security/tickets.py), so a token
  created
  by another process is masked too; the public id of a named token is kept (``cdprtk_<id>.***``)
  so a log line still says which token was used;
* the value of ``token=``, ``ticket=``, ``access_token=`` in query strings;
* the credentials of ``Authorization:`` headers and of ``Bearer …`` / ``Basic …`` phrases.

The filter is installed on every handler the service configures (service/logs.py: the app's
JSON logs, uvicorn's ``uvicorn``, ``uvicorn.error`` and ``uvicorn.access`` loggers, the root
logger that job workers and libraries log through). The set of literal secrets is process-wide
on purpose: logging itself is process-wide, and a secret learnt by one app must be masked in
every handler of the process.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable
from typing import Any
from urllib.parse import quote, quote_plus

MASK = "***"
_MIN_SECRET = 4  # shorter literals would mask ordinary words

_PATTERNS: tuple[tuple[re.Pattern[str], str | Callable[[re.Match[str]], str]], ...] = (
    # named tokens: keep the public id, mask the secret
    (re.compile(r"(cdprtk_[A-Za-z0-9]{1,32})\.[A-Za-z0-9_\-]+"), r"\1." + MASK),
    # stream tickets
    (re.compile(r"cdprst_[A-Za-z0-9_\-]+"), "cdprst_" + MASK),
    # query-string credentials (also URL-encoded '%3D')
    (
        re.compile(
            r"(?i)((?:^|[?&;\s\"'])(?:token|ticket|access_token|api_key)(?:=|%3D))"
            r"[^&\s\"'#;,]+"
        ),
        r"\1" + MASK,
    ),
    # header dumps: 'authorization: Bearer x', ('authorization', 'Bearer x'), "Authorization": x
    (
        re.compile(
            r"(?i)(authorization['\"]?\s*[:=,]\s*(?:b?['\"])?)(?:(bearer|basic)\s+)?"
            r"[^\s'\"\],}]+"
        ),
        lambda m: m.group(1) + (m.group(2) or "").strip() + (" " if m.group(2) else "") + MASK,
    ),
    (re.compile(r"(?i)\b(bearer|basic)\s+[A-Za-z0-9_\-.~+/=%]{8,}"), r"\1 " + MASK),
)

_secrets: set[str] = set()
_lock = threading.Lock()
_compiled: re.Pattern[str] | None = None


def add_secret(secret: str | None) -> None:
    """Mask this literal string in every log line of the process from now on."""
    global _compiled
    if not secret or len(secret) < _MIN_SECRET:
        return

    with _lock:
        if secret in _secrets:
            return
        _secrets.update({secret, quote(secret, safe=""), quote_plus(secret)})  # as in URLs
        alternatives = sorted(_secrets, key=len, reverse=True)
        _compiled = re.compile("|".join(re.escape(s) for s in alternatives))


def redact(text: str) -> str:
    """``text`` with every secret masked (see the module docstring)."""
    compiled = _compiled
    if compiled is not None:
        text = compiled.sub(MASK, text)
    for pattern, replacement in _PATTERNS:
        text = pattern.sub(replacement, text)
    return text


def _redact_value(value: Any) -> Any:
    if isinstance(value, str):
        return redact(value)
    if isinstance(value, bytes):
        return redact(value.decode("utf-8", "replace"))
    if isinstance(value, dict):
        return {k: _redact_value(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(_redact_value(v) for v in value)
    return value


_RESERVED = frozenset(vars(logging.makeLogRecord({}))) | {"message", "asctime"}


class RedactFilter(logging.Filter):
    """Rewrites a record in place so that no handler ever formats a secret (never drops it).

    The message is formatted once (``msg % args``) and masked; string extras and the text of
    an attached exception is formatted here and masked (``exc_text``, which formatters use
    instead of formatting the exception again)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if getattr(record, "_cdpr_redacted", False):
            return True
        try:
            message = record.getMessage()
        except Exception:  # a broken format string: keep the raw message, still masked
            message = str(record.msg)
        record.msg = redact(message)
        record.args = None
        for key, value in list(vars(record).items()):
            if key not in _RESERVED and not key.startswith("_") and key != "msg":
                setattr(record, key, _redact_value(value))
        if record.exc_info and record.exc_info[0] is not None:
            record.exc_text = redact(logging.Formatter().formatException(record.exc_info))
        if record.stack_info:
            record.stack_info = redact(record.stack_info)
        record._cdpr_redacted = True
        return True


def install_on(logger: logging.Logger) -> None:
    """Add the filter to ``logger`` and to each of its handlers (idempotent)."""
    for target in (logger, *logger.handlers):
        if not any(isinstance(f, RedactFilter) for f in target.filters):
            target.addFilter(RedactFilter())


__all__ = ["MASK", "RedactFilter", "add_secret", "install_on", "redact"]
