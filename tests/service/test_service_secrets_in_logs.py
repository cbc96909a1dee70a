"""No secret in any log line: a real uvicorn (debug logging, JSON) is driven with the configured
token, named tokens and tickets in every place a client may put them (headers, ``?token=``,
``?ticket=``, wrong and revoked ones), then its captured stderr is grepped for each secret.
Plus the redaction filter itself, on the shapes that reach loggers."""

from __future__ import annotations

import io
import json
import logging
import urllib.error
import urllib.request
from typing import Any

import pytest
from websockets.sync.client import connect

from cdpr_devtools import LiveServer
from service.security.redact import MASK, RedactFilter, add_secret, redact

CONFIGURED = "live-configured-Secret+/=token-0042"  # characters that URL-encoding changes
WRONG = "wrong-guessed-secret-value-9913"
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


def _http(
    srv: LiveServer,
    method: str,
    path: str,
    token: str | None = None,
    body: dict[str, Any] | None = None,
) -> tuple[int, Any]:
    req = urllib.request.Request(
        srv.url + path, method=method, data=None if body is None else json.dumps(body).encode()
    )
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null")


def _stream(srv: LiveServer, query: str = "", token: str | None = None) -> int | None:
    """Open a stream, send one message; the close code if the server refused or closed it."""
    url = srv.url.replace("http", "ws") + "/api/v1/robots/rowc/stream" + query
    headers = {"Authorization": f"Bearer {token}"} if token else None
    try:
        with connect(url, additional_headers=headers, open_timeout=30) as ws:
            ws.send(json.dumps({"seq": 1, "pose": POSE}))
            json.loads(ws.recv(timeout=30))
    except Exception as exc:  # refused: the close code, or the handshake status
        rcvd = getattr(exc, "rcvd", None)
        return int(rcvd.code) if rcvd is not None else -1
    return None


@pytest.fixture(scope="module")
def captured(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, list[str]]:
    """Run the representative session; (captured log text, secrets used)."""
    from urllib.parse import quote

    db = tmp_path_factory.mktemp("secrets") / "db.sqlite3"
    secrets: list[str] = [CONFIGURED, quote(CONFIGURED, safe=""), WRONG]
    with LiveServer(
        db, token=CONFIGURED, env={"CDPR_LOG_LEVEL": "debug", "CDPR_LOG_JSON": "true"}
    ) as srv:
        status, made = _http(
            srv, "POST", "/api/v1/tokens", CONFIGURED, {"name": "hmi", "scopes": ["operate"]}
        )
        assert status == 201
        named = made["token"]
        secrets += [named, named.split(".", 1)[1]]
        # streams: the ?token= fallback (configured and named), the header, a wrong token
        assert _stream(srv, "?token=" + quote(CONFIGURED, safe="")) is None
        assert _stream(srv, "?encoding=json&token=" + named) is None
        assert _stream(srv, token=named) is None
        assert _stream(srv, "?token=" + WRONG) is not None
        # tickets: used once, then refused on reuse
        status, t = _http(srv, "POST", "/api/v1/stream-tickets", named, {"robot_id": "rowc"})
        assert status == 201
        secrets.append(t["ticket"])
        assert _stream(srv, "?ticket=" + t["ticket"]) is None
        assert _stream(srv, "?ticket=" + t["ticket"]) is not None
        # HTTP: bad header, a token in a query string, an error page
        assert _http(srv, "DELETE", "/api/v1/robots/rowc", WRONG)[0] == 401
        assert _http(srv, "GET", "/api/v1/robots/nope?token=" + named)[0] == 404
        # rotation and revocation: the old and the new secrets
        status, rot = _http(srv, "POST", "/api/v1/tokens/hmi/rotate", CONFIGURED)
        assert status == 200
        secrets += [rot["token"], rot["token"].split(".", 1)[1]]
        assert _stream(srv, "?token=" + named) is not None  # the rotated-away secret
        assert _http(srv, "DELETE", "/api/v1/tokens/hmi", CONFIGURED)[0] == 200
        assert _stream(srv, token=rot["token"]) is not None
    text = srv.log_path.read_text(errors="replace")
    return text, secrets


