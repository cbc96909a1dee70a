"""Control-loop stream: one ``step(state) -> reply`` per control cycle.

Transports: :class:`WebsocketsTransport` (real socket, ``websockets`` sync client, TCP_NODELAY)
and :class:`InProcessTransport` (wraps an in-process websocket session, e.g. Starlette's
``TestClient.websocket_connect(...)``, for tests; it has no receive timeout).
"""

from __future__ import annotations

import json
import socket
import time
from typing import Any, Protocol
from urllib.parse import urlsplit

import msgpack

from api_schemas.stream import (
    SUBPROTOCOL_JSON,
    SUBPROTOCOL_MSGPACK,
    Encoding,
    StreamMessage,
    StreamReply,
)
from cdpr_client._errors import StreamClosed, StreamReplyError, StreamTimeout


class StreamTransport(Protocol):
    def send(self, frame: str | bytes) -> None: ...
    def recv(self, timeout: float | None) -> str | bytes: ...
    def close(self) -> None: ...


class WebsocketsTransport:
    """A real websocket (``websockets.sync.client``) with Nagle disabled."""

    def __init__(self, url: str, *, encoding: Encoding = "json", token: str | None = None,
                 open_timeout: float = 10.0) -> None:
        from websockets.sync.client import connect

        parts = urlsplit(url)
        host = parts.hostname or "127.0.0.1"
        port = parts.port or (443 if parts.scheme == "wss" else 80)
        sock = socket.create_connection((host, port), timeout=open_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        headers = {"Authorization": f"Bearer {token}"} if token else None
        proto = SUBPROTOCOL_MSGPACK if encoding == "msgpack" else SUBPROTOCOL_JSON
        self._ws = connect(url, sock=sock, subprotocols=[proto],  # type: ignore[list-item]
                           additional_headers=headers, open_timeout=open_timeout,
                           compression=None, max_size=2**22)
        self.subprotocol = self._ws.subprotocol

    def send(self, frame: str | bytes) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            self._ws.send(frame)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc

    def recv(self, timeout: float | None) -> str | bytes:
        from websockets.exceptions import ConnectionClosed

        try:
            return self._ws.recv(timeout=timeout)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc

    def close(self) -> None:
        self._ws.close()


class InProcessTransport:
    """Wraps an in-process websocket session with ``send_text``/``send_bytes``/``receive``."""

    def __init__(self, session: Any) -> None:
        self._session = session

    def send(self, frame: str | bytes) -> None:
        if isinstance(frame, bytes):
            self._session.send_bytes(frame)
        else:
            self._session.send_text(frame)

    def recv(self, timeout: float | None) -> str | bytes:
        message = self._session.receive()
        if message.get("type") == "websocket.close":
            raise StreamClosed(f"closed with code {message.get('code')}")
        data = message.get("bytes")
        return data if data is not None else str(message.get("text", ""))

    def close(self) -> None:
        self._session.close()


class Stream:
    """Sequential request/reply over a transport; ``seq`` numbers are assigned if absent.

    ``step`` raises :class:`StreamTimeout` when no reply arrives within ``deadline`` seconds
    (a late reply is discarded by the next step), :class:`StreamReplyError` for an error reply.
    """

    def __init__(self, transport: StreamTransport, *, encoding: Encoding = "json",
                 deadline: float | None = 0.002) -> None:
        self.transport = transport
        self.encoding = encoding
        self.deadline = deadline
        self._seq = 0
        self.last_round_trip: float = 0.0

    def __enter__(self) -> Stream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.transport.close()

    def _encode(self, obj: dict[str, Any]) -> str | bytes:
        if self.encoding == "msgpack":
            return msgpack.packb(obj, use_bin_type=True)  # type: ignore[no-any-return]
        return json.dumps(obj, separators=(",", ":"))

    def _decode(self, frame: str | bytes) -> dict[str, Any]:
        if isinstance(frame, bytes) and self.encoding == "msgpack":
            out = msgpack.unpackb(frame, raw=False)
        else:
            out = json.loads(frame)
        if not isinstance(out, dict):
            raise StreamClosed("unexpected reply")
        return out

    def send_raw(self, frame: str | bytes) -> None:
        """Send an already encoded frame (tests: malformed messages)."""
        self.transport.send(frame)

    def recv_raw(self, timeout: float | None = None) -> dict[str, Any]:
        return self._decode(self.transport.recv(timeout))

    def step(self, state: StreamMessage | dict[str, Any], *,
             deadline: float | None = None) -> StreamReply:
        """Send one cycle's state and return the server's reply for it."""
        payload = (state.model_dump(exclude_none=True) if isinstance(state, StreamMessage)
                   else {k: v for k, v in state.items() if v is not None})
        if "seq" not in payload:
            self._seq += 1
            payload["seq"] = self._seq
        else:
            self._seq = int(payload["seq"])
        seq = int(payload["seq"])
        limit = self.deadline if deadline is None else deadline
        t0 = time.perf_counter()
        self.transport.send(self._encode(payload))
        while True:
            remaining = None if limit is None else limit - (time.perf_counter() - t0)
            if remaining is not None and remaining <= 0:
                raise StreamTimeout(seq, limit or 0.0)
            try:
                frame = self.transport.recv(remaining)
            except TimeoutError:
                raise StreamTimeout(seq, limit or 0.0) from None
            reply = self._decode(frame)
            rseq = reply.get("seq")
            if isinstance(rseq, int) and rseq < seq:
                continue  # a late reply to an earlier, timed-out step
            self.last_round_trip = time.perf_counter() - t0
            if "error" in reply:
                err = reply["error"] or {}
                raise StreamReplyError(rseq, str(err.get("code")), str(err.get("message")),
                                       err.get("field"))
            return StreamReply.model_validate(reply)
