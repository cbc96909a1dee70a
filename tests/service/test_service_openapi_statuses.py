"""Each operation of the OpenAPI documents exactly the statuses it can return.

A table of requests is driven per (operation, status): for every error status an operation
documents, a request that produces it (or the status is reserved, with the reason, in
:data:`service.openapi_errors.RESERVED`); every answer has the status expected, and its body is
an ErrorResponse. A documented status that no request produces fails the test, and so does a
request whose status the operation does not document.

Two apps: the module's ``client`` (default limits) and ``tight`` (a burst of one expensive
request per caller and route, a synchronous time budget of a microsecond) for 429 and 503.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest
from fastapi.testclient import TestClient

import service.security.tickets as tickets_module
from api_schemas.common import ErrorResponse
from service.app import create_app
from service.estimation_store import CalibrationStore
from service.openapi_errors import RESERVED, template_of
from service.security.scopes import Scope, route_rule

from .conftest import ROWC_POSE, TOKEN, make_settings

ADMIN = {"Authorization": f"Bearer {TOKEN}"}
PREFIX = "/api/v1"
MISSING = {
    "robot_id": "no-such-robot",
    "job_id": "no-such-job",
    "session_id": "no-such-session",
    "name": "no-such-token",
    "calibration_id": "no-such-calibration",
    "a": "99",
    "b": "99",
}
P2P = {
    "current": {"pose": ROWC_POSE},
    "target": [1.6, 0.4, 0.6, 0, 0, 0],
    "limits": {"max_velocity": 0.01, "max_acceleration": 0.1, "max_jerk": 1.0},
    "sampling": {"include_samples": False},
}
PATH = {
    "gcode": "G90\nG1 X1.45 Y0.35 Z0.59 F6000\nG1 X1.5 Y0.4 Z0.6 F6000",
    "start": [1.5, 0.35, 0.59],
    "limits": {"max_velocity": 0.5, "max_acceleration": 2.0, "max_jerk": 20.0},
    "sampling": {"include_samples": False},
}
SMALL_MAP = {"region": {"kind": "grid", "shape": [3, 3, 3]}}
MAP = {"region": {"kind": "grid", "shape": [17, 17, 17]}}  # past a microsecond's budget
#: (method, template below the prefix) -> a valid body (default: {})
VALID: dict[tuple[str, str], Any] = {
    ("post", "/robots/{robot_id}/cable-lengths"): {"poses": [ROWC_POSE]},
    ("post", "/robots/{robot_id}/workspace"): SMALL_MAP,
    ("post", "/robots/{robot_id}/workspace/plot"): SMALL_MAP,
    ("post", "/robots/{robot_id}/workspace/orientation"): {**SMALL_MAP, "rings": 1, "azimuths": 2},
    ("post", "/robots/{robot_id}/workspace/jobs"): SMALL_MAP,
    ("post", "/robots/{robot_id}/trajectories/point-to-point"): P2P,
    ("post", "/robots/{robot_id}/trajectories/point-to-point/jobs"): P2P,
    ("post", "/robots/{robot_id}/trajectories/path"): PATH,
    ("post", "/robots/{robot_id}/trajectories/path/jobs"): PATH,
    ("post", "/robots/{robot_id}/emergency-stop"): {
        "state": {"pose": ROWC_POSE, "twist": [0.1, 0, 0, 0, 0, 0]}
    },
    ("post", "/robots/{robot_id}/estimation/payload"): {
        "poses": [ROWC_POSE],
        "tensions": [[50.0] * 8],
    },
    ("post", "/estimation/sessions/{session_id}/samples"): {
        "samples": [{"pose": ROWC_POSE, "tensions": [50.0] * 8}]
    },
    ("post", "/robots/{robot_id}/forward-kinematics"): {"lengths": [1.5] * 8},
    ("post", "/robots/{robot_id}/calibration/expected-accuracy"): {
        "poses": [ROWC_POSE, [1.4, 0.3, 0.6, 0, 0, 0]]
    },
    ("post", "/robots/{robot_id}/payload/rollback"): {"to_version": 1},
    ("put", "/robots/{robot_id}/payload"): {"mass": 1.0},
    ("post", "/robots/{robot_id}/rollback"): {"to_version": 1},
    ("post", "/tension/solve"): {"W": [[1.0, -1.0]], "wrench": [0.0], "t_min": 1.0, "t_max": 10.0},
    ("post", "/tokens"): {"name": "statuses-new", "scopes": ["read"]},
    ("post", "/stream-tickets"): {"robot_id": "rowc"},
}


@dataclass
class Env:
    """Ids and tokens the requests use."""

    values: dict[str, str]  # path parameter -> an existing id
    tokens: dict[str, dict[str, str]]  # scope -> headers of a token with only that scope
    robot: str  # a user robot (mutations)
    definition: dict[str, Any]
    big_job: str  # a cancelled job
    other_job: str  # a job of another caller
    calibration_rowc: str
    calibration_old: str  # ran on an older version of `robot`
    extra: dict[str, Any] = field(default_factory=dict)


def _token(client: TestClient, name: str, scopes: list[str]) -> dict[str, str]:
    r = client.post(f"{PREFIX}/tokens", json={"name": name, "scopes": scopes}, headers=ADMIN)
    assert r.status_code == 201, r.text
    return {"Authorization": f"Bearer {r.json()['token']}"}


@pytest.fixture(scope="module")
def env(client: TestClient) -> Env:
    tokens = {s: _token(client, f"statuses-{s}", [s]) for s in ("read", "operate", "configure")}
    other = _token(client, "statuses-other", ["operate"])
    d = copy.deepcopy(client.get(f"{PREFIX}/robots/rowc").json()["definition"])
    d["name"] = "statuses-robot"
    r = client.post(f"{PREFIX}/robots", json={"definition": d}, headers=ADMIN)
    assert r.status_code == 201, r.text
    robot = r.json()["id"]
    state = client.app.state.cdpr  # type: ignore[attr-defined]
    store = CalibrationStore(state.db)
    exits = [c["exit_point"] for c in d["cables"]]
    result = {"status": "converged", "exit_points": exits, "poorly_determined": []}
    store.add("rowc", 1, "no-job", result)
    store.add(robot, 1, "no-job", result)
    r = client.put(f"{PREFIX}/robots/{robot}", json={"definition": d}, headers=ADMIN)
    assert r.status_code == 200, r.text  # the robot moves on to version 2
    calibration_rowc = store.of_robot("rowc")[-1].id
    calibration_old = store.of_robot(robot)[-1].id
    job = client.post(f"{PREFIX}/robots/rowc/workspace/jobs", json=SMALL_MAP, headers=ADMIN)
    assert job.status_code == 202, job.text
    big = client.post(
        f"{PREFIX}/robots/rowc/workspace/jobs",
        headers=ADMIN,
        json={"region": {"kind": "grid", "shape": [80, 80, 80]}, "include_points": False},
    )
    # cancelled at once (a map of 512,000 poses): its result stays unavailable (409)
    assert client.delete(f"{PREFIX}/jobs/{big.json()['id']}", headers=ADMIN).status_code == 200
    mine = client.post(f"{PREFIX}/robots/rowc/workspace/jobs", json=SMALL_MAP, headers=other)
    session = client.post(f"{PREFIX}/robots/rowc/estimation/sessions", json={}, headers=ADMIN)
    assert session.status_code == 201, session.text
    values = {
        "robot_id": "rowc",
        "job_id": job.json()["id"],
        "session_id": session.json()["id"],
        "name": "statuses-read",
        "calibration_id": calibration_rowc,
        "a": "1",
        "b": "1",
    }
    return Env(
        values,
        tokens,
        robot,
        d,
        big.json()["id"],
        mine.json()["id"],
        calibration_rowc,
        calibration_old,
    )


@dataclass
class Tight:
    """The second app and a token with only the read scope on it."""

    client: TestClient
    read: dict[str, str]


@pytest.fixture(scope="module")
def tight(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Tight]:
    """Burst 1, a rate that never refills within the test, a budget of a microsecond, and
    CDPR_ANONYMOUS=read (the stateless computations need the operate scope)."""
    app = create_app(
        make_settings(
            tmp_path_factory.mktemp("tight"),
            token_burst=1,
            token_rate_per_s=1e-6,
            sync_budget_s=1e-6,
            token_concurrency=100,
            anonymous="read",
        )
    )
    with TestClient(app, raise_server_exceptions=False) as c:
        yield Tight(c, _token(c, "tight-read", ["read"]))


@dataclass(frozen=True)
class Case:
    """One request and the status it must answer."""

    method: str
    template: str  # below the prefix
    status: str
    url: str
    kwargs: dict[str, Any]
    app: str = "client"  # or "tight"
    before: tuple[tuple[str, dict[str, Any]], ...] = ()  # requests sent first (same app)


def _url(template: str, values: dict[str, str], **override: str) -> str:
    return PREFIX + re.sub(
        r"\{([^}]+)\}", lambda m: override.get(m.group(1), values[m.group(1)]), template
    )


def _body(method: str, template: str, env: Env | None = None) -> Any:
    if (method, template) == ("put", "/robots/{robot_id}") and env is not None:
        return {"definition": env.definition}
    return copy.deepcopy(VALID.get((method, template), {}))


def _with_body(
    method: str, template: str, headers: dict[str, str], env: Env | None = None
) -> dict[str, Any]:
    kw: dict[str, Any] = {"headers": dict(headers)}
    if method in ("post", "put", "patch"):
        kw["json"] = _body(method, template, env)
    return kw


def _invalid_param(p: dict[str, Any]) -> str | None:
    """A value the parameter's schema refuses (None: it refuses none)."""
    s = p.get("schema", {})
    s = next((b for b in s.get("anyOf", [s]) if b.get("type") != "null"), s)
    if "maxLength" in s:
        return "x" * (int(s["maxLength"]) + 1)
    if s.get("type") == "integer":
        return str(int(s["minimum"]) - 1) if "minimum" in s else "not-a-number"
    if "enum" in s or "pattern" in s:
        return "?not-allowed?"
    return None


