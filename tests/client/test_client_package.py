"""The client as its own distribution (clients/python): installed alone into a fresh venv, it
drives a real server without the solver stack; and AsyncClient.stream() against a real server."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from cdpr_client import AsyncClient, AsyncStream, StreamReplyError
from cdpr_devtools import LiveServer

from .conftest import TOKEN

ROOT = Path(__file__).resolve().parents[2]
POSE = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]

DRIVER = r"""
import json, sys
from cdpr_client import Client
url, token = sys.argv[1], sys.argv[2]
with Client(url, token=token) as c:
    d = c.distribute("rowc", pose=[1.5, 0.35, 0.59, 0, 0, 0], method="barycenter")
    with c.stream("rowc", encoding="msgpack", deadline=30.0) as s:
        r = s.step({"pose": [1.5, 0.35, 0.59, 0, 0, 0]})
from cdpr_client.benchmark import summarize  # the round-trip benchmark ships with the client
assert summarize("rtt", [1e-4, 2e-4], []).n == 2
try:
    import numpy  # noqa: F401
    has_numpy = True
except ImportError:
    has_numpy = False
heavy = sorted(m for m in ("numpy", "numba", "casadi", "cvxpy", "fastapi", "service", "solvers",
                           "models") if m in sys.modules)
print(json.dumps({"status": str(d.status), "tensions": list(d.tensions), "stream": r.status,
                  "stream_tensions": r.tensions, "has_numpy": has_numpy, "heavy": heavy}))
"""


@pytest.mark.slow
def test_client_package_installs_alone_and_drives_a_server(
    tmp_path: Path, live: LiveServer
) -> None:
    env_dir = tmp_path / "client-venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    py = env_dir / "bin" / "python"
    install = subprocess.run(
        [str(py), "-m", "pip", "install", "--quiet", str(ROOT / "clients" / "python")],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert install.returncode == 0, install.stderr[-3000:]
    run = subprocess.run(
        [str(py), "-c", DRIVER, live.url, TOKEN],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["has_numpy"] is False  # the solver stack is not installed
    assert out["heavy"] == []
    assert out["status"] == "feasible"
    assert out["stream"] == "feasible"
    assert len(out["tensions"]) == len(out["stream_tensions"]) == 8
    # the client distribution ships the type marker of both packages
    site = subprocess.run(
        [
            str(py),
            "-c",
            "import cdpr_client, api_schemas, pathlib; print("
            "pathlib.Path(cdpr_client.__file__).with_name('py.typed').exists(), "
            "pathlib.Path(api_schemas.__file__).with_name('py.typed').exists())",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    )
    assert site.stdout.split() == ["True", "True"]


def test_async_stream_against_a_real_server(live: LiveServer) -> None:
    """AsyncClient.stream(): the same replies as REST, seq echoed, errors raised, the stream
    survives a bad message."""

    async def run() -> tuple[list[float], list[float], int, str]:
        async with AsyncClient(live.url, token=TOKEN) as c:
            d = await c.distribute("rowc", pose=POSE, method="barycenter")
            async with c.stream("rowc", encoding="msgpack", deadline=30.0) as s:
                assert isinstance(s, AsyncStream)
                first = await s.step({"pose": POSE, "method": "barycenter"})
                await s.send_raw(b"\x93not-a-message")
                bad = await s.recv_raw(timeout=30.0)
                try:
                    await s.step({"pose": POSE, "method": "no_such_method"})
                    code = "none"
                except StreamReplyError as exc:
                    code = exc.code
                again = await s.step({"pose": POSE, "method": "barycenter"})
                assert again.seq > first.seq
                assert "error" in bad
            return list(d.tensions), first.tensions, again.seq, code

    rest, streamed, seq, code = asyncio.run(run())
    assert streamed == pytest.approx(rest, abs=1e-9)
    assert seq >= 2
    assert code != "none"


def test_the_client_distribution_is_the_repository_source() -> None:
    """clients/python links the top-level packages: one source, nothing copied to drift."""
    base = ROOT / "clients" / "python"
    for pkg in ("cdpr_client", "api_schemas"):
        assert (base / pkg).resolve() == (ROOT / pkg).resolve()
    text = (base / "pyproject.toml").read_text(encoding="utf-8")
    for heavy in ("numpy", "numba", "casadi", "cvxpy", "fastapi", "uvicorn"):
        assert f'"{heavy}' not in text
    assert sys.version_info >= (3, 11)