def test_no_secret_in_the_captured_server_log(captured: tuple[str, list[str]]) -> None:
    text, secrets = captured
    assert '"WebSocket /api/v1/robots/rowc/stream?' in text  # uvicorn did log the URLs
    assert "token=" + MASK in text
    assert "ticket=" + MASK in text
    leaks = [s for s in secrets if s in text]
    assert not leaks, f"{len(leaks)} secret(s) in the server log"


def test_every_log_line_is_json(captured: tuple[str, list[str]]) -> None:
    lines = [ln for ln in captured[0].splitlines() if ln.strip()]
    assert lines
    bad = [ln for ln in lines if not ln.startswith("{")]
    assert not bad, bad[:3]


@pytest.mark.parametrize(
    ("raw", "secret"),
    [
        (
            '127.0.0.1:5 - "WebSocket /api/v1/robots/rowc/stream?token=abc123def456" [accepted]',
            "abc123def456",
        ),
        ("GET /x?encoding=json&ticket=cdprst_Zm9vYmFyYmF6&y=1", "cdprst_Zm9vYmFyYmF6"),
        ("headers: [(b'authorization', b'Bearer s3cr3t-v4lue')]", "s3cr3t-v4lue"),
        ('{"Authorization": "Bearer xyz-987-secret"}', "xyz-987-secret"),
        ("Authorization: Basic dXNlcjpwYXNz", "dXNlcjpwYXNz"),
        ("used cdprtk_0123456789ab.AbCdEfGhIjKlMnOpQrStUvWxYz_-0123456789", "AbCdEfGhIjKlMnOpQrSt"),
        ("redirect to /stream?token%3Dabcdef123456", "abcdef123456"),
    ],
)
def test_redact_masks_every_shape(raw: str, secret: str) -> None:
    out = redact(raw)
    assert secret not in out
    assert MASK in out


def test_redact_keeps_the_public_token_id() -> None:
    assert redact("cdprtk_0123456789ab.AbCdEfGhIjKlMnOpQrStUvWxYz") == "cdprtk_0123456789ab." + MASK


def test_filter_masks_message_args_extras_and_tracebacks() -> None:
    add_secret("literal-configured-secret")
    stream = io.StringIO()
    handler = logging.StreamHandler(stream)
    handler.addFilter(RedactFilter())
    from service.logs import JsonFormatter

    handler.setFormatter(JsonFormatter())
    logger = logging.getLogger("cdpr.test.redact")
    logger.addHandler(handler)
    logger.propagate = False
    logger.setLevel(logging.INFO)  # 'cdpr' may have been set to critical by an earlier app
    try:
        logger.warning(
            "token %s used",
            "literal-configured-secret",
            extra={"url": "/s?token=literal-configured-secret", "n": 3},
        )
        try:
            raise ValueError("bad token literal-configured-secret")
        except ValueError:
            logger.exception("failed")
    finally:
        logger.removeHandler(handler)
    out = stream.getvalue()
    assert "literal-configured-secret" not in out
    assert out.count(MASK) >= 3
    assert json.loads(out.splitlines()[0])["n"] == 3


def test_job_worker_logs_are_masked(capsys: pytest.CaptureFixture[str]) -> None:
    from service.logs import configure_worker_logging

    root, last = logging.getLogger(), logging.lastResort
    before = list(root.handlers), root.level
    try:
        configure_worker_logging()
        logging.getLogger("worker.job").warning("calling with Authorization: Bearer w0rk3r-s3cret")
    finally:
        for h in list(root.handlers):
            if h not in before[0]:
                root.removeHandler(h)
        root.setLevel(before[1])
        logging.lastResort = last
    err = capsys.readouterr().err
    assert "w0rk3r-s3cret" not in err
    assert MASK in err
