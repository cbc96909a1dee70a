"""A minimal websocket client on a plain blocking socket, for tests and benchmarks that need a
client the usual libraries do not model: one that pipelines frames from one thread while
another reads (no lock shared between the two directions), or one that never reads.

Text frames only (RFC 6455): the client's frames carry an all-zero masking key (allowed by the
RFC), so a frame is built without touching its payload; the server's frames are unmasked.
"""

from __future__ import annotations

import base64
import contextlib
import os
import socket
import struct
from collections.abc import Iterable


class StreamClosedByServer(Exception):
    """The server sent a close frame (``code``) or dropped the connection (``code`` None)."""

    def __init__(self, code: int | None) -> None:
        super().__init__(f"closed by the server ({code})")
        self.code = code


def text_frame(payload: bytes) -> bytes:
    """One masked client text frame (zero masking key)."""
    n = len(payload)
    if n < 126:
        head = bytes([0x81, 0x80 | n])
    elif n < 65536:
        head = bytes([0x81, 0xFE]) + struct.pack("!H", n)
    else:
        head = bytes([0x81, 0xFF]) + struct.pack("!Q", n)
    return head + b"\x00\x00\x00\x00" + payload


class RawStream:
    """``s = RawStream(host, port, path)``; ``s.send(frames)`` from one thread,
    ``s.recv()`` from another; ``s.close()``."""

    def __init__(
        self,
        host: str,
        port: int,
        path: str,
        *,
        timeout: float = 60.0,
        receive_buffer: int | None = None,
        source: str | None = None,
    ) -> None:
        self.sock = socket.create_connection(
            (host, port), timeout=timeout, source_address=(source, 0) if source else None
        )
        if receive_buffer is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\n"
                "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise StreamClosedByServer(None)
            head += chunk
        if not head.startswith(b"HTTP/1.1 101"):
            raise ConnectionError(head.decode(errors="replace").splitlines()[0])
        self._buf = b""

    def send(self, payloads: Iterable[bytes]) -> None:
        """Send one text frame per payload, as fast as the socket takes them."""
        self.sock.sendall(b"".join(text_frame(p) for p in payloads))

    def _read(self, n: int) -> bytes:
        while len(self._buf) < n:
            try:
                chunk = self.sock.recv(65536)
            except (ConnectionResetError, BrokenPipeError):
                raise StreamClosedByServer(None) from None
            if not chunk:
                raise StreamClosedByServer(None)
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def recv(self) -> str:
        """The next text message (pings are skipped); StreamClosedByServer on a close."""
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack("!H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack("!Q", self._read(8))[0]
            payload = self._read(n)
            opcode = b0 & 0x0F
            if opcode == 0x1:
                return payload.decode()
            if opcode == 0x8:
                code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else None
                raise StreamClosedByServer(code)

    def close(self) -> None:
        """Send a normal close (1000) when possible, then close the socket."""
        with contextlib.suppress(OSError):
            self.sock.sendall(bytes([0x88, 0x82]) + b"\x00\x00\x00\x00" + struct.pack("!H", 1000))
        self.sock.close()


__all__ = ["RawStream", "StreamClosedByServer", "text_frame"]
