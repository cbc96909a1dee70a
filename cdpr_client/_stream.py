"""Control-loop stream: one ``step(state) -> reply`` per control cycle.

Transports: :class:`SansIOTransport` (default for ws://: a plain socket driven by websockets'
sans-I/O protocol in the caller's thread, TCP_NODELAY), :class:`WebsocketsTransport`
(``websockets`` sync client; also wss://) and :class:`InProcessTransport` (wraps an
in-process websocket session, e.g. Starlette's ``TestClient.websocket_connect(...)``, for
tests; it has no receive timeout).
"""

from __future__ import annotations

import socket
import time
from contextlib import ExitStack
from typing import TYPE_CHECKING, Any, Protocol
from urllib.parse import urlsplit

import msgpack
import orjson

from api_schemas.stream import (
    SUBPROTOCOL_JSON,
    SUBPROTOCOL_MSGPACK,
    Encoding,
    StreamMessage,
    StreamReply,
)
from cdpr_client._errors import StreamClosed, StreamReplyError, StreamTimeout
from cdpr_client._version import USER_AGENT

if TYPE_CHECKING:
    from websockets.typing import Subprotocol


def subprotocol(encoding: Encoding) -> Subprotocol:
    """The websocket subprotocol that negotiates ``encoding`` (``api_schemas.stream`` names)."""
    from websockets.typing import Subprotocol  # noqa: PLC0415 - optional or heavy, loaded on first use

    return Subprotocol(SUBPROTOCOL_MSGPACK if encoding == "msgpack" else SUBPROTOCOL_JSON)


class StreamTransport(Protocol):
    def send(self, frame: str | bytes) -> None: ...
    def recv(self, timeout: float | None) -> str | bytes: ...
    def close(self) -> None: ...