def _generic(op: dict[str, Any], method: str, template: str, status: str, env: Env) -> list[Case]:
    """The requests that produce ``status`` on any operation of this kind."""
    v = env.values
    rule = route_rule(method, template)
    if status == "401":
        return [
            Case(
                method,
                template,
                status,
                _url(template, v),
                _with_body(method, template, {"Authorization": "Bearer not-a-token"}),
            )
        ]
    if status == "403" and rule.scope is not None and rule.scope is not Scope.READ:
        lacking = {Scope.OPERATE: "read", Scope.CONFIGURE: "operate", Scope.ADMIN: "configure"}[
            rule.scope
        ]
        return [
            Case(
                method,
                template,
                status,
                _url(template, v),
                _with_body(method, template, env.tokens[lacking]),
            )
        ]
    if status == "404":
        names = [
            p["name"]
            for p in op.get("parameters", [])
            if p.get("in") == "path" and p["name"] in MISSING
        ]
        return [
            Case(
                method,
                template,
                status,
                _url(template, v, **{n: MISSING[n]}),
                _with_body(method, template, ADMIN, env),
            )
            for n in names
        ]
    if status == "413":
        return [
            Case(
                method,
                template,
                status,
                _url(template, v),
                {
                    "headers": {**ADMIN, "Content-Type": "application/json"},
                    "content": b"[" + b"0," * 1_100_000 + b"0]",
                },
            )
        ]
    if status == "422":
        if "requestBody" in op:
            return [
                Case(
                    method,
                    template,
                    status,
                    _url(template, v),
                    {"headers": ADMIN, "json": ["not", "an", "object"]},
                )
            ]
        out = []
        for p in op.get("parameters", []):
            bad = _invalid_param(p)
            if bad is None:
                continue
            if p["in"] == "path":
                out.append(
                    Case(
                        method,
                        template,
                        status,
                        _url(template, v, **{p["name"]: bad}),
                        {"headers": ADMIN},
                    )
                )
            elif p["in"] == "query":
                out.append(
                    Case(
                        method,
                        template,
                        status,
                        _url(template, v),
                        {"headers": ADMIN, "params": {p["name"]: bad}},
                    )
                )
        return out
    if status == "429" and rule.expensive:
        kw = {"headers": ADMIN, "json": ["refused after the limit"]}
        return [
            Case(
                method,
                template,
                status,
                _url(template, v),
                kw,
                app="tight",
                before=((_url(template, v), kw),),
            )
        ]
    return []


