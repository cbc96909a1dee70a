"""Deprecated location of the client-side round-trip benchmark (issue 15.5).

It moved to :mod:`cdpr_client.benchmark` (client side only); import it from there. This
re-export remains only until bench/bench_service.py has switched, then goes.
"""

from cdpr_client.benchmark import (
    Stats,
    parallel_streams,
    rest_distribute,
    stream_round_trips,
    summarize,
)
from cdpr_client.benchmark import sweep_pose as _pose

__all__ = ["Stats", "_pose", "parallel_streams", "rest_distribute", "stream_round_trips",
           "summarize"]