class WebsocketsTransport:
    """A real websocket (``websockets.sync.client``) with Nagle disabled."""

    def __init__(
        self,
        url: str,
        *,
        encoding: Encoding = "json",
        token: str | None = None,
        open_timeout: float = 10.0,
    ) -> None:
        from websockets.sync.client import connect  # noqa: PLC0415 - optional or heavy, loaded on first use

        parts = urlsplit(url)
        host = parts.hostname or "127.0.0.1"
        port = parts.port or (443 if parts.scheme == "wss" else 80)
        sock = socket.create_connection((host, port), timeout=open_timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        headers = {"Authorization": f"Bearer {token}"} if token else None
        proto = subprotocol(encoding)
        # entered as a context manager (websockets ≥ 17.1 deprecates bare connect()); the
        # ExitStack keeps the connection open for the object's life and closes it in close()
        self._exit = ExitStack()
        self._ws = self._exit.enter_context(
            connect(
                url,
                sock=sock,
                subprotocols=[proto],
                additional_headers=headers,
                open_timeout=open_timeout,
                compression=None,
                max_size=2**22,
                user_agent_header=USER_AGENT,
            )
        )
        self.subprotocol = self._ws.subprotocol
        self._check_accepted(open_timeout)

    def _check_accepted(self, timeout: float) -> None:
        """A refused stream is accepted and closed at once (1008 bad token, 4404 unknown robot,
        …): one ping round trip at open turns that close into :class:`StreamClosed` here,
        with the server's code and reason, instead of at the first step."""
        from websockets.exceptions import ConnectionClosed  # noqa: PLC0415 - optional or heavy, loaded on first use
        from websockets.protocol import State  # noqa: PLC0415 - optional or heavy, loaded on first use

        deadline = time.monotonic() + timeout
        try:
            # ack_on_close: a close sets the event too, so a refusal is seen at once
            pong = self._ws.ping(ack_on_close=True)
            if pong.wait(timeout) and self._ws.state is State.OPEN:
                return
        except ConnectionClosed:
            pass
        # the close frame may still be on its way: let the reader finish the closing handshake
        self._ws.recv_events_thread.join(max(0.0, deadline - time.monotonic()))
        code, reason = self._ws.close_code, self._ws.close_reason
        self.close()
        if code is None:
            raise StreamClosed(f"no answer from the server to the open check within {timeout:g} s")
        raise StreamClosed(f"stream refused by the server ({code}: {reason})")

    def send(self, frame: str | bytes) -> None:
        from websockets.exceptions import ConnectionClosed  # noqa: PLC0415 - optional or heavy, loaded on first use

        try:
            self._ws.send(frame)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc

    def recv(self, timeout: float | None) -> str | bytes:
        from websockets.exceptions import ConnectionClosed  # noqa: PLC0415 - optional or heavy, loaded on first use

        try:
            return self._ws.recv(timeout=timeout)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc

    def close(self) -> None:
        self._exit.close()


class SansIOTransport:
    """A websocket on a plain blocking socket driven by ``websockets``' sans-I/O protocol in the
    caller's thread: no background reader thread, so a reply costs no thread hand-off (the
    lowest-latency choice for a one-message-per-cycle control loop)."""

    def __init__(
        self,
        url: str,
        *,
        encoding: Encoding = "json",
        token: str | None = None,
        open_timeout: float = 10.0,
    ) -> None:
        from websockets.client import ClientProtocol  # noqa: PLC0415 - optional or heavy, loaded on first use
        from websockets.protocol import State  # noqa: PLC0415 - optional or heavy, loaded on first use
        from websockets.uri import parse_uri  # noqa: PLC0415 - optional or heavy, loaded on first use

        self._State = State
        parts = urlsplit(url)
        if parts.scheme == "wss":
            raise ValueError("SansIOTransport speaks ws:// only; use WebsocketsTransport for wss")
        host = parts.hostname or "127.0.0.1"
        port = parts.port or 80
        self._sock = socket.create_connection((host, port), timeout=open_timeout)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        proto = subprotocol(encoding)
        self._ws = ClientProtocol(parse_uri(url), subprotocols=[proto], max_size=2**22)
        request = self._ws.connect()
        if "User-Agent" in request.headers:  # websockets ≥ 14 adds its own
            del request.headers["User-Agent"]
        request.headers["User-Agent"] = USER_AGENT
        if token:
            request.headers["Authorization"] = f"Bearer {token}"
        self._ws.send_request(request)
        self._flush()
        self._pending: list[Any] = []
        deadline = time.monotonic() + open_timeout
        while self._ws.state is not State.OPEN:
            if self._ws.state is State.CLOSED or time.monotonic() > deadline:
                if self._ws.handshake_exc is None and self._ws.close_code is not None:
                    # accepted and closed at once (the 101 and the close in one read)
                    raise StreamClosed(
                        f"stream refused by the server ({self._ws.close_code}: "
                        f"{self._ws.close_reason})"
                    )
                raise StreamClosed(f"handshake failed: {self._ws.handshake_exc}")
            self._read(max(1e-3, deadline - time.monotonic()))
            if self._ws.handshake_exc is not None:
                raise StreamClosed(f"handshake refused: {self._ws.handshake_exc}")
        self.subprotocol = proto
        self._check_accepted(deadline)

    def _check_accepted(self, deadline: float) -> None:
        """One ping round trip at open: a refused stream (accepted, then closed at once with
        1008 / 4404 …) raises :class:`StreamClosed` here with the server's code and reason."""
        from websockets.frames import Opcode  # noqa: PLC0415 - optional or heavy, loaded on first use

        self._ws.send_ping(b"open")
        self._flush()
        while True:
            for k, event in enumerate(self._pending):
                opcode = getattr(event, "opcode", None)
                if opcode is Opcode.PONG:
                    del self._pending[k]
                    return
                if opcode is Opcode.CLOSE:
                    code, reason = self._ws.close_code, self._ws.close_reason
                    self.close()
                    raise StreamClosed(f"stream refused by the server ({code}: {reason})")
            if self._ws.state is self._State.CLOSED or time.monotonic() > deadline:
                raise StreamClosed(f"stream refused by the server ({self._ws.close_code})")
            self._read(max(1e-3, deadline - time.monotonic()))

    def _flush(self) -> None:
        for chunk in self._ws.data_to_send():
            if chunk:
                self._sock.sendall(chunk)

    def _read(self, timeout: float | None) -> None:
        self._sock.settimeout(timeout)
        try:
            data = self._sock.recv(1 << 16)
        except TimeoutError:
            raise
        except OSError as exc:
            raise StreamClosed(str(exc)) from exc
        if data:
            self._ws.receive_data(data)
        else:
            self._ws.receive_eof()
        self._flush()  # pongs, close replies
        for event in self._ws.events_received():
            self._pending.append(event)

    def send(self, frame: str | bytes) -> None:
        if self._ws.state is not self._State.OPEN:
            raise StreamClosed("connection closed")
        if isinstance(frame, bytes):
            self._ws.send_binary(frame)
        else:
            self._ws.send_text(frame.encode())
        self._flush()

    def recv(self, timeout: float | None) -> str | bytes:
        from websockets.frames import Opcode  # noqa: PLC0415 - optional or heavy, loaded on first use

        deadline = None if timeout is None else time.perf_counter() + timeout
        while True:
            while self._pending:
                event = self._pending.pop(0)
                opcode = getattr(event, "opcode", None)
                if opcode is Opcode.TEXT:
                    return bytes(event.data).decode()
                if opcode is Opcode.BINARY:
                    return bytes(event.data)
                if opcode is Opcode.CLOSE:
                    raise StreamClosed(f"closed by the server ({self._ws.close_code})")
            if self._ws.state is self._State.CLOSED:
                raise StreamClosed("connection closed")
            remaining = None if deadline is None else deadline - time.perf_counter()
            if remaining is not None and remaining <= 0:
                raise TimeoutError
            self._read(remaining)

    def close(self) -> None:
        try:
            if self._ws.state is self._State.OPEN:
                self._ws.send_close()
                self._flush()
        except OSError:
            pass
        finally:
            self._sock.close()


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


def _json_default(x: Any) -> Any:
    """What orjson does not take by itself: float subclasses (numpy scalars), array-likes."""
    if isinstance(x, float):
        return float(x)
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"cannot encode {type(x).__name__} in a stream message")


