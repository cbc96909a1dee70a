"""Prometheus metrics on a per-app ``CollectorRegistry`` (no global registry)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram
from starlette.types import ASGIApp, Message, Receive, Scope, Send

LATENCY_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10)
CYCLE_BUCKETS = (2e-5, 5e-5, 1e-4, 2e-4, 3e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2)


@dataclass
class Metrics:
    registry: CollectorRegistry
    http_latency: Histogram
    stream_cycle: Histogram
    stream_messages: Counter
    stream_errors: Counter
    stream_deadline_misses: Counter
    streams_open: Gauge
    jobs: Counter
    jobs_running: Gauge

    @classmethod
    def create(cls) -> Metrics:
        reg = CollectorRegistry(auto_describe=True)
        return cls(
            registry=reg,
            http_latency=Histogram(
                "cdpr_http_request_duration_seconds", "HTTP request latency per endpoint",
                ["method", "route", "status"], registry=reg, buckets=LATENCY_BUCKETS),
            stream_cycle=Histogram(
                "cdpr_stream_cycle_seconds", "server compute time per stream message",
                ["robot", "encoding"], registry=reg, buckets=CYCLE_BUCKETS),
            stream_messages=Counter(
                "cdpr_stream_messages", "stream messages answered", ["robot", "encoding"],
                registry=reg),
            stream_errors=Counter(
                "cdpr_stream_errors", "stream messages answered with an error", ["robot", "code"],
                registry=reg),
            stream_deadline_misses=Counter(
                "cdpr_stream_deadline_misses",
                "stream messages whose server time exceeded the deadline (2 ms)", ["robot"],
                registry=reg),
            streams_open=Gauge("cdpr_streams_open", "open websocket streams", registry=reg),
            jobs=Counter("cdpr_jobs", "jobs by kind and final state", ["kind", "state"],
                         registry=reg),
            jobs_running=Gauge("cdpr_jobs_running", "jobs queued or running", registry=reg),
        )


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
                template = "/api/v1" + template
            self.metrics.http_latency.labels(scope["method"], template, str(status)).observe(
                time.perf_counter() - start)


class BodyLimitMiddleware:
    """Reject request bodies above ``limit`` bytes with 413 (Content-Length or streamed)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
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

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _BodyTooLarge
            return message

        try:
            await self.app(scope, limited_receive, send)
        except _BodyTooLarge:
            await _reject(send, self.limit)


class _BodyTooLarge(Exception):
    pass


async def _reject(send: Send, limit: int) -> None:
    import json

    body = json.dumps({"error": {"code": "limit_exceeded", "field": "<body>",
                                 "message": f"request body exceeds {limit} bytes"},
                       "errors": []}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
