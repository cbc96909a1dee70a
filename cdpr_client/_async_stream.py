"""The control stream for asyncio code: :class:`AsyncStream` (``AsyncClient.stream()``).

Same protocol, encodings and reply handling as the sync :class:`cdpr_client.Stream` (both build
on :class:`cdpr_client._stream.StreamCodec`), over ``websockets``' asyncio client with Nagle
disabled. Open it with ``async with``::

    async with AsyncClient(url, token=token) as c:
        async with c.stream("rowc", encoding="msgpack") as s:
            reply = await s.step({"pose": [1.5, 0.35, 0.59, 0, 0, 0]})

A 500 Hz loop on one host is better served by the sync ``Client.stream()`` (no event-loop hop
per cycle); this one is for HMIs and gateways that already live in asyncio.
"""

from __future__ import annotations

import asyncio
import socket
import time
from typing import Any

from api_schemas.stream import (
    Encoding,
    StreamMessage,
    StreamReply,
)
from cdpr_client._errors import StreamClosed, StreamTimeout
from cdpr_client._stream import StreamCodec, subprotocol
from cdpr_client._version import USER_AGENT


class AsyncStream(StreamCodec):
    """Sequential request/reply on the websocket at ``url`` (ws:// or wss://).

    ``step`` raises :class:`StreamTimeout` when no reply arrives within ``deadline`` seconds
    (a late reply is discarded by the next step), :class:`StreamReplyError` for an error reply,
    :class:`StreamClosed` when the server closed the stream.
    """

    def __init__(
        self,
        url: str,
        *,
        encoding: Encoding = "json",
        token: str | None = None,
        deadline: float | None = 0.002,
        open_timeout: float = 10.0,
    ) -> None:
        super().__init__(encoding=encoding, deadline=deadline)
        self.url = url
        self._token = token
        self._open_timeout = open_timeout
        self._ws: Any = None
        self.subprotocol: str | None = None

    async def __aenter__(self) -> AsyncStream:
        await self.open()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def open(self) -> None:
        """Connect (the handshake sends the token in the ``Authorization`` header)."""
        from websockets.asyncio.client import connect  # noqa: PLC0415 - optional or heavy, loaded on first use
        from websockets.exceptions import InvalidHandshake, InvalidStatus  # noqa: PLC0415 - optional or heavy, loaded on first use

        headers = {"Authorization": f"Bearer {self._token}"} if self._token else None
        proto = subprotocol(self.encoding)
        try:
            self._ws = await connect(
                self.url,
                subprotocols=[proto],
                additional_headers=headers,
                open_timeout=self._open_timeout,
                compression=None,
                max_size=2**22,
                user_agent_header=USER_AGENT,
            )
        except (InvalidStatus, InvalidHandshake, OSError, TimeoutError) as exc:
            raise StreamClosed(f"handshake failed: {exc}") from exc
        sock = self._ws.transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.subprotocol = self._ws.subprotocol

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()
            self._ws = None

    async def _recv(self, timeout: float | None) -> str | bytes:
        from websockets.exceptions import ConnectionClosed  # noqa: PLC0415 - optional or heavy, loaded on first use

        if self._ws is None:
            raise StreamClosed("stream not open (use `async with client.stream(...)`)")
        try:
            frame: str | bytes = await asyncio.wait_for(self._ws.recv(), timeout)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc
        return frame

    async def send_raw(self, frame: str | bytes) -> None:
        """Send an already encoded frame (tests: malformed messages)."""
        from websockets.exceptions import ConnectionClosed  # noqa: PLC0415 - optional or heavy, loaded on first use

        if self._ws is None:
            raise StreamClosed("stream not open (use `async with client.stream(...)`)")
        try:
            await self._ws.send(frame)
        except ConnectionClosed as exc:
            raise StreamClosed(str(exc)) from exc

    async def recv_raw(self, timeout: float | None = None) -> dict[str, Any]:
        return self._decode(await self._recv(timeout))

    async def step(
        self, state: StreamMessage | dict[str, Any], *, deadline: float | None = None
    ) -> StreamReply:
        """Send one cycle's state and return the server's reply for it."""
        frame, seq = self._prepare(state)
        limit = self.deadline if deadline is None else deadline
        t0 = time.perf_counter()
        await self.send_raw(frame)
        while True:
            remaining = None if limit is None else limit - (time.perf_counter() - t0)
            if remaining is not None and remaining <= 0:
                raise StreamTimeout(seq, limit or 0.0)
            try:
                got = await self._recv(remaining)
            except TimeoutError:
                raise StreamTimeout(seq, limit or 0.0) from None
            reply = self._accept(got, seq, t0)
            if reply is not None:
                return reply


__all__ = ["AsyncStream"]
