"""Per-caller limits on expensive routes: a token bucket per (caller, route) for the rate and a
counter per caller for the concurrency. Over either limit the request is answered 429 with a
``Retry-After`` header (service/security/auth.py) before any work is done.

Settings: ``CDPR_TOKEN_RATE_PER_S`` (refill rate of each bucket), ``CDPR_TOKEN_BURST`` (bucket
size), ``CDPR_TOKEN_CONCURRENCY`` (expensive requests in flight per caller). The tables are
bounded: idle buckets are forgotten when there are more than ``max_keys``.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass


@dataclass
class _Bucket:
    tokens: float
    stamp: float


class CallerLimits:
    """``retry = limits.acquire(caller, route)``; None: admitted (call :meth:`release`)."""

    def __init__(
        self, rate_per_s: float, burst: int, concurrency: int, max_keys: int = 10_000
    ) -> None:
        self.rate_per_s = rate_per_s
        self.burst = burst
        self.concurrency = concurrency
        self.max_keys = max_keys
        self._buckets: dict[tuple[str, str], _Bucket] = {}
        self._in_flight: dict[str, int] = {}
        self._lock = threading.Lock()

    def acquire(self, caller: str, route: str) -> float | None:
        """Admit one request of ``caller`` on ``route``, or the seconds to wait (≥ 1)."""
        now = time.monotonic()
        with self._lock:
            if self._in_flight.get(caller, 0) >= self.concurrency:
                return 1.0
            key = (caller, route)
            b = self._buckets.get(key)
            if b is None:
                if len(self._buckets) >= self.max_keys:
                    self._forget_idle(now)
                b = self._buckets[key] = _Bucket(float(self.burst), now)
            b.tokens = min(float(self.burst), b.tokens + (now - b.stamp) * self.rate_per_s)
            b.stamp = now
            if b.tokens < 1.0:
                return float(max(1, math.ceil((1.0 - b.tokens) / self.rate_per_s)))
            b.tokens -= 1.0
            self._in_flight[caller] = self._in_flight.get(caller, 0) + 1
        return None

    def release(self, caller: str) -> None:
        with self._lock:
            n = self._in_flight.get(caller, 0) - 1
            if n > 0:
                self._in_flight[caller] = n
            else:
                self._in_flight.pop(caller, None)

    def _forget_idle(self, now: float) -> None:
        full = [
            k
            for k, b in self._buckets.items()
            if b.tokens + (now - b.stamp) * self.rate_per_s >= self.burst
        ]
        for k in full or list(self._buckets)[: len(self._buckets) // 2]:
            del self._buckets[k]


__all__ = ["CallerLimits"]
