"""Fixtures: a real app (lifespan runs) on a temporary SQLite file."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings

TOKEN = "test-token-0123456789"
ROWC_POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


def make_settings(tmp: Path, **kw: object) -> Settings:
    base: dict[str, object] = {
        "db_path": tmp / "cdpr.sqlite3",
        "token": TOKEN,
        "log_json": False,
        "log_level": "warning",
        # a synchronous map's first call compiles kernels: on a loaded host that can pass the
        # 10 s default, so the tests give the work time (the budget's own tests set theirs)
        "sync_budget_s": 600.0,
    }
    base.update(kw)
    return Settings(**base)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    app = create_app(make_settings(tmp_path_factory.mktemp("svc")))
    with TestClient(app) as c:
        yield c


@pytest.fixture
def rowc_definition(client: TestClient) -> dict[str, object]:
    d: dict[str, object] = client.get("/api/v1/robots/rowc").json()["definition"]
    return d


@pytest.fixture
def auth() -> dict[str, str]:
    return {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="session", autouse=True)
def no_token_in_server_logs() -> Iterator[None]:
    """After the whole service run: no real server's captured log (cdpr_devtools/live_server.py
    LiveServer: stdout + stderr) holds the token it was started with."""
    from cdpr_devtools import LiveServer

    started: list[tuple[Path, str]] = []
    original = LiveServer.start

    def start(self: LiveServer) -> LiveServer:
        if self.token:
            started.append((self.log_path, self.token))
        return original(self)

    LiveServer.start = start  # type: ignore[method-assign]
    yield
    LiveServer.start = original  # type: ignore[method-assign]
    leaks = [
        str(path)
        for path, token in started
        if path.exists() and token in path.read_text(errors="replace")
    ]
    assert not leaks, f"a configured token is in these server logs: {leaks}"
