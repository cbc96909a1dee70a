"""Service configuration: one pydantic-settings ``Settings`` (environment prefix ``CDPR_``).

Examples: ``CDPR_DB_PATH=/var/lib/cdpr/cdpr.sqlite3``, ``CDPR_TOKEN_FILE=/run/secrets/cdpr``,
``CDPR_HOST=0.0.0.0`` (requires a token), ``CDPR_DASK_SCHEDULER=tcp://10.0.0.5:8786``,
``CDPR_CORS_ORIGINS='["https://hmi.local"]'``.
"""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# Tension methods a control stream may use (issue 13.4): closed forms and the compiled polygon
# kernels, each a bounded per-message cost well inside the 2 ms cycle. Refused at stream open
# (REST and batch calls only): ``sotda_exact`` (vertex enumeration: 57 ms measured inline; 88 ms
# p50 on ROWC on a loaded 2-core box), ``sotda_grid`` (138 ms p50), ``lp_feasibility`` (19 ms)
# and the QP methods (iterative, 0.5-1.5 ms p50 and up to 13 ms on the same box: no bound).
STREAM_METHODS: frozenset[str] = frozenset({
    "pseudo_inverse", "closed_form", "closed_form_improved", "barycenter", "sotda_corners",
    "intermediate",
})


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="CDPR_", env_file=None, extra="ignore")

    db_path: Path = Field(default=Path("./var/cdpr.sqlite3"), description="SQLite database file")
    token: SecretStr | None = Field(default=None, description="bearer token for mutations/stream")
    token_file: Path | None = Field(default=None, description="file holding the bearer token")
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)

    max_request_bytes: int = Field(default=2_000_000, ge=1024, description="request body limit")
    max_batch_poses: int = Field(default=10_000, ge=1, description="poses per batch request")
    max_sync_grid_points: int = Field(default=5_000, ge=1, description="sync workspace limit")
    max_grid_points: int = Field(default=1_000_000, ge=1, description="workspace job limit")
    max_trajectory_samples: int = Field(default=200_000, ge=10,
                                        description="samples of a synchronous trajectory")
    max_sync_path_segments: int = Field(
        default=1000, ge=1, description="segments of a synchronous path (G-code lines): "
                                        "planning costs ~1-7 ms each")
    stream_deadline_us: float = Field(default=2000.0, gt=0, description="late-reply threshold")
    stream_max_in_flight: int = Field(
        default=64, ge=1, le=4096,
        description="per stream connection: replies the server holds unread by the client "
                    "before it stops reading that connection (back-pressure to that client only)")
    stream_slow_reader_timeout_s: float = Field(
        default=10.0, gt=0, le=3600,
        description="a stream held at its in-flight limit this long without the client "
                    "reading is closed with code 4408 [s]")
    ws_impl: Literal["websockets-sansio", "websockets", "auto"] = Field(
        default="websockets-sansio",
        description="uvicorn websocket implementation (sans-I/O: lowest stream latency tails)")

    sync_budget_s: float = Field(
        default=10.0, gt=0, le=3600,
        description="server-side time budget of one synchronous workspace/trajectory request "
                    "[s]: past it the work is cancelled and the answer is 503 (submit a job)")
    max_active_jobs: int = Field(default=16, ge=1, description="queued + running jobs (429 past)")
    max_active_jobs_per_caller: int = Field(
        default=4, ge=1, description="queued + running jobs per caller (token) (429 past)")
    job_retention_max_count: int = Field(default=200, ge=0, description="finished jobs kept")
    job_retention_max_age_s: float = Field(default=7 * 86400.0, ge=0,
                                           description="finished jobs older than this go [s]")
    job_retention_max_bytes: int = Field(default=512 << 20, ge=0,
                                         description="stored job results kept at most [B]")
    job_retention_sweep_s: float = Field(default=60.0, gt=0,
                                         description="period of the retention check [s]")
    session_retention_max_count: int = Field(
        default=200, ge=0, description="estimation sessions kept (least recently updated go)")
    session_retention_max_age_s: float = Field(
        default=7 * 86400.0, ge=0, description="estimation sessions idle longer are deleted [s]")
    job_shutdown_grace_s: float = Field(
        default=3.0, ge=0, description="at shutdown, time for cancelled jobs to stop [s]")

    job_workers: int = Field(default=1, ge=1, le=64, description="process-pool workers")
    dask_scheduler: str | None = Field(default=None, description="dask scheduler address")
    dask_task_poses: int = Field(
        default=32_768, ge=1, description="poses per Dask task of a fanned-out workspace job")
    dask_retries: int = Field(default=2, ge=0, le=10,
                              description="resubmissions of a Dask task that raised")
    max_job_poses: int = Field(
        default=100_000_000, ge=1,
        description="poses (positions × orientations) of one orientation-workspace job")
    job_nice: int = Field(default=10, ge=0, le=19,
                          description="niceness of pool workers (the stream keeps priority)")

    stream_port: int | None = Field(
        default=None, ge=0, le=65535,
        description="serve the control stream also on this port, from a dedicated child "
                    "process (the stream plane; 0: any free port)")
    stream_cpus: str | None = Field(
        default=None, description="CPU list for the event loop that answers streams, e.g. '0'")
    http_cpus: str | None = Field(
        default=None, description="CPU list for the HTTP event loop when the stream plane is on")
    job_cpus: str | None = Field(
        default=None, description="CPU list for job workers (default: the others, when "
                                  "stream_cpus is set)")
    cpu_dma_latency_us: int | None = Field(
        default=None, ge=0, le=100_000,
        description="hold /dev/cpu_dma_latency at this value [µs] (0: CPUs never sleep deeply)")
    gil_switch_interval_us: float | None = Field(
        default=None, gt=0, le=100_000,
        description="sys.setswitchinterval for the server [µs] (Python's default: 5000); a "
                    "shorter one bounds how long a busy server thread delays the stream")
    stream_rt_priority: int | None = Field(
        default=None, ge=1, le=99,
        description="SCHED_FIFO priority of the event-loop thread (needs CAP_SYS_NICE; threads "
                    "and job workers it starts stay ordinary)")
    gc_freeze: bool = Field(default=True, description="freeze start-up objects out of the GC")
    stream_echo: bool = Field(
        default=False, description="benchmarks only: also serve a bare websocket echo at "
                                   "/api/v1/robots/{id}/stream-echo (same open checks and reader "
                                   "loop as the stream; bench/bench_service.py's reference)")

    anonymous: Literal["compute", "read", "none"] = Field(
        default="compute",
        description="what callers without a token may do once a token exists (service/scopes.py):"
                    " 'compute' reads and stateless computations, 'read' reads only, 'none' "
                    "nothing but /health and /ready")
    stream_ticket_ttl_s: float = Field(default=10.0, gt=0, le=300,
                                       description="lifetime of a single-use stream ticket [s]")
    token_rate_per_s: float = Field(default=20.0, gt=0, description="expensive routes: "
                                    "requests per second per caller and route (429 past)")
    token_burst: int = Field(default=40, ge=1, description="expensive routes: burst per caller "
                                                           "and route")
    token_concurrency: int = Field(default=4, ge=1, description="expensive requests in flight "
                                                                "per caller (429 past)")
    audit_max_rows: int = Field(default=100_000, ge=100, description="audit entries kept")
    cors_origins: list[str] = Field(default_factory=list, description="CORS off when empty")
    stream_origins: list[str] = Field(
        default_factory=list,
        description="without a token: browser pages (Origin header) allowed to open the stream; "
                    "empty: only clients that send no Origin (plus cors_origins)")
    log_level: str = "info"
    log_json: bool = True

    @field_validator("stream_cpus", "http_cpus", "job_cpus")
    @classmethod
    def _cpu_list(cls, v: str | None) -> str | None:
        if v is not None and v.strip():
            from service.realtime import parse_cpus

            parse_cpus(v)  # ValueError → a validation error naming the field
            return v.strip()
        return None

    def resolved_job_cpus(self) -> frozenset[int] | None:
        """``job_cpus``, or when only ``stream_cpus`` is set, the other CPUs this process may
        use (None when that leaves none, or nothing is configured)."""
        from service.realtime import parse_cpus

        if self.job_cpus:
            return parse_cpus(self.job_cpus)
        if not self.stream_cpus or not hasattr(os, "sched_getaffinity"):
            return None
        rest = frozenset(os.sched_getaffinity(0)) - parse_cpus(self.stream_cpus)
        return rest or None

    def resolved_token(self) -> str | None:
        """The configured token (``token`` wins over ``token_file``), or None."""
        if self.token is not None and self.token.get_secret_value():
            return self.token.get_secret_value()
        if self.token_file is not None:
            value = self.token_file.read_text(encoding="utf-8").strip()
            return value or None
        return None


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host in {"localhost", "localhost.localdomain"}:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
