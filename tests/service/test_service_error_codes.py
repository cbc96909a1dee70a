"""One owner for error codes: api_schemas.errors.ErrorCode carries each code's status, the server
answers with it, the docs table is generated from it and the client reads it back."""

from __future__ import annotations

import ast
from pathlib import Path

from fastapi.testclient import TestClient

from api_schemas.errors import ErrorCode, code_for_status
from cdpr_client._errors import ApiError
from service.errors import TABLE_END, TABLE_START, ServiceError, error_table

ROOT = Path(__file__).resolve().parents[2]


def _docs_table() -> str:
    text = (ROOT / "docs" / "service.md").read_text(encoding="utf-8")
    start = text.index("\n", text.index(TABLE_START)) + 1
    return text[start : text.index(TABLE_END)].strip()


def test_the_docs_table_is_the_generated_one() -> None:
    """docs/service.md holds exactly :func:`error_table` (regenerate with
    ``python -m service.errors --write docs/service.md``)."""
    assert _docs_table() == error_table()


def test_every_code_has_one_status_and_a_meaning() -> None:
    assert len({c.value for c in ErrorCode}) == len(ErrorCode)
    for code in ErrorCode:
        assert 400 <= code.status < 600, code
        assert code.meaning, code
    # a too-large request and a rate limit are told apart by their code alone
    assert {c for c in ErrorCode if c.status == 413}.isdisjoint(
        {c for c in ErrorCode if c.status == 429}
    )
    assert code_for_status(413) is ErrorCode.LIMIT_EXCEEDED
    assert code_for_status(418) is ErrorCode.HTTP_ERROR


def test_a_service_error_takes_its_status_from_its_code() -> None:
    err = ServiceError(ErrorCode.QUEUE_FULL, "full", "job")
    assert (err.status, err.code, err.field) == (429, "queue_full", "job")


def test_no_service_code_is_a_bare_string() -> None:
    """Every ServiceError raised in service/ names an ErrorCode member (mypy checks the type;
    this catches a call that builds one with positional literals)."""
    bad = []
    for path in (ROOT / "service").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Call)
                and getattr(node.func, "id", None) == "ServiceError"
                and node.args
                and isinstance(node.args[0], ast.Constant)
            ):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert bad == []


def test_the_client_reads_the_code_back() -> None:
    from service.app import create_app

    with TestClient(create_app()) as client:
        r = client.get("/api/v1/robots/no-such-robot")
        assert r.status_code == ErrorCode.NOT_FOUND.status
        body = r.json()["error"]
    err = ApiError(r.status_code, body["code"], body["message"], body.get("field"))
    assert err.error_code is ErrorCode.NOT_FOUND
    assert ApiError(502, "bad_gateway", "proxy").error_code is None
