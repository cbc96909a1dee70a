"""Application state, created in the lifespan and handed out by typed dependencies."""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from service.contexts import ContextPool
from service.db import Database
from service.jobs.scheduler import JobRunner
from service.metrics import Metrics
from service.model_state import ModelState
from service.realtime import HostTuning
from service.registry import Registry
from service.settings import Settings

if TYPE_CHECKING:  # type only: the plane module imports this one
    from service.stream.plane import StreamPlane


@dataclass
class AppState:
    settings: Settings
    db: Database
    registry: Registry
    jobs: JobRunner
    metrics: Metrics
    token: str | None
    tuning: HostTuning = field(default_factory=HostTuning)
    started: float = field(default_factory=time.time)
    ready: bool = False
    contexts: ContextPool = field(default_factory=ContextPool)
    sessions: dict[str, Any] = field(default_factory=dict)  # live estimators by session id
    stream_plane: StreamPlane | None = None  # the child serving CDPR_STREAM_PORT, if set
    opcua: Any = None  # service.opcua.OpcUaPlane when CDPR_OPCUA_PORT is set
    sessions_lock: threading.Lock = field(default_factory=threading.Lock)
    security: Any = None  # security.auth.Security (tokens, tickets, audit, limits), on first use
    #: payload versions and the active model of every robot (service/model_state.py)
    models: ModelState = field(init=False)
    #: the re-reads of active models in flight, by robot (service/deps.py ``active_record``)
    rereads: dict[str, asyncio.Task[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.models = ModelState(self.db, self.registry)
