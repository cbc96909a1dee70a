"""Helpers every test package shares (import them as ``tests.testlib``).

Waiting in tests is a hang detector, never a timing check: the limits are generous so a loaded
CI machine passes, and only a server that never gets there fails."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")
#: [s] how long a test waits for a job / server state before calling it a hang
HANG_LIMIT_S = 300.0


def wait_until(
    probe: Callable[[], T], what: str, *, timeout: float = HANG_LIMIT_S, poll: float = 0.05
) -> T:
    """Call ``probe`` every ``poll`` [s] until it returns something truthy; return that. Fails
    the test (AssertionError naming ``what``) after ``timeout`` [s]."""
    # a hang detector, not a speed check: the limit is generous and only ends a wait that
    # would otherwise never end; how fast the condition comes true is measured in bench/
    give_up = time.monotonic() + timeout
    while not (value := probe()):
        if time.monotonic() > give_up:
            raise AssertionError(f"{what}: not within {timeout:g} s (hang)")
        time.sleep(poll)
    return value


def call_with_watchdog(fn: Callable[[], T], limit: float) -> T:
    """fn() in a thread; the test fails if it does not return within ``limit`` [s] (a hang
    detector); an exception of fn is re-raised here."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = fn()
        except BaseException as err:  # noqa: BLE001 - re-raised in the test thread
            box["error"] = err

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(limit)
    assert not th.is_alive(), f"no answer within {limit} s: hang"
    if "error" in box:
        raise box["error"]
    return box["value"]  # type: ignore[no-any-return]


def stream_refused(
    tc: Any, url: str, pose: list[float], headers: dict[str, str] | None = None
) -> bool:
    """True when the server closes the stream at ``url`` instead of answering a message."""
    from starlette.websockets import WebSocketDisconnect

    try:
        with tc.websocket_connect(url, headers=headers or {}) as ws:
            ws.send_json({"seq": 1, "pose": pose})
            ws.receive_json()
    except WebSocketDisconnect:
        return True
    return False
