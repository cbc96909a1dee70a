"""Dedicated stream plane: a child process that serves only the control stream
(``CDPR_STREAM_PORT``), on its own CPUs, with its own interpreter and GIL.

Why a process: on the HTTP event loop a stream message that arrives while a request is parsed,
routed or serialised waits for it (≈ 1–2 ms around a job submission); a second loop in a thread
of the same process still shares the GIL, and a GIL holder preempted by a job worker stalls the
stream for a whole scheduler slice (measured: 4–7 ms). The child has nothing else to do: it
opens the same SQLite database (robots are read at stream open, so new versions are seen), pins
itself to ``CDPR_STREAM_CPUS``, takes ``CDPR_STREAM_RT_PRIORITY`` and warms the kernels before
it reports ready. It exits with its parent. Its event loop runs on
:class:`service.realtime.StreamSelector` when ``CDPR_STREAM_PREWARM_US`` or
``CDPR_STREAM_BUSY_POLL_US`` is set (microsecond timers; the spin-then-sleep wait).

The child serves ``/api/v1/robots/{id}/stream``, ``/api/v1/ready`` and its own ``/metrics``
(stream cycle histograms, deadline misses): scrape both ports. The main app's ``/ready``
advertises the child's port as ``detail.stream_port`` (``cdpr_client`` then connects there) and
reports not-ready while the child is down; a supervisor thread restarts a dead child on the same
port (open streams of a crashed child are lost: the client sees the socket close and
reconnects). The endpoint stays on the HTTP port as well.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing as mp
import os
import socket
import threading
import time
import urllib.request
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import uvicorn
from fastapi import APIRouter, FastAPI

from api_schemas.paths import API_PREFIX
from service.db import Database
from service.jobs.scheduler import JobRunner
from service.jobs.worker import start_parent_watchdog
from service.logs import configure_logging, uvicorn_log_config
from service.metrics import Metrics
from service.realtime import (
    apply_host_tuning,
    freeze_gc,
    stream_loop_factory,
    tune_stream_thread,
)
from service.registry import Registry
from service.routes import health
from service.settings import Settings
from service.state import AppState
from service.stream.endpoint import register_stream
from service.warmup import warmup

log = logging.getLogger("cdpr.stream_plane")


def stream_app(settings: Settings) -> FastAPI:
    """FastAPI app of the plane: the stream endpoint, /ready and /metrics on its own state."""
    metrics = Metrics.create()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        tuning = apply_host_tuning(settings.cpu_dma_latency_us, settings.gil_switch_interval_us)
        tune_stream_thread(tuning, settings.stream_cpus, settings.stream_rt_priority)
        tuning.prewarm_us = settings.stream_prewarm_us
        tuning.busy_poll_us = settings.stream_busy_poll_us
        db = Database(settings.db_path)
        # never started: the plane runs no jobs, the state type just carries one
        jobs = JobRunner(db, metrics, 1, None, settings.job_nice)
        state = AppState(
            settings=settings,
            db=db,
            registry=Registry(db),
            jobs=jobs,
            metrics=metrics,
            token=settings.resolved_token(),
            tuning=tuning,
        )
        app.state.cdpr = state
        await asyncio.to_thread(warmup, state)
        if settings.gc_freeze:
            tuning.gc_frozen = freeze_gc()
        log.info("stream plane tuning", extra=tuning.as_dict())
        state.ready = True
        try:
            yield
        finally:
            state.ready = False
            db.close()
            tuning.release()

    app = FastAPI(openapi_url=None, docs_url=None, redoc_url=None, lifespan=lifespan)
    router = APIRouter(prefix=API_PREFIX)
    register_stream(router, echo=settings.stream_echo)
    router.include_router(health.router)
    app.include_router(router)
    app.add_api_route("/metrics", health.metrics, include_in_schema=False)
    return app


def _plane_main(settings_data: dict[str, Any], sock: socket.socket, parent_pid: int) -> None:
    """Child process entry: serve the plane's app on the socket the parent bound."""
    settings = Settings.model_validate(settings_data)
    configure_logging(settings.log_level, settings.log_json)
    start_parent_watchdog(parent_pid)
    config = uvicorn.Config(
        stream_app(settings),
        ws=settings.ws_impl,
        access_log=False,
        log_level=settings.log_level,
        ws_max_size=1 << 20,
        log_config=uvicorn_log_config(settings.log_json, settings.log_level),
        timeout_graceful_shutdown=2,
    )
    server = uvicorn.Server(config)
    if settings.stream_prewarm_us is None and settings.stream_busy_poll_us is None:
        server.run(sockets=[sock])
        return
    factory = stream_loop_factory(settings.stream_busy_poll_us, settings.stream_busy_poll_share)
    with asyncio.Runner(loop_factory=factory) as runner:
        runner.run(server.serve(sockets=[sock]))


