"""Settings explain themselves: list values in two spellings, errors naming the variable and
the format, and one generated table in docs/service.md that must match ``Settings``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from service.settings import (
    TABLE_END,
    TABLE_START,
    Settings,
    SettingsInvalid,
    load_settings,
    settings_table,
)

DOCS = Path(__file__).resolve().parents[2] / "docs" / "service.md"


def _docs_table() -> str:
    text = DOCS.read_text(encoding="utf-8")
    start = text.index("\n", text.index(TABLE_START)) + 1
    return text[start : text.index(TABLE_END)].strip()


def test_the_docs_table_is_the_generated_one() -> None:
    """docs/service.md holds exactly :func:`settings_table` (regenerate with
    ``python -m service.settings --write docs/service.md``)."""
    assert _docs_table() == settings_table()


def test_every_setting_has_a_row_with_a_meaning() -> None:
    """One row per field, none without a description; the variables the docs once missed are
    there."""
    rows = {
        m.group(1): m.group(2)
        for m in re.finditer(
            r"^\| `CDPR_([A-Z0-9_]+)` \|[^|]*\|.*\| (.+) \|$", _docs_table(), re.MULTILINE
        )
    }
    assert set(rows) == {n.upper() for n in Settings.model_fields}
    for name, info in Settings.model_fields.items():
        assert info.description, name
    for name in (
        "WS_IMPL",
        "JOB_SHUTDOWN_GRACE_S",
        "DASK_TASK_POSES",
        "DASK_RETRIES",
        "MAX_JOB_POSES",
    ):
        assert rows[name].strip()


@pytest.mark.parametrize(
    "value",
    [
        "http://127.0.0.1:8000",
        "http://127.0.0.1:8000, https://hmi.local/",
        '["http://127.0.0.1:8000", "https://hmi.local"]',
    ],
)
def test_list_settings_take_comma_separated_text_or_json(
    monkeypatch: pytest.MonkeyPatch, value: str
) -> None:
    monkeypatch.setenv("CDPR_STREAM_ORIGINS", value)
    monkeypatch.setenv("CDPR_CORS_ORIGINS", value)
    s = load_settings()
    expected = ["http://127.0.0.1:8000"] + (["https://hmi.local"] if "hmi" in value else [])
    assert s.stream_origins == expected
    assert s.cors_origins == expected


def test_empty_list_setting_is_empty(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CDPR_CORS_ORIGINS", "")
    assert load_settings().cors_origins == []


@pytest.mark.parametrize(
    ("var", "value", "says"),
    [
        ("CDPR_PORT", "abc", "expected: an integer (≥ 0, ≤ 65535)"),
        ("CDPR_STREAM_ORIGINS", "127.0.0.1:8000", "expected: origins, comma-separated"),
        ("CDPR_CORS_ORIGINS", '["http://a.local", 3', "invalid JSON list"),
        ("CDPR_LOG_JSON", "maybe", "expected: true or false"),
        ("CDPR_ANONYMOUS", "all", "expected: one of compute, read, none"),
        ("CDPR_STREAM_CPUS", "x-y", "expected: a CPU list"),
    ],
)
def test_errors_name_the_variable_and_the_format(
    monkeypatch: pytest.MonkeyPatch, var: str, value: str, says: str
) -> None:
    monkeypatch.setenv(var, value)
    with pytest.raises(SettingsInvalid) as err:
        load_settings()
    message = str(err.value)
    assert f"{var}={value[:80]!r}" in message
    assert says in message


def test_a_python_override_is_named_too() -> None:
    with pytest.raises(SettingsInvalid, match=r"CDPR_JOB_WORKERS=0: .*≥ 1"):
        load_settings(job_workers=0)
