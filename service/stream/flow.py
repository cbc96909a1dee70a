"""Isolation between stream connections: the per-connection in-flight limit, back-pressure to
one client only, the slow-reader close, and yielding the event loop between frames.

Every connection gets a bounded share of its event loop (the HTTP app's or the stream plane's):

* **In-flight limit N** (``CDPR_STREAM_MAX_IN_FLIGHT``, default 64). A reply the client has not
  read yet stays in the server's write buffer once the socket's kernel buffers are full;
  :class:`Outbox` counts those replies exactly (byte accounting on the transport's FIFO write
  buffer). Once N replies are held, the connection's reader stops: its socket is not read again
  (uvicorn pauses reading a connection whose frames the app does not take) until the client has
  read enough for the count to fall below N. The back-pressure reaches that client alone (its
  TCP window closes); replies stay in order (one reader loop per connection, one reply per
  frame, answered in arrival order).
* **Slow readers.** A connection held at its limit without the client reading for
  ``CDPR_STREAM_SLOW_READER_TIMEOUT_S`` (10 s) is closed with code **4408** (reason
  ``slow reader``) and its transport aborted, so the memory it holds is given back: at most N
  replies, the frames of one socket read (≤ 256 KiB) and the kernel's socket buffers.
* **Yielding, and a bounded share.** A connection with frames already waiting (a pipelining
  client) gives the event loop back after every reply (``asyncio.sleep(0)``), so a backlog of
  thousands of frames is served one frame per loop turn, interleaved with every other
  connection and with the HTTP requests on the same loop, never run to its end first; and its
  backlog takes at most a quarter of the loop's time (:class:`Share`), so a flood leaves CPU to the
  rest of the process (the HTTP thread pool needs the GIL) and of the host. The kernel buffers
  of a stream connection are small (:func:`bound_buffers`), so the frame parser never works
  through thousands of frames of one socket read at once. A client that sends one frame per
  cycle and reads its reply never has a backlog and pays nothing for this.

The transport is reached through the uvicorn protocol behind the ASGI ``receive`` callable
(:func:`protocol_of`); under another server (the in-process test client) there is no transport
to measure: the reader then leaves flow control to that server.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import socket
import time
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, Protocol


class _Transport(Protocol):
    def get_write_buffer_size(self) -> int: ...

    def abort(self) -> None: ...


@dataclass(frozen=True)
class FlowLimits:
    """``max_in_flight``: replies held unread before the reader stops (N);
    ``slow_reader_timeout_s``: how long a connection may stay at N without the client reading
    before it is closed [s]."""

    max_in_flight: int = 64
    slow_reader_timeout_s: float = 10.0
    #: [B] the connection's kernel receive buffer (SO_RCVBUF); much smaller ones make Linux
    #: drop the segments of a pipelining client (its throughput then collapses)
    receive_buffer_bytes: int = 65536
    send_buffer_bytes: int = 65536  # [B] the connection's kernel send buffer (SO_SNDBUF)
    backlog_share: float = 0.25  # of its loop's time a connection's backlog may take


class Outbox:
    """The replies of one connection still in its transport's write buffer, oldest first.

    The write buffer is a FIFO of bytes: after each write, the bytes the new reply added are
    appended; when the buffer has shrunk, the oldest replies are the ones that left (first
    partially, then whole). :attr:`held` is then the exact number of replies (wholly or partly)
    the client has not taken yet."""

    def __init__(self, transport: _Transport | None) -> None:
        self.transport = transport
        self._sizes: collections.deque[int] = collections.deque()
        self._total = 0  # [B] sum of _sizes
        self.peak = 0  # the largest number of replies held at once

    @property
    def held(self) -> int:
        return len(self._sizes)

    def buffered(self) -> int:
        """[B] in the transport's write buffer now (0 without a transport)."""
        t = self.transport
        return 0 if t is None else t.get_write_buffer_size()

    def settle(self, size: int | None = None) -> int:
        """Forget the replies that left the buffer (``size`` [B]: its size now); how many are
        still held."""
        if size is None:
            size = self.buffered()
        excess = self._total - size
        while excess > 0 and self._sizes:
            head = self._sizes[0]
            if head <= excess:
                self._sizes.popleft()
                self._total -= head
                excess -= head
            else:
                self._sizes[0] = head - excess
                self._total -= excess
                excess = 0
        return len(self._sizes)

    def wrote(self, before: int) -> int:
        """Account one reply just written (``before`` [B]: the buffer's size just before the
        write); the number of replies held now."""
        after = self.buffered()
        self.settle(before)
        added = after - before
        if added > 0:
            self._sizes.append(added)
            self._total += added
            self.peak = max(self.peak, len(self._sizes))
        return len(self._sizes)

    async def drained_below(self, limit: int, timeout_s: float) -> bool:
        """Wait until fewer than ``limit`` replies are held; False when the client read
        nothing for ``timeout_s`` [s] (a slow reader). Polls with a growing period (1–20 ms):
        a stalled connection costs its loop a few wake-ups per second."""
        period = 0.001
        last = self._total
        deadline = time.monotonic() + timeout_s
        while self.settle() >= limit:
            if self._total < last:  # the client reads, slowly: it keeps its connection
                last = self._total
                deadline = time.monotonic() + timeout_s
            elif time.monotonic() > deadline:
                return False
            await asyncio.sleep(period)
            period = min(0.02, 2 * period)
        return True


