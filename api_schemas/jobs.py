"""Background-job wire types."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

JobState = Literal["queued", "running", "succeeded", "failed", "cancelled"]
TERMINAL_STATES: frozenset[str] = frozenset({"succeeded", "failed", "cancelled"})


class JobCost(BaseModel):
    """The server's estimate at submission (refined from the jobs it has finished)."""

    poses: int | None = Field(default=None, description="poses to evaluate (None: not sized)")
    estimated_s: float = Field(ge=0.0, description="estimated run time [s] once started")
    queued_ahead: int = Field(default=0, ge=0, description="jobs queued or running before it")
    estimated_start_s: float = Field(
        default=0.0, ge=0.0, description="estimated wait before it starts [s]"
    )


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
    cost: JobCost | None = Field(default=None, description="estimate made at submission")
    result_bytes: int | None = Field(
        default=None, ge=0, description="stored (compressed) size of the result [B]"
    )
    deleted: bool = Field(
        default=False, description="true in the answer to a DELETE that removed the job"
    )


class JobList(BaseModel):
    jobs: list[JobInfo]


class JobResult(BaseModel):
    id: str
    kind: str
    state: JobState
    result: dict[str, Any]
