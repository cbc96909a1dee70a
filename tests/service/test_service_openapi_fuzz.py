"""Schemathesis against the app's own OpenAPI spec: no 5xx on generated inputs, and answers
conform to the declared response schemas. Bounded: a few examples per operation.

(The schemathesis pytest plugin does not load under pytest 9 here, so each operation's
hypothesis strategy is driven directly.)"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from pydantic import SecretStr
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

from service.app import create_app
from service.settings import Settings

TOKEN = "fuzz-token"
SPEC = create_app(Settings(db_path=Path("/nonexistent/never-opened.sqlite3"))).openapi()
SCHEMA = schemathesis.openapi.from_dict(SPEC)
OPERATIONS = {r.ok().label: r.ok() for r in SCHEMA.get_all_operations()}  # type: ignore[union-attr]
SKIP = {"GET /api/v1/metrics"}  # text exposition format, no JSON schema


@pytest.fixture(scope="module")
def fuzz_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    db: Path = tmp_path_factory.mktemp("fuzz") / "db.sqlite3"
    app = create_app(Settings(db_path=db, token=SecretStr(TOKEN), log_json=False,
                              log_level="critical",
                              max_sync_grid_points=300, max_grid_points=2000,
                              max_batch_poses=200))
    with TestClient(app, raise_server_exceptions=False) as tc:
        yield tc


@pytest.mark.parametrize("label", sorted(set(OPERATIONS) - SKIP))
def test_no_server_errors(label: str, fuzz_client: TestClient) -> None:
    operation = OPERATIONS[label]

    @given(case=operation.as_strategy())
    @settings(max_examples=12, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    def run(case: schemathesis.Case) -> None:
        if case.path_parameters and "robot_id" in case.path_parameters:
            # a random id is only ever a 404: aim the bodies at the real presets
            raw = str(case.path_parameters["robot_id"])
            case.path_parameters["robot_id"] = ("rowc", "romp", raw)[len(raw) % 3]
        kwargs = case.as_transport_kwargs(base_url="http://testserver")
        headers = dict(kwargs.get("headers") or {})
        headers["Authorization"] = f"Bearer {TOKEN}"
        allowed = ("method", "url", "params", "json", "content", "data")
        response = fuzz_client.request(headers=headers,
                                       **{k: v for k, v in kwargs.items() if k in allowed})
        case.validate_response(response,
                               checks=[not_a_server_error, response_schema_conformance])

    run()
