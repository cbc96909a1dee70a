"""The browser of every console and docs page test: the system Chromium driven by Playwright
(Playwright's own browser download is not used)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest


def chromium_path() -> str | None:
    """The system Chromium: ``CDPR_CHROMIUM`` when set (only that), else the usual paths."""
    configured = os.environ.get("CDPR_CHROMIUM")
    if configured is not None:
        return configured if Path(configured).is_file() else None
    for candidate in (
        "/usr/bin/chromium",
        shutil.which("chromium"),
        shutil.which("chromium-browser"),
    ):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:  # pragma: no cover - dev extras not installed
        pytest.skip(f"browser tests skipped: Playwright is not installed ({exc})")
    exe = chromium_path()
    if exe is None:
        pytest.skip(
            "browser tests skipped: no Chromium from the system packages "
            "(apt-get install chromium, or set CDPR_CHROMIUM)"
        )
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        try:
            yield b
        finally:
            b.close()
