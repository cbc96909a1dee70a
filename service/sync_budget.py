"""The time budget of one synchronous request: cooperative cancellation at a deadline.

A synchronous workspace map or trajectory sampling runs in a server thread; it is given a
:class:`Deadline` (the ``cancel`` token of ``solvers.workspace.compute_map``, polled between
chunks; the trajectory routes sample in chunks and check it between them). Past the deadline the
work stops, the thread is free again, and the client gets :func:`budget_exceeded` (503 with
``Retry-After`` and the job route to use instead).
"""

from __future__ import annotations

import time

from api_schemas.errors import ErrorCode
from service.errors import ServiceError


class Deadline:
    """``threading.Event``-like token that becomes set ``seconds`` after construction."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self._end = time.monotonic() + seconds

    def is_set(self) -> bool:
        return time.monotonic() >= self._end

    def remaining(self) -> float:
        """Seconds left (negative once past) [s]."""
        return self._end - time.monotonic()


class BudgetExceeded(ServiceError):
    """503: a synchronous request ran past ``CDPR_SYNC_BUDGET_S`` and was cancelled."""


def budget_exceeded(seconds: float, instead: str) -> BudgetExceeded:
    """The 503 answer; ``instead`` says what to do (e.g. the job route to submit to)."""
    return BudgetExceeded(
        ErrorCode.BUDGET_EXCEEDED,
        f"the request exceeded the synchronous time budget of {seconds:g} s "
        f"(CDPR_SYNC_BUDGET_S) and was cancelled: {instead}",
        None,
        headers={"Retry-After": "1"},
    )
