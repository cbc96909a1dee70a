"""Retention of finished jobs: which ones to delete (pure), oldest finished first.

A finished job (succeeded, failed, cancelled) is deleted, with its result, when it is older than
``max_age_s``, or when keeping it would exceed ``max_count`` finished jobs or ``max_bytes`` of
stored results (the newest are kept). Queued and running jobs are never candidates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime


@dataclass(frozen=True)
class RetentionPolicy:
    max_count: int  # finished jobs kept
    max_age_s: float  # [s] since finished
    max_bytes: int  # [B] of stored (compressed) results


@dataclass(frozen=True)
class FinishedJob:
    id: str
    finished_at: str  # ISO 8601, UTC ('…Z')
    result_bytes: int  # [B]


def _age_s(finished_at: str, now: datetime) -> float:
    try:
        t = datetime.fromisoformat(finished_at.replace("Z", "+00:00"))
    except ValueError:
        return float("inf")  # unreadable: treat as ancient
    return (now - t).total_seconds()


def expired(jobs: Sequence[FinishedJob], policy: RetentionPolicy, now: datetime) -> list[str]:
    """Ids to delete; ``jobs`` in any order, ``now`` timezone-aware."""
    newest_first = sorted(jobs, key=lambda j: j.finished_at, reverse=True)
    out: list[str] = []
    kept = 0
    kept_bytes = 0
    full = False  # once a limit is reached, every older job goes too
    for job in newest_first:
        full = full or kept >= policy.max_count or kept_bytes + job.result_bytes > policy.max_bytes
        if full or _age_s(job.finished_at, now) > policy.max_age_s:
            out.append(job.id)
            continue
        kept += 1
        kept_bytes += job.result_bytes
    return out
