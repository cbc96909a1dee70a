"""Per-thread pools of solver contexts for the stateless REST routes.

A ``DistributionContext`` does its set-up lazily on its first solve (hundreds of µs); REST
routes run in a thread pool, so each worker thread keeps one context per robot version and
clears its per-call state (previous tensions) before every request: REST answers stay
independent of each other while the set-up is paid once per thread."""

from __future__ import annotations

import threading

from service.registry import RobotRecord
from solvers.tension import DistributionContext


class ContextPool:
    def __init__(self) -> None:
        self._local = threading.local()

    def get(self, rec: RobotRecord) -> DistributionContext:
        pool: dict[tuple[str, int], DistributionContext] | None = getattr(self._local, "pool", None)
        if pool is None:
            pool = self._local.pool = {}
        key = (rec.id, rec.version)
        ctx = pool.get(key)
        if ctx is None or ctx.robot is not rec.robot:
            ctx = pool[key] = DistributionContext(rec.robot)
        ctx.previous = None  # stateless: no continuity between REST calls
        return ctx
