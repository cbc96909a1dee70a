"""Structured JSON logs (one object per line on stderr), with every secret masked.

Every handler configured here carries :class:`service.security.redact.RedactFilter`: the app's
``cdpr``
logger, uvicorn's ``uvicorn`` / ``uvicorn.error`` / ``uvicorn.access`` loggers (which record the
websocket path with its query string), and for the real server the root logger, through which
libraries and job workers log.
"""

from __future__ import annotations

import json
import logging
import sys
from datetime import UTC, datetime
from typing import Any

from service.security.redact import RedactFilter, install_on

_RESERVED = set(vars(logging.makeLogRecord({}))) | {"message", "asctime", "color_message"}


class _OwnHandler(logging.StreamHandler):
    """The stderr handler this module installs (so a reconfiguration replaces only its own)."""


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        for key, value in vars(record).items():
            if key not in _RESERVED and not key.startswith("_"):
                out[key] = value
        if record.exc_info and record.exc_info[0] is not None:
            out["exc_type"] = record.exc_info[0].__name__
            out["exc"] = record.exc_text or self.formatException(record.exc_info)
        return json.dumps(out, default=str)


def configure_logging(level: str = "info", json_logs: bool = True) -> None:
    """Install a single stderr handler on the 'cdpr' logger (idempotent), secrets masked.

    The redaction filter is also added to the handlers already on the root and uvicorn
    loggers (whoever installed them)."""
    logger = logging.getLogger("cdpr")
    logger.setLevel(level.upper())
    for h in list(logger.handlers):
        if isinstance(h, _OwnHandler):
            logger.removeHandler(h)
    handler = _OwnHandler(sys.stderr)
    handler.setFormatter(
        JsonFormatter()
        if json_logs
        else logging.Formatter("%(asctime)s %(levelname)s %(name)s %(message)s")
    )
    handler.addFilter(RedactFilter())
    logger.addHandler(handler)
    logger.propagate = False
    for name in ("", "uvicorn", "uvicorn.error", "uvicorn.access"):
        install_on(logging.getLogger(name))


def uvicorn_log_config(json_logs: bool, level: str) -> dict[str, object]:
    """uvicorn's own loggers, and the root logger, through the redaction filter (JSON lines, or
    uvicorn's plain format when ``json_logs`` is false)."""
    if json_logs:
        formatters: dict[str, object] = {"default": {"()": "service.logs.JsonFormatter"}}
    else:
        formatters = {"default": {"format": "%(asctime)s %(levelname)s %(name)s %(message)s"}}
    handler = {
        "class": "logging.StreamHandler",
        "formatter": "default",
        "stream": "ext://sys.stderr",
        "filters": ["redact"],
    }
    logger = {"handlers": ["default"], "level": level.upper(), "propagate": False}
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "filters": {"redact": {"()": "service.security.redact.RedactFilter"}},
        "formatters": formatters,
        "handlers": {"default": handler},
        "loggers": {"uvicorn": logger, "uvicorn.error": logger, "uvicorn.access": logger},
        "root": {"handlers": ["default"], "level": "WARNING"},
    }


def configure_worker_logging(level: str = "warning") -> None:
    """Job worker processes: the root logger to stderr as JSON lines, secrets masked (a worker
    otherwise logs through :data:`logging.lastResort`, which no filter guards)."""
    root = logging.getLogger()
    for h in list(root.handlers):
        if isinstance(h, _OwnHandler):
            root.removeHandler(h)
    handler = _OwnHandler(sys.stderr)
    handler.setFormatter(JsonFormatter())
    handler.addFilter(RedactFilter())
    root.addHandler(handler)
    root.setLevel(level.upper())
    logging.lastResort = handler
