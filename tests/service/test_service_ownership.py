"""Per-caller resources belong to their owner's token id (service/security/callers.py).

The ownership table: every per-caller route, called by the owner, by another ``operate`` token,
by a caller without a token, by a new token that reuses the owner's name after its revocation,
and by ``admin``. Another caller gets 404 for a read (a session or job it cannot see does not
exist for it) or 403 for changing a job; the owner and ``admin`` get through. Sessions are
deleted by age and count (retention)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import SecretStr

from service.app import create_app
from service.settings import Settings
from tests.testlib import wait_until

ADMIN = "ownership-admin-secret-42"
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
WORKSPACE = {"region": {"kind": "grid", "shape": [4, 4, 4]}, "include_points": False, "plot": True}


def bearer(token: str | None) -> dict[str, str]:
    return {} if token is None else {"Authorization": f"Bearer {token}"}


@pytest.fixture(scope="module")
def tc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    settings = Settings(
        db_path=tmp_path_factory.mktemp("own") / "db.sqlite3",  # type: ignore[call-arg]
        token=SecretStr(ADMIN),
        log_json=False,
        log_level="warning",
        session_retention_max_count=50,
    )
    with TestClient(create_app(settings)) as c:
        yield c


def create(tc: TestClient, name: str, *scopes: str) -> str:
    r = tc.post(
        "/api/v1/tokens", json={"name": name, "scopes": list(scopes)}, headers=bearer(ADMIN)
    )
    assert r.status_code == 201, r.text
    token: str = r.json()["token"]
    return token


def _finished_job(tc: TestClient, token: str) -> str:
    r = tc.post("/api/v1/robots/rowc/workspace/jobs", json=WORKSPACE, headers=bearer(token))
    assert r.status_code == 202, r.text
    job_id: str = r.json()["id"]
    wait_until(
        lambda: (
            tc.get(f"/api/v1/jobs/{job_id}", headers=bearer(token)).json()["state"] == "succeeded"
        ),
        "the job to finish",
    )
    return job_id


def _session(tc: TestClient, token: str) -> str:
    r = tc.post("/api/v1/robots/rowc/estimation/sessions", json={}, headers=bearer(token))
    assert r.status_code == 201, r.text
    sid: str = r.json()["id"]
    return sid


def _sample(tc: TestClient) -> dict[str, Any]:
    t = tc.post(
        "/api/v1/robots/rowc/distribute", json={"pose": POSE}, headers=bearer(ADMIN)
    ).json()["tensions"]
    return {"samples": [{"pose": POSE, "tensions": t}]}


#: (method, path, body) of every per-caller route; ``{sid}`` a session of the
#: owner, ``{jid}`` a finished job of the owner
ROUTES: list[tuple[str, str, str | None]] = [
    ("GET", "/api/v1/estimation/sessions/{sid}", None),
    ("POST", "/api/v1/estimation/sessions/{sid}/samples", "sample"),
    ("DELETE", "/api/v1/estimation/sessions/{sid}", None),
    ("GET", "/api/v1/jobs/{jid}", None),
    ("GET", "/api/v1/jobs/{jid}/result", None),
    ("GET", "/api/v1/jobs/{jid}/plot.png", None),
    ("DELETE", "/api/v1/jobs/{jid}", None),
]


def _call(
    tc: TestClient, method: str, path: str, body: dict[str, Any] | None, token: str | None
) -> int:
    return tc.request(method, path, json=body, headers=bearer(token)).status_code


def test_every_per_caller_route_refuses_every_other_caller(tc: TestClient) -> None:
    owner = create(tc, "alice", "operate")
    other = create(tc, "bob", "operate")
    sample = _sample(tc)
    sid, jid = _session(tc, owner), _finished_job(tc, owner)
    refusals: dict[str, int] = {}
    for method, template, body_key in ROUTES:
        path = template.format(sid=sid, jid=jid)
        body = sample if body_key else None
        other_code = _call(tc, method, path, body, other)
        expected = {403} if template.startswith("/api/v1/jobs") and method == "DELETE" else {404}
        assert other_code in expected, f"{method} {template} by another caller: {other_code}"
        anonymous = _call(tc, method, path, body, None)
        assert anonymous in {401, 404}, f"{method} {template} without a token: {anonymous}"
        refusals[f"{method} {template}"] = other_code
    # ... and the owner still has every one of them (the deletes last)
    for method, template, body_key in ROUTES:
        path = template.format(sid=sid, jid=jid)
        code = _call(tc, method, path, sample if body_key else None, owner)
        assert code == 200, f"{method} {template} by its owner: {code}"
    assert len(refusals) == len(ROUTES)


def test_admin_reaches_every_callers_resources(tc: TestClient) -> None:
    owner = create(tc, "carol", "operate")
    sample = _sample(tc)
    sid, jid = _session(tc, owner), _finished_job(tc, owner)
    for method, template, body_key in ROUTES:
        path = template.format(sid=sid, jid=jid)
        code = _call(tc, method, path, sample if body_key else None, ADMIN)
        assert code == 200, f"{method} {template} by admin: {code}"


def test_listing_jobs_hides_other_tokens_jobs(tc: TestClient) -> None:
    owner = create(tc, "dave", "operate")
    other = create(tc, "erin", "operate")
    jid = _finished_job(tc, owner)
    mine = {j["id"] for j in tc.get("/api/v1/jobs", headers=bearer(owner)).json()["jobs"]}
    theirs = {j["id"] for j in tc.get("/api/v1/jobs", headers=bearer(other)).json()["jobs"]}
    everyone = {j["id"] for j in tc.get("/api/v1/jobs", headers=bearer(ADMIN)).json()["jobs"]}
    assert jid in mine
    assert jid in everyone
    assert jid not in theirs


def test_a_name_reused_after_revocation_starts_fresh(tc: TestClient) -> None:
    first = create(tc, "frank", "operate")
    sid, jid = _session(tc, first), _finished_job(tc, first)
    assert tc.delete("/api/v1/tokens/frank", headers=bearer(ADMIN)).status_code == 200
    second = create(tc, "frank", "operate")
    assert _call(tc, "GET", f"/api/v1/estimation/sessions/{sid}", None, second) == 404
    assert _call(tc, "GET", f"/api/v1/jobs/{jid}", None, second) == 404
    assert _call(tc, "DELETE", f"/api/v1/jobs/{jid}", None, second) == 403
    listed = {j["id"] for j in tc.get("/api/v1/jobs", headers=bearer(second)).json()["jobs"]}
    assert jid not in listed
    # what the revoked token owned is still there, for admin
    assert _call(tc, "GET", f"/api/v1/estimation/sessions/{sid}", None, ADMIN) == 200


def test_a_rotated_token_keeps_its_resources(tc: TestClient) -> None:
    token = create(tc, "grace", "operate")
    sid = _session(tc, token)
    rotated = tc.post("/api/v1/tokens/grace/rotate", headers=bearer(ADMIN)).json()["token"]
    assert _call(tc, "GET", f"/api/v1/estimation/sessions/{sid}", None, rotated) == 200


def test_sessions_are_deleted_by_age_and_count(tc: TestClient) -> None:
    token = create(tc, "heidi", "operate")
    state = tc.app.state.cdpr  # type: ignore[attr-defined]
    old = _session(tc, token)
    with state.db.transaction() as cur:  # idle for longer than the retention age
        cur.execute(
            "UPDATE estimation_sessions SET updated_at = '2000-01-01T00:00:00.000Z' WHERE id = ?",
            (old,),
        )
    kept = [_session(tc, token) for _ in range(3)]  # opening a session applies the policy
    assert _call(tc, "GET", f"/api/v1/estimation/sessions/{old}", None, token) == 404
    assert old not in state.sessions
    for sid in kept:
        assert _call(tc, "GET", f"/api/v1/estimation/sessions/{sid}", None, token) == 200
    for _ in range(60):  # beyond the count (50): the least recently updated go
        _session(tc, token)
    n = state.db.query("SELECT COUNT(*) FROM estimation_sessions")[0][0]
    assert n == 50
    assert _call(tc, "GET", f"/api/v1/estimation/sessions/{kept[0]}", None, token) == 404
