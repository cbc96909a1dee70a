"""Every shell command in the README's ``bash`` code blocks runs as written.

The commands run against a live server (a real uvicorn on 127.0.0.1, no token: the README's
default setup), with only what differs between this checkout and a user's substituted: the
installed ``.venv/bin/cdpr`` is this interpreter's ``python -m service.cli.commands``, ``out/`` is a
temporary folder, ``CDPR_URL`` points at the live server and ``CDPR_DB_PATH`` at a temporary
database (for ``--local``). ``bash scripts/serve.sh ARGS`` is what the script ends with
(``exec .venv/bin/cdpr serve ARGS``, checked) on a free port, and must become ready. Two
commands are not run, each for the reason listed in :data:`NOT_RUN`. Slow.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from cdpr_devtools import LiveServer
from cdpr_devtools.live_server import free_port
from tests.testlib import wait_until

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CDPR = f"{shlex.quote(sys.executable)} -m service.cli.commands"
#: commands of the README not run here, with the reason
NOT_RUN = {
    "bash scripts/test.sh": "the whole suite, of which this test is a part",
    "bash scripts/serve.sh --realtime": "SCHED_FIFO and CPU pinning of the host's CPUs for a "
    "500 Hz loop (tests/service/test_service_realtime.py)",
}


def readme_commands() -> list[str]:
    """The commands of every ```bash block (comments dropped, one per line)."""
    text = README.read_text(encoding="utf-8")
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.DOTALL):
        for line in block.splitlines():
            command = re.sub(r"\s+#.*$", "", line).strip()
            if command and not command.startswith("#"):
                commands.append(command)
    return commands


def _env(server: LiveServer, tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
    env.update(
        {
            "CDPR_URL": server.url,
            "CDPR_DB_PATH": str(tmp / "local.sqlite3"),
            "CDPR_LOG_LEVEL": "warning",
            "OPENBLAS_NUM_THREADS": "1",
        }
    )
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _serve(args: str, env: dict[str, str], tmp: Path) -> None:
    """``cdpr serve ARGS`` on a free port: it must answer /ready, then stop on SIGTERM."""
    script = (ROOT / "scripts" / "serve.sh").read_text(encoding="utf-8")
    assert 'exec .venv/bin/cdpr serve "$@"' in script  # what the substitution stands for
    port = free_port()
    env = dict(env, CDPR_DB_PATH=str(tmp / f"serve{port}.sqlite3"), CDPR_PORT=str(port))
    log = (tmp / f"serve{port}.log").open("wb")
    proc = subprocess.Popen(
        [*shlex.split(CDPR), "serve", *shlex.split(args)],
        env=env,
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:

        def ready() -> bool:
            assert proc.poll() is None, (tmp / f"serve{port}.log").read_text()[-2000:]
            try:
                with urllib.request.urlopen(
                    f"http://127.0.0.1:{port}/api/v1/ready", timeout=2
                ) as r:
                    return bool(r.status == 200)
            except OSError:
                return False

        # cold kernels compile on a first start: the helper's generous hang limit
        wait_until(ready, "the server to become ready", poll=0.2)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        log.close()


def test_the_readme_has_the_commands_this_test_expects() -> None:
    commands = readme_commands()
    assert any(c.startswith(".venv/bin/cdpr calibrate") for c in commands)
    assert "bash scripts/serve.sh" in commands
    for skipped in NOT_RUN:
        assert skipped in commands, f"{skipped} is no longer in the README: drop it here"


@pytest.mark.slow
def test_every_readme_command_runs(tmp_path: Path) -> None:
    with LiveServer(tmp_path / "live.sqlite3") as server:
        env = _env(server, tmp_path)
        ran = []
        for command in readme_commands():
            if command in NOT_RUN:
                continue
            if command.startswith("bash scripts/serve.sh"):
                _serve(command.removeprefix("bash scripts/serve.sh"), env, tmp_path)
                ran.append(command)
                continue
            assert command.startswith(".venv/bin/cdpr "), f"unknown kind of command: {command}"
            line = CDPR + command.removeprefix(".venv/bin/cdpr")
            line = re.sub(r"(?<![\w/])out/", f"{tmp_path}/out/", line)
            run = subprocess.run(
                ["bash", "-c", line],
                env=env,
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=900,
                check=False,
            )
            assert run.returncode == 0, f"{command}\n{run.stderr[-3000:]}"
            assert "Traceback" not in run.stderr, command
            ran.append(command)
        assert (tmp_path / "out" / "romp.png").read_bytes()[:4] == b"\x89PNG"
        assert len(ran) == len(readme_commands()) - len(NOT_RUN)
        # the calibration was applied: my-romp has a second version from it
        with urllib.request.urlopen(f"{server.url}/api/v1/robots/my-romp") as r:
            assert b'"version":2' in r.read().replace(b" ", b"")
