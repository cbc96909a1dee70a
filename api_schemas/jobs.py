"""Background-job wire types."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

JobState = Literal["queued", "running", "succeeded", "failed", "cancelled"]
TERMINAL_STATES: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})


class JobInfo(BaseModel):
    id: str
    kind: str = Field(description="'workspace', 'calibration', ...")
    robot_id: str | None = None
    state: JobState
    progress: float = Field(ge=0.0, le=1.0, description="fraction done")
    eta_s: float | None = Field(default=None, description="estimated seconds to completion")
    submitted_at: str
    started_at: str | None = None
    finished_at: str | None = None
    error: str | None = None
    result_url: str | None = None


class JobList(BaseModel):
    jobs: list[JobInfo]


class JobResult(BaseModel):
    id: str
    kind: str
    state: JobState
    result: dict[str, Any]