def _specific(env: Env) -> list[Case]:
    """The causes of service/openapi_errors.py CAUSES, one request each."""
    v, rid, d = env.values, env.robot, env.definition
    other_preset = dict(copy.deepcopy(d), name="rowc")
    stale = {**ADMIN, "If-Match": '"1"'}
    return [
        Case("get", "/ready", "503", f"{PREFIX}/ready", {}),  # run with state.ready = False
        Case(
            "post",
            "/robots",
            "409",
            f"{PREFIX}/robots",
            {"json": {"definition": d}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots",
            "403",
            f"{PREFIX}/robots",
            {"json": {"definition": other_preset}, "headers": ADMIN},
        ),
        Case(
            "put",
            "/robots/{robot_id}",
            "409",
            f"{PREFIX}/robots/{rid}",
            {"json": {"definition": d}, "headers": stale},
        ),
        Case(
            "put",
            "/robots/{robot_id}",
            "403",
            f"{PREFIX}/robots/rowc",
            {"json": {"definition": other_preset}, "headers": ADMIN},
        ),
        Case("delete", "/robots/{robot_id}", "409", f"{PREFIX}/robots/{rid}", {"headers": stale}),
        Case("delete", "/robots/{robot_id}", "403", f"{PREFIX}/robots/rowc", {"headers": ADMIN}),
        Case(
            "delete",
            "/robots/{robot_id}",
            "422",
            f"{PREFIX}/robots/{rid}",
            {"headers": {**ADMIN, "If-Match": "not-a-version"}},
        ),
        Case(
            "delete",
            "/robots/{robot_id}",
            "404",
            f"{PREFIX}/robots/no-such-robot",
            {"headers": ADMIN},
        ),
        Case(
            "get", "/robots/{robot_id}", "404", f"{PREFIX}/robots/rowc", {"params": {"version": 7}}
        ),
        Case(
            "put",
            "/robots/{robot_id}/payload",
            "409",
            f"{PREFIX}/robots/{rid}/payload",
            {"json": {"mass": 1.0, "expected_version": 5}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots/{robot_id}/payload/rollback",
            "404",
            f"{PREFIX}/robots/{rid}/payload/rollback",
            {"json": {"to_version": 9}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots/{robot_id}/rollback",
            "404",
            f"{PREFIX}/robots/{rid}/rollback",
            {"json": {"to_version": 9}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots/{robot_id}/rollback",
            "403",
            f"{PREFIX}/robots/rowc/rollback",
            {"json": {"to_version": 1}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots/{robot_id}/calibrations/{calibration_id}/apply",
            "409",
            f"{PREFIX}/robots/{rid}/calibrations/{env.calibration_old}/apply",
            {"json": {}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/robots/{robot_id}/calibrations/{calibration_id}/apply",
            "403",
            f"{PREFIX}/robots/rowc/calibrations/{env.calibration_rowc}/apply",
            {"json": {}, "headers": ADMIN},
        ),
        Case(
            "get",
            "/jobs/{job_id}/result",
            "409",
            f"{PREFIX}/jobs/{env.big_job}/result",
            {"headers": ADMIN},
        ),
        Case(
            "get",
            "/jobs/{job_id}/plot.png",
            "409",
            f"{PREFIX}/jobs/{env.big_job}/plot.png",
            {"headers": ADMIN},
        ),
        Case(
            "delete",
            "/jobs/{job_id}",
            "403",
            f"{PREFIX}/jobs/{env.other_job}",
            {"headers": env.tokens["operate"]},
        ),
        Case(
            "post",
            "/tokens",
            "409",
            f"{PREFIX}/tokens",
            {"json": {"name": "statuses-read", "scopes": ["read"]}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/stream-tickets",
            "404",
            f"{PREFIX}/stream-tickets",
            {"json": {"robot_id": "no-such-robot"}, "headers": ADMIN},
        ),
        Case(
            "post",
            "/stream-tickets",
            "429",
            f"{PREFIX}/stream-tickets",
            {"json": {"robot_id": "rowc"}, "headers": ADMIN},
        ),  # with no ticket allowed
        *[
            Case("post", t, "503", _url(t, v), {"json": body, "headers": ADMIN}, app="tight")
            for t, body in (
                ("/robots/{robot_id}/workspace", MAP),
                ("/robots/{robot_id}/workspace/plot", MAP),
                ("/robots/{robot_id}/workspace/orientation", {**MAP, "kind": "constant"}),
                ("/robots/{robot_id}/trajectories/point-to-point", P2P),
                ("/robots/{robot_id}/trajectories/path", PATH),
            )
        ],
        *[
            Case(
                "post",
                t,
                "429",
                _url(t, v),
                {"json": _body("post", t), "headers": ADMIN},
                app="tight",
                before=((_url(t, v), {"json": _body("post", t), "headers": ADMIN}),) * 2,
            )
            for t in ("/robots/{robot_id}/workspace/jobs",)
        ],
    ]


def _operations(schema: dict[str, Any]) -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, item in schema["paths"].items():
        for method, op in item.items():
            yield method, path.removeprefix(PREFIX), op


def _send(c: TestClient, case: Case, url: str, kw: dict[str, Any]) -> Any:
    return c.request(case.method.upper(), url, **kw)


def test_every_documented_status_is_produced(
    client: TestClient, env: Env, tight: Tight, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The table: each documented error status of each operation is answered to a request
    (or reserved with a reason), with an ErrorResponse body (the Health body for /ready)."""
    schema = client.get("/openapi.json").json()
    cases = _specific(env)
    for method, template, op in _operations(schema):
        for status in op["responses"]:
            if status[0] in "45":
                cases += _generic(op, method, template, status, env)
    apps: dict[str, TestClient] = {"client": client, "tight": tight.client}
    state = client.app.state.cdpr  # type: ignore[attr-defined]
    produced: set[tuple[str, str, str]] = set()
    wrong: list[str] = []
    for case in cases:
        c = apps[case.app]
        for url, kw in case.before:
            _send(c, case, url, kw)
        with monkeypatch.context() as m:
            if case.template == "/ready":
                m.setattr(state, "ready", False)
            if case.template == "/stream-tickets" and case.status == "429":
                m.setattr(tickets_module, "MAX_OUTSTANDING", 0)
            r = _send(c, case, case.url, case.kwargs)
        if str(r.status_code) != case.status:
            wrong.append(
                f"{case.method.upper()} {case.url[:90]} -> {r.status_code}, "
                f"expected {case.status}: {r.text[:160]}"
            )
            continue
        op = schema["paths"][PREFIX + case.template][case.method]
        assert case.status in op["responses"], case  # the table only asks documented ones
        if case.template != "/ready":
            body = ErrorResponse.model_validate(r.json())
            assert body.error.code, case
            assert body.error.message, case
        produced.add((case.method, case.template, case.status))
    assert not wrong, "\n".join(wrong)
    assert len(produced) > 200, len(produced)  # the table is not vacuous
    missing = [
        f"{m.upper()} {t} {s}"
        for m, t, op in _operations(schema)
        for s in op["responses"]
        if s[0] in "45" and (m, t, s) not in produced and s not in RESERVED
    ]
    assert not missing, "documented but no request produces it:\n" + "\n".join(missing)


def test_scope_403_of_stateless_routes_follows_the_anonymous_policy(
    client: TestClient, tight: Tight
) -> None:
    """Under CDPR_ANONYMOUS=compute every caller may use the stateless computations (no 403
    documented); under read a read-only token is refused them with 403 (documented)."""
    open_schema = client.get("/openapi.json").json()
    strict_schema = tight.client.get("/openapi.json").json()
    checked = 0
    for method, template, op in _operations(strict_schema):
        rule = route_rule(method, template)
        if not (rule.stateless and rule.scope is Scope.OPERATE):
            continue
        assert "403" in op["responses"], template
        assert "403" not in open_schema["paths"][PREFIX + template][method]["responses"]
        r = tight.client.request(
            method.upper(),
            _url(template, {"robot_id": "rowc"}),
            headers=tight.read,
            json=VALID.get((method, template), {}),
        )
        assert r.status_code == 403, (template, r.text[:200])
        assert r.json()["error"]["code"] == "insufficient_scope"
        checked += 1
    assert checked >= 10


def test_reserved_statuses_say_why() -> None:
    assert set(RESERVED) == {"500"}
    assert all(len(reason) > 40 for reason in RESERVED.values())


def test_statuses_that_cannot_occur_are_not_documented(client: TestClient) -> None:
    """The former blanket rules: no 429 or 503 on cheap computations, no 413 or 422 on GETs
    without a body or a parameter that can be invalid; the 409 of calibration apply and the
    read-only 403 are documented."""
    schema = client.get("/openapi.json").json()
    paths = schema["paths"]

    def statuses(method: str, template: str) -> set[str]:
        return set(paths[PREFIX + template][method]["responses"])

    for template in (
        "/robots/{robot_id}/distribute",
        "/robots/{robot_id}/polygon",
        "/robots/{robot_id}/geometry",
        "/tension/solve",
    ):
        assert not {"429", "503"} & statuses("post", template), template
    for template in (
        "/robots",
        "/robots/{robot_id}/versions",
        "/jobs/{job_id}",
        "/tokens",
        "/asyncapi.json",
        "/health",
    ):
        assert not {"413", "422"} & statuses("get", template), template
    assert "409" in statuses("post", "/robots/{robot_id}/calibrations/{calibration_id}/apply")
    assert (
        "read-only"
        in paths[PREFIX + "/robots/{robot_id}"]["delete"]["responses"]["403"]["description"]
    )
    assert "403" not in statuses("get", "/robots")  # every token grants read
    description = paths[PREFIX + "/robots/{robot_id}/distribute"]["post"]["description"]
    assert ":func:" not in description
    assert "lean" not in description
    assert template_of(schema, "get", "/api/v1/robots/rowc") == "/api/v1/robots/{robot_id}"


def test_a_get_with_a_large_body_is_not_refused(client: TestClient) -> None:
    """GET does not read a body, so a large one is ignored, not answered 413."""
    r = client.request(
        "GET",
        f"{PREFIX}/robots",
        headers={"Content-Type": "application/json"},
        content=b"[" + b"0," * 1_100_000 + b"0]",
    )
    assert r.status_code == 200
