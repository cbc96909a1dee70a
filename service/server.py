"""Run the real service with uvicorn (``cdpr serve`` and ``python -m service.server``).

Without a token (CDPR_TOKEN / CDPR_TOKEN_FILE, or a named token in the database) the server
refuses to bind to anything but a loopback address and says so at start. Every log handler masks
secrets (service/logs.py, service/security/redact.py).
"""

from __future__ import annotations

import errno
import logging
import socket
import sys

from service.logs import configure_logging, uvicorn_log_config
from service.security.redact import add_secret
from service.security.tokens import has_active_tokens
from service.settings import Settings, is_loopback, load_settings

log = logging.getLogger("cdpr.server")


class BindRefused(RuntimeError):
    pass


def check_port_free(host: str, port: int) -> None:
    """Raise :class:`BindRefused` when ``host:port`` cannot be bound now (in use, or not an
    address of this host): checked before the warm-up, so a busy port fails in a second, not
    after the kernels compiled. Binds as uvicorn does (``SO_REUSEADDR``) and lets go at once."""

    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host.strip("[]"), port))
        except OSError as exc:
            why = (
                "is in use (another server? pick another with --port or CDPR_PORT)"
                if exc.errno == errno.EADDRINUSE
                else f"cannot be bound ({exc.strerror})"
            )
            raise BindRefused(f"{host}:{port} {why}") from None


def check_bind(settings: Settings) -> None:
    """Raise :class:`BindRefused` when a non-loopback host is asked for without a token (the
    configured one, or an active named token in the database: service/security/tokens.py)."""

    if (
        settings.resolved_token() is None
        and not is_loopback(settings.host)
        and not has_active_tokens(str(settings.db_path))
    ):
        raise BindRefused(
            f"refusing to bind to {settings.host}: no token configured (set CDPR_TOKEN or "
            "CDPR_TOKEN_FILE, or create one: cdpr tokens create NAME --scope admin), only "
            "loopback addresses are allowed without one"
        )


def serve(settings: Settings | None = None) -> int:
    import uvicorn  # noqa: PLC0415 - optional or heavy, loaded on first use

    from service.app import create_app  # noqa: PLC0415 - loads casadi, fastapi, msgpack, ... on first use

    settings = settings or load_settings()
    configure_logging(settings.log_level, settings.log_json)
    add_secret(settings.resolved_token())  # masked in every log line from the first one
    try:
        check_bind(settings)
        check_port_free(settings.host, settings.port)
    except BindRefused as exc:
        log.error(str(exc))
        print(f"error: {exc}", file=sys.stderr)
        return 2
    log.info("binding", extra={"host": settings.host, "port": settings.port})
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        log_level=settings.log_level,
        access_log=False,
        ws=settings.ws_impl,
        log_config=uvicorn_log_config(settings.log_json, settings.log_level),
        ws_max_size=1 << 20,
        timeout_graceful_shutdown=5,
    )
    return 0


if __name__ == "__main__":
    sys.exit(serve())