def _probe_host(host: str) -> str:
    """Where the parent reaches the child's listener: loopback for wildcard/loopback binds."""
    if host in ("0.0.0.0", "localhost") or host.startswith("127."):  # noqa: S104
        return "127.0.0.1"
    if host in ("::", "::1"):
        return "[::1]"
    return f"[{host}]" if ":" in host else host


class StreamPlane:
    """``plane = StreamPlane(settings); port = plane.start(); ...; plane.stop()``.

    The parent binds the listening socket (so port 0 means any free port and the port is known
    at once) and hands it to the spawned child.
    """

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.port: int | None = None
        self.restarts = 0  # restart attempts after the child died
        self._up = False  # spawned and answering /ready
        self._proc: mp.process.BaseProcess | None = None
        self._stopping = threading.Event()
        self._supervisor: threading.Thread | None = None

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def start(self, timeout: float = 180.0) -> int:
        """Bind, spawn the child and wait until it answers ``/ready``; returns the port. A
        supervisor thread then restarts the child (same port) if it ever dies.

        Raises:
            RuntimeError: the child exited or did not become ready within ``timeout`` [s].
        """
        port = self._spawn(self.settings.stream_port or 0, timeout)  # 0: any free port
        self._supervisor = threading.Thread(
            target=self._supervise, daemon=True, name="stream-plane-supervisor"
        )
        self._supervisor.start()
        return port

    def _supervise(self, period: float = 0.5, backoff_max: float = 30.0) -> None:
        backoff = period
        while not self._stopping.wait(backoff):
            if self._proc is not None and self._proc.is_alive():
                backoff = period
                continue
            code = None if self._proc is None else self._proc.exitcode
            log.error("stream plane down; restarting", extra={"exitcode": code, "port": self.port})
            self._up = False
            self.restarts += 1
            try:
                self._spawn(self.port or 0, 180.0)
                backoff = period
            except (OSError, RuntimeError) as exc:  # port taken, child crashed at start, ...
                log.error("stream plane restart failed", extra={"error": str(exc)})
                backoff = min(backoff_max, 2 * backoff)

    def _spawn(self, port: int, timeout: float) -> int:
        family = socket.AF_INET6 if ":" in self.settings.host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((self.settings.host, port))
        sock.listen(64)
        self.port = int(sock.getsockname()[1])
        data = self.settings.model_dump(mode="json")
        data["token"] = self.settings.resolved_token()  # SecretStr dumps as '**********'
        ctx = mp.get_context("spawn")
        self._proc = ctx.Process(
            target=_plane_main,
            name="cdpr-stream-plane",
            daemon=True,
            args=(data, sock, os.getpid()),
        )
        self._proc.start()  # the socket is duplicated into the child while it is spawned
        sock.close()
        url = f"http://{_probe_host(self.settings.host)}:{self.port}/api/v1/ready"
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self._stopping.is_set():
            if not self._proc.is_alive():
                raise RuntimeError(f"stream plane exited with code {self._proc.exitcode}")
            try:
                with urllib.request.urlopen(url, timeout=1) as r:  # noqa: S310 (our own URL)
                    if r.status == 200:
                        self._up = True
                        log.info(
                            "stream plane ready", extra={"port": self.port, "pid": self._proc.pid}
                        )
                        return self.port
            except OSError:
                pass
            time.sleep(0.05)
        self._kill()
        raise RuntimeError("stream plane did not become ready")

    def alive(self) -> bool:
        """Spawned, has answered ``/ready``, and still running."""
        return self._up and self._proc is not None and bool(self._proc.is_alive())

    def stop(self, timeout: float = 10.0) -> None:
        """Stop supervising, SIGTERM the child (uvicorn closes its streams) and wait."""
        self._stopping.set()
        if self._supervisor is not None:
            self._supervisor.join(timeout)
            self._supervisor = None
        self._kill(timeout)

    def _kill(self, timeout: float = 10.0) -> None:
        """SIGTERM, then SIGKILL if the child hangs."""
        proc = self._proc
        if proc is None:
            return
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout)
        self._proc = None


__all__ = ["StreamPlane", "stream_app"]
