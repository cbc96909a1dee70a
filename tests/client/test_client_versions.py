"""The client distribution's dependency ranges hold at both ends.

For the lowest versions its ``pyproject.toml`` allows (each ``>=`` bound, pinned) and for the
highest (pip's choice under the caps), a fresh venv gets the client and exactly those
dependencies, then drives a real server: REST distribution, the control stream, a refused
request kept inside ``CdprClientError``, and the ``User-Agent`` it sends. Slow (installs from
the registry); skipped with the reason when the registry cannot be reached.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import tomllib
import venv
from pathlib import Path

import pytest

from cdpr_devtools import LiveServer

from .conftest import TOKEN

ROOT = Path(__file__).resolve().parents[2]
CLIENT = ROOT / "clients" / "python"
_REQ = re.compile(r"^([A-Za-z0-9_.-]+)\s*>=\s*([0-9][^,\s]*)\s*,\s*<\s*([0-9][^,\s]*)$")

DRIVER = r"""
import json, sys
from importlib.metadata import version
import cdpr_client
from cdpr_client import CdprClientError, Client, RequestInvalid
url, token = sys.argv[1], sys.argv[2]
with Client(url, token=token) as c:
    d = c.distribute("rowc", pose=[1.5, 0.35, 0.59, 0, 0, 0], method="barycenter")
    with c.stream("rowc", encoding="msgpack", deadline=30.0) as s:
        r = s.step({"pose": [1.5, 0.35, 0.59, 0, 0, 0]})
    try:
        c.distribute("rowc", pose=[1, 2, 3])
        refused = "none"
    except RequestInvalid as exc:
        refused = f"{type(exc).__name__}:{isinstance(exc, CdprClientError)}:{exc.field}"
    ua = c._http.headers["User-Agent"]
names = ["httpx", "pydantic", "msgpack", "orjson", "websockets"]
print(json.dumps({"status": d.status, "stream": r.status, "n": len(r.tensions),
                  "refused": refused, "ua": ua, "version": cdpr_client.__version__,
                  "versions": {n: version(n) for n in names}}))
"""


def ranges() -> dict[str, tuple[str, str]]:
    """name -> (lowest allowed, upper cap) of every client dependency (each ``>=a,<b``)."""
    deps = tomllib.loads((CLIENT / "pyproject.toml").read_text("utf-8"))["project"]["dependencies"]
    out = {}
    for dep in deps:
        m = _REQ.match(dep.strip())
        assert m, f"{dep}: a dependency of the client is a range '>=low,<cap'"
        out[m.group(1).lower()] = (m.group(2), m.group(3))
    return out


def _release(v: str) -> tuple[int, ...]:
    """(major, minor, micro) of a version, missing parts as 0."""
    parts = [int(x) for x in re.findall(r"\d+", v)[:3]]
    return tuple(parts + [0] * (3 - len(parts)))


def test_client_dependencies_are_ranges_not_pins() -> None:
    """Every dependency is a bounded range (no ``==``): the client can join an existing
    environment; the service's own pins satisfy them."""
    r = ranges()
    assert set(r) == {"httpx", "pydantic", "msgpack", "orjson", "websockets"}
    pins = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]["dependencies"]
    for dep in pins:
        name, _, pinned = dep.partition("==")
        base = name.split("[")[0].lower()
        if base in r:
            low, cap = r[base]
            assert _release(low) <= _release(pinned) < _release(cap), dep


#: the venv sees only what is installed in it (not this checkout through PYTHONPATH)
ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}


def _pip(py: Path, *args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(py), "-m", "pip", "--disable-pip-version-check", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=ENV,
    )


@pytest.mark.slow
@pytest.mark.parametrize("end", ["lowest", "highest"])
def test_client_works_at_both_ends_of_its_ranges(
    end: str, tmp_path: Path, live: LiveServer
) -> None:
    r = ranges()
    env_dir = tmp_path / f"client-{end}"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    py = env_dir / "bin" / "python"
    probe = _pip(
        py,
        "download",
        "--no-deps",
        "--quiet",
        "--dest",
        str(tmp_path / "probe"),
        f"httpx=={r['httpx'][0]}",
        timeout=300,
    )
    if probe.returncode != 0:
        pytest.skip(f"package registry unreachable: {probe.stderr.strip()[-300:]}")
    wanted = (
        [f"{n}=={low}" for n, (low, _) in r.items()]
        if end == "lowest"
        else [f"{n}>={low},<{cap}" for n, (low, cap) in r.items()]
    )
    deps = _pip(py, "install", "--quiet", *wanted)
    assert deps.returncode == 0, deps.stderr[-3000:]
    client = _pip(py, "install", "--quiet", "--no-deps", str(CLIENT))
    assert client.returncode == 0, client.stderr[-3000:]
    check = _pip(py, "check")
    assert check.returncode == 0, check.stdout[-2000:]  # the ranges admit what is installed
    run = subprocess.run(
        [str(py), "-W", "error::RuntimeWarning", "-c", DRIVER, live.url, TOKEN],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=tmp_path,
        env=ENV,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    out = json.loads(run.stdout.strip().splitlines()[-1])
    for name, (low, cap) in r.items():
        got = out["versions"][name]
        if end == "lowest":
            assert _release(got) == _release(low), (name, got)
        else:
            assert _release(low) <= _release(got) < _release(cap), (name, got)
    assert out["status"] == "feasible"
    assert out["stream"] == "feasible"
    assert out["n"] == 8
    assert out["refused"] == "RequestInvalid:True:pose"
    assert out["ua"] == f"cdpr-client/{out['version']}"
