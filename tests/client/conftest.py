"""Fixtures: the real app in-process (lifespan runs) and a real uvicorn on 127.0.0.1."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from cdpr_client import Client
from cdpr_devtools import LiveServer
from service.app import create_app
from service.settings import Settings

TOKEN = "client-token-42"


@pytest.fixture(scope="module")
def test_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    app = create_app(
        Settings(
            db_path=tmp_path_factory.mktemp("cl") / "db.sqlite3",
            token=SecretStr(TOKEN),
            log_json=False,
            log_level="warning",
        )
    )
    with TestClient(app) as tc:
        yield tc


@pytest.fixture(scope="module")
def client(test_client: TestClient) -> Iterator[Client]:
    """cdpr_client.Client over the in-process transport of the app."""
    transport: httpx.BaseTransport = test_client._transport
    with Client("http://testserver", token=TOKEN, transport=transport) as c:
        yield c


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with LiveServer(tmp_path_factory.mktemp("live") / "db.sqlite3", token=TOKEN) as srv:
        yield srv
