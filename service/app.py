"""FastAPI application factory: ``create_app(settings=None)``.

All state (database, registry, job runner, metrics registry) is created in the lifespan and
handed out by typed dependencies (service/deps.py); nothing lives in module globals.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI
from fastapi.middleware.cors import CORSMiddleware

import service
from api_schemas.paths import API_PREFIX
from service.db import Database
from service.errors import UnexpectedErrorMiddleware, install_error_handlers
from service.jobs.scheduler import JobRunner
from service.logs import configure_logging
from service.metrics import BodyLimitMiddleware, Metrics, MetricsMiddleware
from service.openapi_errors import document_errors
from service.realtime import (
    apply_host_tuning,
    freeze_gc,
    pin_configured,
    tune_stream_thread,
)
from service.registry import Registry
from service.routes import admin, docs, domain_routers, health, jobs, kinematics, robots, tension
from service.routes.console import router as console_router
from service.routes.doc_pages import router as doc_pages_router
from service.routes.estimation import expire_sessions
from service.routes.health import root_router as root_metrics_router
from service.security.auth import install_security
from service.settings import Settings, load_settings
from service.state import AppState
from service.stream.endpoint import register_stream
from service.stream.plane import StreamPlane
from service.warmup import warmup

log = logging.getLogger("cdpr.app")


def _routers() -> list[APIRouter]:
    """Every HTTP router of the API (the websocket stream is registered separately)."""

    # FastAPI tries the routes in order (a regex each, ~24 before /distribute otherwise): the
    # busiest ones first (health probes, then the tension routes)
    routers = [
        health.router,
        tension.router,
        robots.router,
        kinematics.router,
        jobs.router,
        admin.router,
        docs.router,
    ]

    routers.extend(r for r in domain_routers() if r is not tension.router)
    return routers


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or load_settings()
    configure_logging(settings.log_level, settings.log_json)
    metrics = Metrics.create()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        token = settings.resolved_token()
        job_cpus = settings.resolved_job_cpus()  # before pinning: "the other CPUs"
        tuning = apply_host_tuning(settings.cpu_dma_latency_us, settings.gil_switch_interval_us)
        tuning.job_cpus = sorted(job_cpus) if job_cpus else None
        if settings.stream_port is None:  # this loop answers the streams
            tune_stream_thread(tuning, settings.stream_cpus, settings.stream_rt_priority)
        else:  # the stream plane (a child process) takes the stream CPUs
            tuning.http_cpus = pin_configured(settings.http_cpus, "http")
        db = Database(settings.db_path)
        jobs = JobRunner.from_settings(db, metrics, settings, job_cpus)
        state = AppState(
            settings=settings,
            db=db,
            registry=Registry(db),
            jobs=jobs,
            metrics=metrics,
            token=token,
            tuning=tuning,
        )
        app.state.cdpr = state
        jobs.sweepers.append(lambda: expire_sessions(state))
        jobs.start()
        expire_sessions(state)
        await asyncio.to_thread(warmup, state)
        plane: StreamPlane | None = None
        if settings.stream_port is not None:
            plane = StreamPlane(settings)
            tuning.stream_port = await asyncio.to_thread(plane.start)
            state.stream_plane = plane
        if settings.opcua_port is not None:  # its own thread and loop (service/opcua)
            from service.opcua import OpcUaPlane  # noqa: PLC0415 - loads asyncua, cryptography, ruckig on first use

            state.opcua = OpcUaPlane(state)
            await asyncio.to_thread(state.opcua.start)
        if settings.gc_freeze:
            tuning.gc_frozen = freeze_gc()
        log.info("host tuning", extra=tuning.as_dict())
        state.ready = True
        log.info(
            "service started",
            extra={
                "db": str(settings.db_path),
                "schema_version": db.schema_version,
                "auth": "bearer token" if token else "none: loopback only",
                "jobs": settings.dask_scheduler or f"process pool ({settings.job_workers})",
            },
        )
        if token is None:
            log.warning(
                "no token configured (CDPR_TOKEN / CDPR_TOKEN_FILE): the server serves "
                "loopback only and refuses to bind elsewhere"
            )
        try:
            yield
        finally:
            state.ready = False
            if state.opcua is not None:
                await asyncio.to_thread(state.opcua.stop)
            if plane is not None:
                await asyncio.to_thread(plane.stop)
            jobs.shutdown()
            db.close()
            tuning.release()
            log.info("service stopped")

    app = FastAPI(
        title="CDPR service",
        version=service.__version__,
        lifespan=lifespan,
        docs_url=None,
        openapi_url="/openapi.json",
        redoc_url=None,  # service/routes/doc_pages
        description="Tension distribution, workspace, trajectories and estimation for "
        "cable-driven parallel robots. REST under /api/v1; websocket control stream "
        "at /api/v1/robots/{id}/stream (see docs/service.md).",
    )
    # each router straight under the app (one level of nesting fewer for every request to
    # match through)
    for router in _routers():
        app.include_router(router, prefix=API_PREFIX)

    api = APIRouter(prefix=API_PREFIX)
    register_stream(api, echo=settings.stream_echo)
    app.include_router(api)

    app.include_router(console_router)
    app.include_router(doc_pages_router)
    app.include_router(root_metrics_router)
    install_error_handlers(app)
    # innermost: scopes, per-token limits and the audit trail (metrics count its 401/403/429)
    install_security(app, settings.anonymous)
    document_errors(app, settings.anonymous)  # after the security marks (401/403 bodies)
    app.add_middleware(MetricsMiddleware, metrics=metrics)
    app.add_middleware(BodyLimitMiddleware, limit=settings.max_request_bytes)
    # outside the metrics and body-limit layers (they see the exception and record a 500),
    # inside CORS (the 500 carries the CORS headers): see service/errors.py
    app.add_middleware(UnexpectedErrorMiddleware)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["*"],
            allow_headers=["*"],
        )
    return app
