"""Prometheus metrics on a per-app ``CollectorRegistry`` (no global registry).

Besides request latency and the stream: the process (``process_*``: resident memory, CPU
seconds, open fds; prometheus_client's process collector), queued and running jobs, job
durations and stored result sizes, the database size on disk (file + WAL), and
``cdpr_build_info{version, git_sha} 1`` (service/build.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    Info,
    ProcessCollector,
)
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from api_schemas.common import ErrorDetail, ErrorResponse
from api_schemas.errors import ErrorCode
from api_schemas.paths import API_PREFIX
from service.build import git_sha, version
from service.stream.metrics import StreamCycleCollector

LATENCY_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10)
CYCLE_BUCKETS = (2e-5, 5e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)
JOB_BUCKETS = (0.1, 0.5, 1, 2.5, 5, 10, 30, 60, 120, 300, 600, 1800, 3600)
BYTES_BUCKETS = (1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9)


@dataclass
class Metrics:
    registry: CollectorRegistry
    http_latency: Histogram
    #: cdpr_stream_cycle_seconds, _messages, _deadline_misses (service/stream/metrics.py)
    stream_cycles: StreamCycleCollector
    stream_errors: Counter
    streams_open: Gauge
    jobs: Counter
    jobs_queued: Gauge
    jobs_running: Gauge
    job_duration: Histogram
    job_result_bytes: Histogram
    db_bytes: Gauge

    @classmethod
    def create(cls) -> Metrics:

        reg = CollectorRegistry(auto_describe=True)
        ProcessCollector(registry=reg)  # process_resident_memory_bytes, _cpu_seconds, _open_fds
        Info("cdpr_build", "the server's version and source commit", registry=reg).info(
            {"version": version(), "git_sha": git_sha()}
        )
        return cls(
            registry=reg,
            http_latency=Histogram(
                "cdpr_http_request_duration_seconds",
                "HTTP request latency per endpoint",
                ["method", "route", "status"],
                registry=reg,
                buckets=LATENCY_BUCKETS,
            ),
            stream_cycles=_registered(reg, StreamCycleCollector(CYCLE_BUCKETS)),
            stream_errors=Counter(
                "cdpr_stream_errors",
                "stream messages answered with an error",
                ["robot", "code"],
                registry=reg,
            ),
            streams_open=Gauge("cdpr_streams_open", "open websocket streams", registry=reg),
            jobs=Counter(
                "cdpr_jobs", "jobs by kind and final state", ["kind", "state"], registry=reg
            ),
            jobs_queued=Gauge("cdpr_jobs_queued", "jobs waiting for a worker", registry=reg),
            jobs_running=Gauge("cdpr_jobs_running", "jobs running on a worker", registry=reg),
            job_duration=Histogram(
                "cdpr_job_duration_seconds",
                "run time of finished jobs (from start)",
                ["kind", "state"],
                registry=reg,
                buckets=JOB_BUCKETS,
            ),
            job_result_bytes=Histogram(
                "cdpr_job_result_bytes",
                "stored (compressed) size of job results",
                ["kind"],
                registry=reg,
                buckets=BYTES_BUCKETS,
            ),
            db_bytes=Gauge("cdpr_db_bytes", "database size on disk (file + WAL)", registry=reg),
        )


def _registered(
    registry: CollectorRegistry, collector: StreamCycleCollector
) -> StreamCycleCollector:
    registry.register(collector)
    return collector


class MetricsMiddleware:
    """Pure-ASGI timing middleware: latency per (method, route template, status)."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500

        async def send_wrapper(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route = scope.get("route")
            template = getattr(route, "path", None) or "<unmatched>"
            # routes of included routers report their own path: restore the API prefix
            if template.startswith("/") and not scope["path"].startswith(template.split("{")[0]):
                template = API_PREFIX + template
            self.metrics.http_latency.labels(scope["method"], template, str(status)).observe(
                time.perf_counter() - start
            )


#: the methods whose request body the service reads (and limits)
BODY_METHODS = frozenset({"POST", "PUT", "PATCH"})


class BodyLimitMiddleware:
    """Reject request bodies above ``limit`` bytes with 413 (Content-Length or streamed).

    A chunked body is counted as it arrives: past the limit the 413 is sent at once, the app
    then sees a disconnect and whatever it answers is dropped (raising instead would surface as
    FastAPI's 400 "error parsing the body"). Only methods that carry a body (POST, PUT, PATCH)
    are checked: no GET or DELETE route reads one, so theirs is never buffered and never
    refused (the OpenAPI documents 413 on exactly the methods checked here)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    too_big = int(value) > self.limit
                except ValueError:
                    too_big = True
                if too_big:
                    await _reject(send, self.limit)
                    return
        seen = 0
        rejected = False
        started = False

        async def limited_receive() -> Message:
            nonlocal seen, rejected
            if rejected:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    rejected = True
                    if not started:
                        await _reject(send, self.limit)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if rejected:
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except Exception:
            if not rejected:  # the app's reaction to the cut-off body is not an error
                raise


async def _reject(send: Send, limit: int) -> None:
    detail = ErrorDetail(
        code=ErrorCode.LIMIT_EXCEEDED, field="<body>", message=f"request body exceeds {limit} bytes"
    )
    body = ErrorResponse(error=detail, errors=[detail]).model_dump_json(exclude_none=True).encode()
    await send(
        {
            "type": "http.response.start",
            "status": ErrorCode.LIMIT_EXCEEDED.status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
