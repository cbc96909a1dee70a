"""A real uvicorn server in a subprocess on 127.0.0.1 (tests, benchmarks, ``cdpr bench --local``,
``cdpr soak``). It launches ``python -m service.server`` with the repository on PYTHONPATH and
imports nothing of the project itself."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from types import TracebackType


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now (the OS's choice)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _PortTaken(RuntimeError):
    """The server could not bind its port (another process had it)."""


class LiveServer:
    """``with LiveServer(db_path, token=...) as srv: srv.url`` — starts ``service.server``."""

    def __init__(
        self,
        db_path: str | Path,
        *,
        token: str | None = None,
        port: int | None = None,
        env: dict[str, str] | None = None,
        startup_timeout: float = 180.0,
    ) -> None:
        self.db_path = Path(db_path)
        self.token = token
        self._own_port = port is None  # a port we chose may be retaken: retried (start)
        self.port = port or free_port()
        self.extra_env = env or {}
        self.startup_timeout = startup_timeout
        self.proc: subprocess.Popen[bytes] | None = None
        self.log_path = self.db_path.with_suffix(".log")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> LiveServer:
        """Start the server and wait until /ready answers 200. A port chosen here that another
        process binds first (parallel test workers) is replaced by a new one, up to 3 times."""
        for attempt in range(3):
            try:
                return self._start_once()
            except _PortTaken:
                if not self._own_port or attempt == 2:
                    raise
                self.port = free_port()
        raise AssertionError("unreachable")

    def _start_once(self) -> LiveServer:
        env = dict(os.environ)
        env.update(
            {
                "CDPR_DB_PATH": str(self.db_path),
                "CDPR_HOST": "127.0.0.1",
                "CDPR_PORT": str(self.port),
                "CDPR_LOG_LEVEL": "warning",
                "CDPR_GC_FREEZE": "true",
            }
        )
        env.pop("CDPR_TOKEN", None)
        env.pop("CDPR_TOKEN_FILE", None)
        if self.token:
            env["CDPR_TOKEN"] = self.token
        env.update(self.extra_env)
        root = Path(__file__).resolve().parent.parent
        env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
        self._log = open(self.log_path, "ab")  # noqa: SIM115
        offset = self._log.tell()  # this start's lines only
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "service.server"],
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            cwd=root,
        )
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self._log.close()
                with open(self.log_path, "rb") as f:
                    f.seek(offset)
                    tail = f.read().decode(errors="replace")[-2000:]
                error = _PortTaken if "address already in use" in tail.lower() else RuntimeError
                raise error(f"server exited with {self.proc.returncode}: {tail}")
            try:
                with urllib.request.urlopen(self.url + "/api/v1/ready", timeout=1) as r:
                    if r.status == 200:
                        return self
            except OSError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError("server did not become ready")

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        if hasattr(self, "_log"):
            self._log.close()

    def __enter__(self) -> LiveServer:
        return self.start()

    def __exit__(
        self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
