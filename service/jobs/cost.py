"""Job cost estimates: seconds per pose per job kind, learnt from the jobs that finished.

``estimate(kind, poses)`` [s] = poses × rate(kind) (or a fixed guess for unsized kinds); each
successful job updates rate(kind) by an exponential moving average of its measured s/pose, so the
estimate follows the host (a loaded CI box or a fast server) after a few jobs.
"""

from __future__ import annotations

import threading

# s/pose of a wrench-feasibility map on one worker and s/sample of a sampled trajectory with its
# tension scan (8 cables, measured on a 2-core box: ~70 µs), and seconds for an unsized job
# (a calibration)
DEFAULT_RATE_S = {"workspace": 2e-4, "trajectory": 1e-4}
DEFAULT_UNSIZED_S = 30.0
SMOOTHING = 0.3  # weight of the newest job


class CostModel:
    def __init__(self) -> None:
        self._rate = dict(DEFAULT_RATE_S)
        self._unsized: dict[str, float] = {}
        self._lock = threading.Lock()

    def estimate(self, kind: str, poses: int | None) -> float:
        """Estimated run time [s] of a job of ``kind`` over ``poses`` poses."""
        with self._lock:
            if poses is None:
                return self._unsized.get(kind, DEFAULT_UNSIZED_S)
            return poses * self._rate.get(kind, DEFAULT_RATE_S["workspace"])

    def observe(self, kind: str, poses: int | None, elapsed_s: float) -> None:
        """Learn from a finished job that took ``elapsed_s`` [s]."""
        with self._lock:
            if poses is None or poses <= 0:
                old = self._unsized.get(kind, DEFAULT_UNSIZED_S)
                self._unsized[kind] = (1 - SMOOTHING) * old + SMOOTHING * elapsed_s
                return
            old = self._rate.get(kind, DEFAULT_RATE_S["workspace"])
            self._rate[kind] = (1 - SMOOTHING) * old + SMOOTHING * (elapsed_s / poses)