def bound_buffers(transport: Any | None, limits: FlowLimits) -> None:
    """Shrink the connection's kernel socket buffers. Receive: one socket read then carries at
    most about ``receive_buffer_bytes`` [B] of frames (a few hundred plain messages: the kernel
    charges every small segment its own buffer), so the server's frame parser, which runs over
    a whole read without yielding, never works through a large backlog in one go (a 256 KiB
    read of pipelined frames is thousands of them). Send: the
    replies a client leaves unread fill ``send_buffer_bytes`` [B] of kernel memory (≈ 200
    replies) before the in-flight count sees them, instead of megabytes."""
    if transport is None:
        return
    sock = transport.get_extra_info("socket")
    if sock is None:
        return
    with contextlib.suppress(OSError, AttributeError):
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, limits.receive_buffer_bytes)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, limits.send_buffer_bytes)


class Share:
    """The loop time a connection's backlog may take: after every frame answered while more
    wait, :meth:`turn` yields; once the frames' cost [s] beyond ``share`` of the time adds up
    to 2 ms, it pauses that long (a connection alone with a backlog gets ``share`` of a core,
    the rest stays free for the other connections, the HTTP requests and the host)."""

    PAUSE_S = 0.002  # [s] debt that makes a pause (timers are ~1 ms granular)

    def __init__(self, share: float) -> None:
        self._factor = (1.0 - share) / share
        self._debt = 0.0

    def idle(self) -> None:
        """No frame waits: the backlog is over, its debt forgiven."""
        self._debt = 0.0

    async def turn(self, cost_s: float, more: bool) -> None:
        """After a frame that took ``cost_s`` [s]; ``more``: frames wait."""
        if not more:
            self._debt = 0.0
            return
        self._debt += cost_s * self._factor
        if self._debt >= self.PAUSE_S:
            pause, self._debt = self._debt, 0.0
            await asyncio.sleep(pause)
        else:
            await asyncio.sleep(0)


class Cadence:
    """A stream's message period, learnt from arrival times [s] (an exponential average of the
    gaps shorter than :attr:`MAX_PERIOD_S`), and when to rehearse before the next message:
    ``lead_s`` [s] ahead of the moment it is due."""

    MAX_PERIOD_S = 0.1  # [s] longer gaps are not a control loop: no rehearsal
    WEIGHT = 0.125  # of a new gap in the average

    def __init__(self, lead_s: float) -> None:
        self.lead_s = lead_s
        self.period: float | None = None  # [s]
        self._last: float | None = None

    def arrived(self, t: float) -> None:
        """A message arrived at ``t`` [s] (any monotonic clock, the same every call)."""
        last, self._last = self._last, t
        if last is None:
            return
        gap = t - last
        if not 0.0 < gap <= self.MAX_PERIOD_S:
            self.period = None
            return
        p = self.period
        self.period = gap if p is None else p + self.WEIGHT * (gap - p)

    def rehearsal_at(self, now: float) -> float | None:
        """When to rehearse [s, the clock of :meth:`arrived`]; None: no period known yet, or
        that moment has passed (the lead is longer than what is left of the period)."""
        if self.period is None or self._last is None:
            return None
        at = self._last + self.period - self.lead_s
        return at if at > now else None


class WarmMarks:
    """When each kind of solve (a key: robot and method) last ran on this event loop [s, the
    loop's clock], so that the streams of one loop share their rehearsals.

    A rehearsal exists to find the code and the robot's data warm when a message comes after an
    idle gap; when another stream of the same robot and method was answered or rehearsed on
    this loop less than ``window`` ago, they are warm already, and the rehearsal would only
    take the CPU (several streams: one rehearsal per stream per period, each one the cost of a
    solve, in the middle of another stream's round trip). :meth:`due` says whether to rehearse;
    :attr:`skipped` counts the rehearsals it saved."""

    def __init__(self) -> None:
        self._at: dict[Hashable, float] = {}
        self.skipped = 0

    def ran(self, key: Hashable, t: float) -> None:
        """A solve of ``key`` (a message, or a rehearsal) ran at ``t`` [s]."""
        self._at[key] = t

    def due(self, key: Hashable, now: float, window: float) -> bool:
        """Rehearse ``key`` now (``now`` [s])? False, counted, when one ran within ``window``
        [s]."""
        last = self._at.get(key)
        if last is not None and now - last < window:
            self.skipped += 1
            return False
        return True


def protocol_of(receive: Any) -> Any | None:
    """The uvicorn websocket protocol behind an ASGI ``receive`` callable (a bound method of
    it), when it has a transport and a frame queue; None under another server."""
    proto = getattr(receive, "__self__", None)
    if proto is None or not hasattr(proto, "transport") or not hasattr(proto, "queue"):
        return None
    return proto


def backlog(proto: Any | None) -> bool:
    """True when frames of this connection already wait to be answered (False without a
    protocol: nothing to measure)."""
    if proto is None:
        return False
    queue = proto.queue
    return bool(queue.qsize()) if isinstance(queue, asyncio.Queue) else True


__all__ = [
    "Cadence",
    "FlowLimits",
    "Outbox",
    "Share",
    "WarmMarks",
    "backlog",
    "bound_buffers",
    "protocol_of",
]
