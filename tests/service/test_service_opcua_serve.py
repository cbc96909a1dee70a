"""The OPC UA endpoint in a real server process: ``cdpr serve --opcua`` sets it, a client
connects, and SIGTERM stops the process cleanly with a session open (the port is released)."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from asyncua import Client, ua

from cdpr_devtools import LiveServer
from cdpr_devtools.live_server import free_port
from service.opcua.nodes import NAMESPACE_URI


def test_serve_opcua_flag_sets_the_port(monkeypatch: pytest.MonkeyPatch) -> None:
    import service.server
    from service.cli.commands import OPCUA_PORT, main

    seen: list[Any] = []

    def serve(settings: Any) -> int:
        seen.append(settings)
        return 0

    monkeypatch.setattr(service.server, "serve", serve)
    monkeypatch.delenv("CDPR_OPCUA_PORT", raising=False)
    assert main(["serve", "--opcua"]) == 0
    assert main(["serve", "--opcua", "4900"]) == 0
    assert main(["serve"]) == 0
    assert [s.opcua_port for s in seen] == [OPCUA_PORT, 4900, None]
    assert OPCUA_PORT == 4840  # the IANA port of opc.tcp


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.slow
def test_sigterm_stops_the_server_with_a_session_open(tmp_path: Path) -> None:
    port = free_port()
    srv = LiveServer(
        tmp_path / "cdpr.sqlite3",
        env={"CDPR_OPCUA_PORT": str(port), "CDPR_LOG_LEVEL": "info", "CDPR_LOG_JSON": "false"},
    ).start()
    try:
        url = f"opc.tcp://127.0.0.1:{port}/cdpr"

        async def open_and_signal() -> str:
            client = Client(url, timeout=30)
            await client.connect()
            ns = await client.get_namespace_index(NAMESPACE_URI)
            tag = await client.get_node(
                ua.NodeId("Robots/rowc/ActiveModel/ModelTag", ns)
            ).read_value()
            assert srv.proc is not None
            srv.proc.terminate()  # SIGTERM, the session still open
            await asyncio.to_thread(srv.proc.wait, 30)
            with contextlib.suppress(Exception):  # the server is gone: nothing to close
                await client.disconnect()
            return str(tag)

        assert asyncio.run(open_and_signal()) == "rowc@1+p0"
        assert srv.proc is not None
        # uvicorn ends the lifespan, then re-raises the signal it caught
        assert srv.proc.returncode in (0, -signal.SIGTERM)
        log = srv.log_path.read_text(encoding="utf-8", errors="replace")
        assert log.index("OPC UA server stopped") < log.index("service stopped")
        assert "Traceback" not in log
        assert not _listening(port)
    finally:
        srv.stop()


def test_cli_help_names_the_flag() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "service.cli.commands", "serve", "--help"],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).resolve().parents[2],
    ).stdout
    assert "--opcua [PORT]" in out
    assert "docs/opcua.md" in out