class StreamCodec:
    """What the sync :class:`Stream` and the async ``AsyncStream`` share: the encoding, ``seq``
    numbering and the reading of a reply (stale replies skipped, error replies raised)."""

    def __init__(self, *, encoding: Encoding = "json", deadline: float | None = 0.002) -> None:
        self.encoding = encoding
        self.deadline = deadline
        self._seq = 0
        self.last_round_trip: float = 0.0

    def _encode(self, obj: dict[str, Any]) -> str | bytes:
        if self.encoding == "msgpack":
            return msgpack.packb(obj, use_bin_type=True)
        return orjson.dumps(obj, default=_json_default, option=orjson.OPT_SERIALIZE_NUMPY).decode()

    def _decode(self, frame: str | bytes) -> dict[str, Any]:
        if isinstance(frame, bytes) and self.encoding == "msgpack":
            out = msgpack.unpackb(frame, raw=False)
        else:
            out = orjson.loads(frame)
        if not isinstance(out, dict):
            raise StreamClosed("unexpected reply")
        return out

    def _prepare(self, state: StreamMessage | dict[str, Any]) -> tuple[str | bytes, int]:
        """The encoded frame of one cycle's state and its ``seq`` (assigned if absent)."""
        payload = (
            state.model_dump(exclude_none=True)
            if isinstance(state, StreamMessage)
            else {k: v for k, v in state.items() if v is not None}
        )
        if "seq" not in payload:
            self._seq += 1
            payload["seq"] = self._seq
        else:
            self._seq = int(payload["seq"])
        return self._encode(payload), int(payload["seq"])

    def _accept(self, frame: str | bytes, seq: int, t0: float) -> StreamReply | None:
        """The reply in ``frame`` for ``seq``; None for a late reply to an earlier step."""
        reply = self._decode(frame)
        rseq = reply.get("seq")
        if isinstance(rseq, int) and rseq < seq:
            return None  # a late reply to an earlier, timed-out step
        self.last_round_trip = time.perf_counter() - t0
        if "error" in reply:
            err = reply["error"] or {}
            raise StreamReplyError(
                rseq, str(err.get("code")), str(err.get("message")), err.get("field")
            )
        return StreamReply.model_validate(reply)


class Stream(StreamCodec):
    """Sequential request/reply over a transport; ``seq`` numbers are assigned if absent.

    ``step`` raises :class:`StreamTimeout` when no reply arrives within ``deadline`` seconds
    (a late reply is discarded by the next step), :class:`StreamReplyError` for an error reply.
    """

    def __init__(
        self,
        transport: StreamTransport,
        *,
        encoding: Encoding = "json",
        deadline: float | None = 0.002,
    ) -> None:
        super().__init__(encoding=encoding, deadline=deadline)
        self.transport = transport

    def __enter__(self) -> Stream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.transport.close()

    def send_raw(self, frame: str | bytes) -> None:
        """Send an already encoded frame (tests: malformed messages)."""
        self.transport.send(frame)

    def recv_raw(self, timeout: float | None = None) -> dict[str, Any]:
        return self._decode(self.transport.recv(timeout))

    def step(
        self, state: StreamMessage | dict[str, Any], *, deadline: float | None = None
    ) -> StreamReply:
        """Send one cycle's state and return the server's reply for it."""
        frame, seq = self._prepare(state)
        limit = self.deadline if deadline is None else deadline
        t0 = time.perf_counter()
        self.transport.send(frame)
        while True:
            remaining = None if limit is None else limit - (time.perf_counter() - t0)
            if remaining is not None and remaining <= 0:
                raise StreamTimeout(seq, limit or 0.0)
            try:
                got = self.transport.recv(remaining)
            except TimeoutError:
                raise StreamTimeout(seq, limit or 0.0) from None
            reply = self._accept(got, seq, t0)
            if reply is not None:
                return reply
