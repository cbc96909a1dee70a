"""Per-message stream metrics without a lock on the hot path.

A prometheus_client ``Histogram.observe`` plus two ``Counter.inc`` take three locks and a
Python loop over the buckets per message (≈ 2 µs: a tenth of a kernel solve). Each stream
session records into a :class:`CycleSeries` instead, plain integers and a float updated by its
event loop (the only writer of that series); :class:`StreamCycleCollector` sums the series
when ``/metrics`` is scraped, under the same names and labels as before:

* ``cdpr_stream_cycle_seconds`` (histogram; labels robot, encoding): server compute per message;
* ``cdpr_stream_messages_total`` (labels robot, encoding): messages answered;
* ``cdpr_stream_deadline_misses_total`` (label robot): messages past ``stream_deadline_us``.

A scrape that runs while a message is being recorded may see its count without its sum
(nanoseconds apart); every figure stays monotonic.
"""

from __future__ import annotations

import threading
from bisect import bisect_left
from collections.abc import Iterator, Sequence

from prometheus_client.core import CounterMetricFamily, HistogramMetricFamily, Metric
from prometheus_client.utils import floatToGoString


class CycleSeries:
    """The figures of one (robot, encoding): ``record(elapsed)`` per message."""

    __slots__ = ("bounds", "counts", "deadline_s", "misses", "total")

    def __init__(self, bounds: Sequence[float], deadline_s: float) -> None:
        self.bounds = tuple(bounds)
        self.counts = [0] * (len(self.bounds) + 1)  # the last: above every bound (+Inf)
        self.total = 0.0
        self.misses = 0
        self.deadline_s = deadline_s

    def record(self, elapsed: float) -> None:
        """One message that took ``elapsed`` [s] (bucket i holds bounds[i-1] < x ≤ bounds[i])."""
        self.counts[bisect_left(self.bounds, elapsed)] += 1
        self.total += elapsed
        if elapsed > self.deadline_s:
            self.misses += 1


class StreamCycleCollector:
    """The registry's view of every :class:`CycleSeries` (one per robot and encoding)."""

    def __init__(self, bounds: Sequence[float]) -> None:
        self.bounds = tuple(bounds)
        self._series: dict[tuple[str, str], CycleSeries] = {}
        self._lock = threading.Lock()

    def series(self, robot: str, encoding: str, deadline_s: float) -> CycleSeries:
        """The series of ``(robot, encoding)``, created on first use (streams share it)."""
        with self._lock:
            s = self._series.get((robot, encoding))
            if s is None:
                s = self._series[(robot, encoding)] = CycleSeries(self.bounds, deadline_s)
            return s

    def collect(self) -> Iterator[Metric]:
        with self._lock:
            items = sorted(self._series.items())
        cycle = HistogramMetricFamily(
            "cdpr_stream_cycle_seconds",
            "server compute time per stream message",
            labels=["robot", "encoding"],
        )
        messages = CounterMetricFamily(
            "cdpr_stream_messages", "stream messages answered", labels=["robot", "encoding"]
        )
        misses = CounterMetricFamily(
            "cdpr_stream_deadline_misses",
            "stream messages whose server time exceeded the deadline (2 ms)",
            labels=["robot"],
        )
        per_robot: dict[str, int] = {}
        for (robot, encoding), s in items:
            counts, total = list(s.counts), s.total
            cumulative, buckets = 0, []
            for bound, n in zip((*self.bounds, float("inf")), counts, strict=True):
                cumulative += n
                buckets.append((floatToGoString(bound), float(cumulative)))
            cycle.add_metric([robot, encoding], buckets, total)
            messages.add_metric([robot, encoding], float(cumulative))
            per_robot[robot] = per_robot.get(robot, 0) + s.misses
        for robot, n in per_robot.items():
            misses.add_metric([robot], float(n))
        yield cycle
        yield messages
        yield misses


__all__ = ["CycleSeries", "StreamCycleCollector"]
