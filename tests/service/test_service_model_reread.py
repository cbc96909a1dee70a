"""A stale active model is re-read once however many requests find it stale at once.

service/deps.py ``active_record``: the requests that find the model older than ``poll_s`` while
a re-read is in flight wait for that re-read (one thread-pool hop, one query); a re-read that
fails fails every waiter alike; a waiter that is cancelled leaves it running for the others.
"""

from __future__ import annotations

import asyncio
import threading
import time
from types import SimpleNamespace
from typing import Any, cast

import pytest
from fastapi import Response

from service.deps import MODEL_HEADER, active_record
from service.registry import RobotNotFound
from service.state import AppState


class SlowModels:
    """``ModelState``'s two methods the route uses: never fresh, each re-read takes 50 ms."""

    def __init__(self, fail: bool = False) -> None:
        self.reads = 0
        self.fail = fail
        self._lock = threading.Lock()
        self.record = object()

    def cached(self, robot_id: str) -> None:
        return None

    def active(self, robot_id: str) -> Any:
        with self._lock:
            self.reads += 1
        time.sleep(0.05)
        if self.fail:
            raise RobotNotFound(f"unknown robot '{robot_id}'", "robot_id")
        return SimpleNamespace(tag=f"{robot_id}@1", payload=None, record=self.record)


def _state(models: SlowModels) -> AppState:
    return cast(AppState, SimpleNamespace(models=models, rereads={}))


def test_concurrent_requests_share_one_reread() -> None:
    models = SlowModels()
    state = _state(models)

    async def burst() -> list[Response]:
        responses = [Response() for _ in range(8)]
        records = await asyncio.gather(*(active_record(state, "rowc", r) for r in responses))
        assert all(rec is models.record for rec in records)
        return responses

    responses = asyncio.run(burst())
    assert models.reads == 1
    assert all(r.headers[MODEL_HEADER] == "rowc@1" for r in responses)
    assert state.rereads == {}  # nothing left in flight
    asyncio.run(burst())  # the next stale request re-reads again
    assert models.reads == 2


def test_a_failed_reread_fails_every_waiter() -> None:
    models = SlowModels(fail=True)
    state = _state(models)

    async def burst() -> list[BaseException | Any]:
        return await asyncio.gather(
            *(active_record(state, "nope", Response()) for _ in range(4)), return_exceptions=True
        )

    results = asyncio.run(burst())
    assert models.reads == 1
    assert all(isinstance(r, RobotNotFound) for r in results)
    assert state.rereads == {}


def test_a_cancelled_waiter_leaves_the_reread_to_the_others() -> None:
    models = SlowModels()
    state = _state(models)

    async def run() -> None:
        first = asyncio.create_task(active_record(state, "rowc", Response()))
        second = asyncio.create_task(active_record(state, "rowc", Response()))
        await asyncio.sleep(0.01)
        first.cancel()
        assert await second is models.record
        with pytest.raises(asyncio.CancelledError):
            await first

    asyncio.run(run())
    assert models.reads == 1
