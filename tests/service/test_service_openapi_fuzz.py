"""Schemathesis over the whole OpenAPI spec of the app: every operation, with the token, on the
presets and on user robots registered first (a 3-DoF point mass and a 12-cable robot): no 5xx,
and every answer conforms to its declared response schema.

Bounded in CI: ``CDPR_FUZZ_EXAMPLES`` examples per operation (default 6, a quarter of that for
the operations that solve an optimisation per example; the whole module runs in about a minute
on a loaded 2-core machine). The long run is one command away::

    CDPR_FUZZ_EXAMPLES=2000 .venv/bin/python -m pytest tests/service/test_service_openapi_fuzz.py -q

(``CDPR_FUZZ_SEED`` changes the derandomised example sequence.) The schemathesis pytest plugin
does not load under pytest 9 here, so each operation's hypothesis strategy is driven directly.
Ids (sessions, jobs) come from the fixture's own calls half of the time; the stateful test
chains calls along the links schemathesis infers for the resources that live across calls
(sessions, jobs, robots)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, seed, settings
from hypothesis.errors import FlakyStrategyDefinition
from pydantic import SecretStr
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance

from service.app import create_app
from service.settings import Settings
from tests.robots_testlib import point_mass_definition as skycam_definition
from tests.testlib import wait_until

TOKEN = "fuzz-token-0123456789abcdef"
EXAMPLES = int(os.environ.get("CDPR_FUZZ_EXAMPLES", "6"))
SEED = int(os.environ.get("CDPR_FUZZ_SEED", "0"))
OPENAPI = create_app(Settings(db_path=Path("/nonexistent/never-opened.sqlite3"))).openapi()
SCHEMA = schemathesis.openapi.from_dict(OPENAPI)
OPERATIONS = {r.ok().label: r.ok() for r in SCHEMA.get_all_operations()}  # type: ignore[union-attr]


def _request_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """A generated case's transport arguments for the test client: a raw body (bytes or text,
    which schemathesis hands over as ``data``) goes as ``content``, as httpx asks."""
    out = {k: v for k, v in kwargs.items() if k in ("method", "url", "params", "json", "content")}
    data = kwargs.get("data")
    if isinstance(data, bytes | str):
        out["content"] = data
    elif data is not None:
        out["data"] = data
    return out


SKIP = {"GET /api/v1/metrics"}  # text exposition format, no JSON schema
# operations that solve an optimisation per example (seconds each on a loaded machine): fewer
HEAVY = ("/calibration/design", "/plot")
STATEFUL_PATHS = r"/estimation/sessions|/api/v1/jobs|/api/v1/robots(/\{robot_id\}(/versions)?)?$"
PRESETS = ("rowc", "romp")
USER_ROBOTS = ("pm3", "c12")  # registered by the fixture
IDS: dict[str, list[str]] = {"session_id": [], "job_id": []}  # created by the fixture


def point_mass_definition() -> dict[str, Any]:
    """A Skycam-like 3-DoF point mass with 5 cables (redundancy 2)."""
    corners = [[0, 0, 3], [4, 0, 3], [4, 3, 3], [0, 3, 3], [2, -0.5, 3.2]]
    return skycam_definition(corners, "pm3")


def twelve_cables(rowc: dict[str, Any]) -> dict[str, Any]:
    """ROWC with 4 more cables (exit points moved 5 cm, anchors mirrored): m = 12."""
    extra = []
    for c in rowc["cables"][:4]:
        a = [x + 0.05 for x in c["exit_point"]]
        b = [-c["anchor_point"][0], c["anchor_point"][1], c["anchor_point"][2]]
        extra.append({**c, "exit_point": a, "anchor_point": b})
    return {**rowc, "name": "c12", "cables": [*rowc["cables"], *extra]}


@pytest.fixture(scope="module")
def fuzz_client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    db: Path = tmp_path_factory.mktemp("fuzz") / "db.sqlite3"
    app = create_app(
        Settings(
            db_path=db,
            token=SecretStr(TOKEN),
            log_json=False,
            log_level="critical",
            max_sync_grid_points=300,
            max_grid_points=2000,
            max_batch_poses=200,
            max_trajectory_samples=5000,
            sync_budget_s=300.0,
            # no 429 from the per-caller bucket: its refill depends on the
            # time, which would make the stateful phase's links (drawn from
            # the answers) differ between hypothesis' runs of one case
            token_rate_per_s=1e6,
            token_burst=1_000_000,
            token_concurrency=1000,
        )
    )
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with TestClient(app, raise_server_exceptions=False) as tc:
        rowc = tc.get("/api/v1/robots/rowc").json()["definition"]
        for definition in (point_mass_definition(), twelve_cables(rowc)):
            r = tc.post("/api/v1/robots", json={"definition": definition}, headers=auth)
            assert r.status_code == 201, r.text
        for rid in ("rowc", "c12"):  # real ids for the session and job operations (no CoM
            # estimation for a point mass: its session is a 422)
            r = tc.post(f"/api/v1/robots/{rid}/estimation/sessions", json={}, headers=auth)
            assert r.status_code == 201, r.text
            IDS["session_id"].append(r.json()["id"])
        r = tc.post(
            "/api/v1/robots/rowc/workspace/jobs",
            headers=auth,
            json={"region": {"kind": "slice", "axis": "z", "shape": [4, 4]}},
        )
        assert r.status_code == 202, r.text
        IDS["job_id"].append(r.json()["id"])
        # a settled job (its state no longer changes with the time the fuzz takes)
        settled = ("succeeded", "failed", "cancelled")
        wait_until(
            lambda: (
                tc.get(f"/api/v1/jobs/{IDS['job_id'][0]}", headers=auth).json()["state"] in settled
            ),
            "the fixture's workspace job to finish",
        )
        yield tc


def _robot_for(raw: str, label: str) -> str:
    """Aim a generated robot id at a real robot (a random id is only ever a 404); the user
    robots are kept out of DELETE so that the later operations still find them."""
    if label.startswith("DELETE"):
        choices: tuple[str, ...] = (*PRESETS, raw)
    else:
        choices = (*PRESETS, *USER_ROBOTS, raw)
    return choices[sum(map(ord, raw)) % len(choices)]


@pytest.mark.parametrize("label", sorted(set(OPERATIONS) - SKIP))
def test_no_server_errors(label: str, fuzz_client: TestClient) -> None:
    operation = OPERATIONS[label]

    examples = max(1, EXAMPLES // 4) if any(h in label for h in HEAVY) else EXAMPLES

    @seed(SEED)
    @given(case=operation.as_strategy())
    @settings(
        max_examples=examples,
        deadline=None,
        derandomize=SEED == 0,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def run(case: schemathesis.Case) -> None:
        if case.path_parameters and "robot_id" in case.path_parameters:
            case.path_parameters["robot_id"] = _robot_for(
                str(case.path_parameters["robot_id"]), label
            )
        for name, real in IDS.items():  # half the generated ids aim at real objects
            if case.path_parameters and name in case.path_parameters and real:
                raw = str(case.path_parameters[name])
                choices = [*real, raw] if len(raw) % 2 else [raw]
                case.path_parameters[name] = choices[len(raw) % len(choices)]
        kwargs = case.as_transport_kwargs(base_url="http://testserver")
        headers = dict(kwargs.get("headers") or {})
        headers["Authorization"] = f"Bearer {TOKEN}"
        response = fuzz_client.request(headers=headers, **_request_kwargs(kwargs))
        case.validate_response(response, checks=[not_a_server_error, response_schema_conformance])

    run()


def test_user_robots_are_served(fuzz_client: TestClient) -> None:
    """The fuzzed user robots answer a plain distribution (the fuzz above is not vacuous)."""
    for rid, m in (("pm3", 5), ("c12", 12)):
        r = fuzz_client.post(f"/api/v1/robots/{rid}/distribute", json={"method": "qp_min_norm"})
        assert r.status_code == 200, r.text
        assert len(r.json()["tensions"]) == m


def test_stateful_workflows_have_no_server_errors(fuzz_client: TestClient) -> None:
    """Schemathesis' stateful phase: sequences of calls chained by the links it infers from the
    spec (a created session → its samples, GET, DELETE; a job → its result; a robot → its
    versions …), with the token; no 5xx and conforming answers at every step."""
    from hypothesis import settings as hsettings
    from schemathesis.core.transport import Response

    # the resources that live across calls (the link graph of the whole spec makes every step
    # draw among hundreds of rules: slow, and the stateless test above covers the rest)
    base = SCHEMA.include(path_regex=STATEFUL_PATHS).as_state_machine()
    calls: list[str] = []

    class Workflow(base):  # type: ignore[misc, valid-type]
        def call(self, case: schemathesis.Case, **kwargs: Any) -> Response:
            label = f"{case.method.upper()} {case.path}"
            calls.append(label)
            if case.path_parameters and "robot_id" in case.path_parameters:
                case.path_parameters["robot_id"] = _robot_for(
                    str(case.path_parameters["robot_id"]), label
                )
            kw = case.as_transport_kwargs(base_url="http://testserver")
            headers = dict(kw.get("headers") or {})
            headers["Authorization"] = f"Bearer {TOKEN}"
            r = fuzz_client.request(headers=headers, **_request_kwargs(kw))
            return Response.from_httpx(r, verify=False)

        def validate_response(
            self,
            response: Response,
            case: schemathesis.Case,
            additional_checks: Any = None,
            **kwargs: Any,
        ) -> None:
            case.validate_response(
                response, checks=[not_a_server_error, response_schema_conformance]
            )

    for attempt in range(3):
        try:
            Workflow.run(
                settings=hsettings(
                    max_examples=max(2, EXAMPLES),
                    stateful_step_count=5,
                    deadline=None,
                    derandomize=SEED == 0,
                    database=None,
                    suppress_health_check=list(HealthCheck),
                )
            )
            break
        except FlakyStrategyDefinition:
            # the links are drawn from the answers, and a job the machine started may finish
            # between two runs of one case: hypothesis then sees a different draw and gives up
            # on the run (no server error was found); a new run decides
            if attempt == 2:
                raise
    assert len(set(calls)) > 1, calls  # chains of different operations ran
