"""The client's public surface: its version and User-Agent, one exception tree, and explicit
typed signatures that mypy checks for the user (a file of misuses must fail type checking)."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import httpx
import pytest

import cdpr_client
from api_schemas.tension import DistributionResponse
from cdpr_client import (
    USER_AGENT,
    AsyncClient,
    CdprClientError,
    Client,
    RequestInvalid,
    ResponseInvalid,
    TransportError,
)
from cdpr_devtools.live_server import free_port

ROOT = Path(__file__).resolve().parents[2]
MISUSE = Path(__file__).with_name("data") / "misuse.py"
TYPED = (
    "distribute",
    "polygon",
    "solve",
    "emergency_stop",
    "estop",
    "submit_workspace",
    "clearance",
    "stream",
)


def test_version_is_the_distributions() -> None:
    meta = tomllib.loads((ROOT / "clients" / "python" / "pyproject.toml").read_text("utf-8"))
    assert cdpr_client.__version__ == meta["project"]["version"]
    assert f"cdpr-client/{cdpr_client.__version__}" == USER_AGENT


def test_requests_carry_the_clients_user_agent() -> None:
    seen: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request.headers["user-agent"])
        return httpx.Response(200, json={"status": "ok", "version": "0.1.0"})

    with Client("http://cdpr.test", transport=httpx.MockTransport(handler)) as c:
        c.health()
    assert seen == [USER_AGENT]


def test_every_error_is_a_client_error() -> None:
    """Arguments refused by the wire model, an answer that is not the documented one, and an
    unreachable server all raise inside CdprClientError (pydantic's and httpx's errors are only
    the cause)."""
    calls: list[str] = []

    def handler(request: httpx.Request) -> httpx.Response:
        calls.append(request.url.path)
        return httpx.Response(200, text="<html>proxy login</html>")

    with Client("http://cdpr.test", transport=httpx.MockTransport(handler)) as c:
        with pytest.raises(RequestInvalid) as bad:
            c.distribute("rowc", pose=[1.0, 2.0, 3.0])
        assert isinstance(bad.value, CdprClientError)
        assert isinstance(bad.value, ValueError)
        assert bad.value.field == "pose"
        assert calls == []  # nothing was sent
        with pytest.raises(ResponseInvalid, match="DistributionResponse"):
            c.distribute("rowc", pose=[1.5, 0.35, 0.59, 0, 0, 0])
        with pytest.raises(RequestInvalid, match="wrench"):  # a model validator's error
            c.solve(W=[[1.0]], wrench=[0.0, 1.0], t_min=1.0, t_max=2.0)
        with pytest.raises(ResponseInvalid):
            c.request("GET", "/robots/rowc", DistributionResponse)
    with Client(f"http://127.0.0.1:{free_port()}", retries=0) as c, pytest.raises(TransportError):
        c.health()


def test_async_errors_are_client_errors_too() -> None:
    import asyncio

    async def run() -> None:
        async with AsyncClient(f"http://127.0.0.1:{free_port()}", retries=0) as c:
            with pytest.raises(RequestInvalid):
                await c.distribute("rowc", nu=2.0)
            with pytest.raises(TransportError):
                await c.health()

    asyncio.run(run())


@pytest.mark.parametrize("cls", [Client, AsyncClient])
@pytest.mark.parametrize("name", TYPED)
def test_typed_methods_have_explicit_documented_keywords(cls: type, name: str) -> None:
    """No ``**kwargs`` on the main calls: every parameter is named, annotated and documented."""
    fn = getattr(cls, name)
    sig = inspect.signature(fn)
    assert all(p.kind is not p.VAR_KEYWORD for p in sig.parameters.values()), name
    doc = inspect.getdoc(fn) or ""
    for p in sig.parameters.values():
        if p.name == "self":
            continue
        assert p.annotation is not inspect.Parameter.empty, (name, p.name)
        if p.kind is p.KEYWORD_ONLY:
            assert re.search(rf"\b{p.name}\b", doc), (name, p.name)


def test_mypy_flags_every_misuse() -> None:
    """mypy (strict) on tests/client/data/misuse.py reports an error on each line marked
    ``# bad`` and on no other line."""
    lines = MISUSE.read_text("utf-8").splitlines()
    bad = {i + 1 for i, line in enumerate(lines) if line.rstrip().endswith("# bad")}
    assert len(bad) >= 15
    cache = Path(tempfile.gettempdir()) / "cdpr-mypy-cache"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--strict",
            "--no-error-summary",
            "--hide-error-context",
            "--cache-dir",
            str(cache),
            "--config-file",
            "/dev/null",
            str(MISUSE),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        cwd=ROOT,
    )
    flagged = {
        int(m.group(1)) for m in re.finditer(rf"{re.escape(MISUSE.name)}:(\d+): error", run.stdout)
    }
    assert run.returncode == 1, run.stdout[-2000:] + run.stderr[-2000:]
    assert flagged == bad, run.stdout[-3000:]
