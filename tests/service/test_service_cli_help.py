"""The CLI explains itself and behaves in scripts: help on every option, the choices of every
enum option, progress lines instead of a redrawn bar off a terminal, ``--db=PATH`` like
``--db PATH``, a busy port refused before the warm-up; calibration progress per iteration."""

from __future__ import annotations

import argparse
import io
import os
import socket
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from service.cli.commands import METHODS, Progress, build_parser, main

ROOT = Path(__file__).resolve().parents[2]


def _actions(parser: argparse.ArgumentParser, path: str = "cdpr") -> list[tuple[str, Any]]:
    out = []
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out.extend(_actions(sub, f"{path} {name}"))
        elif not isinstance(a, argparse._HelpAction):
            out.append((path, a))
    return out


def test_every_option_has_help() -> None:
    missing = [
        f"{path} {a.option_strings or a.dest}" for path, a in _actions(build_parser()) if not a.help
    ]
    assert missing == []


@pytest.mark.parametrize(
    ("command", "option", "expected"),
    [
        ("distribute", "--method", set(METHODS)),
        ("solve", "--method", set(METHODS)),
        ("distribute", "--model", {"I", "II"}),
        (
            "estop",
            "--strategy",
            {"time_optimal", "window", "immediate", "shortest_feasible", "optimal"},
        ),
        ("calibrate", "--calibration-model", {"M1", "M2", "M3"}),
        ("calibrate", "--simulate", {"M1", "M2", "M3"}),
        ("workspace", "--orientation", {"constant", "total", "max_tilt"}),
        ("bench", "--encoding", {"json", "msgpack"}),
    ],
)
def test_enum_options_list_their_values(command: str, option: str, expected: set[str]) -> None:
    action = next(
        a
        for path, a in _actions(build_parser())
        if path == f"cdpr {command}" and option in a.option_strings
    )
    assert set(action.choices or ()) == expected
    if action.metavar == "METHOD":  # a long list: the help names every value instead
        assert all(v in action.help for v in expected)
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(
            [command, "x", option, "no_such_value"]
            if command not in ("bench", "solve")
            else (
                [command, option, "no_such_value"]
                if command == "bench"
                else [command, "p.yaml", option, "no_such_value"]
            )
        )
    assert exc.value.code == 2


def test_global_options_are_documented_in_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for word in ("--url", "CDPR_URL", "--token", "CDPR_TOKEN", "--db", "CDPR_DB_PATH", "--local"):
        assert word in text


@pytest.mark.parametrize("spelling", ["--db=PATH", "--db PATH"])
def test_db_option_in_both_spellings(
    tmp_path: Path, spelling: str, capsys: pytest.CaptureFixture[str]
) -> None:
    db = tmp_path / "given.sqlite3"
    argv = spelling.replace("PATH", str(db)).split(" ") + ["tokens", "list"]
    assert main(argv) == 0
    assert db.exists()
    capsys.readouterr()


def _info(progress: float, state: str = "running") -> SimpleNamespace:
    return SimpleNamespace(progress=progress, state=state, eta_s=1.0)


def test_progress_off_a_terminal_is_a_line_per_ten_percent() -> None:
    out = io.StringIO()
    p = Progress(out)
    for k in range(0, 101, 3):
        p(_info(k / 100))
    p(_info(1.0, "succeeded"))
    p(_info(1.0, "succeeded"))  # polled again: nothing more
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert [ln.split()[1] for ln in lines] == [
        "0",
        "12",
        "21",
        "30",
        "42",
        "51",
        "60",
        "72",
        "81",
        "90",
        "100",
    ]
    assert lines[-1].startswith("succeeded 100 %")


def test_progress_on_a_terminal_redraws_one_bar() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = Tty()
    p = Progress(out)
    p(_info(0.5))
    p(_info(1.0, "succeeded"))
    text = out.getvalue()
    assert text.count("\r") == 2
    assert text.endswith("\n")
    assert "[###############...............]" in text


def test_serve_on_a_busy_port_fails_before_the_warm_up(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        env = {k: v for k, v in os.environ.items() if not k.startswith("CDPR_")}
        env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        env["CDPR_LOG_JSON"] = "false"
        run = subprocess.run(
            [
                sys.executable,
                "-m",
                "service.cli.commands",
                f"--db={tmp_path / 'db.sqlite3'}",
                "serve",
                "--port",
                str(port),
            ],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            cwd=tmp_path,
            check=False,
        )
    assert run.returncode == 2
    assert f"127.0.0.1:{port} is in use" in run.stderr
    assert "solvers warm" not in run.stderr + run.stdout  # no warm-up was started
    assert not (tmp_path / "db.sqlite3").exists()  # nor the database opened


def test_calibration_reports_progress_per_iteration() -> None:
    """The solver calls back once per LM iteration (plus once per start at its end) with a
    fraction in [0, 1] that ends at 1; most iterations move it."""
    from solvers.estimation.calibration_sim import simulate_calibration_experiment

    seen: list[float] = []
    rep = simulate_calibration_experiment("M1", "M1", 0, progress=seen.append)
    assert len(seen) == rep.result.iterations + 1
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen[-1] == 1.0
    assert seen[len(seen) // 2] > 0.2  # not stuck at the start
    moved = sum(b > a for a, b in zip(seen, seen[1:]))
    assert moved >= len(seen) // 2
