"""The ``cdpr`` console script, in-process (--local) and against a real server (--url)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cdpr_devtools import LiveServer
from service.cli.commands import main


def _json(capsys: pytest.CaptureFixture[str]) -> dict:
    out: dict = json.loads(capsys.readouterr().out)
    return out


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_local_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    assert main([*base, "robots", "list"]) == 0
    assert [r["id"] for r in _json(capsys)["robots"]][:2] == ["romp", "rowc"]
    assert main([*base, "robots", "show", "rowc"]) == 0
    definition = _json(capsys)["definition"]
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(dict(definition, name="mine")))
    assert main([*base, "robots", "create", str(f)]) == 0
    assert _json(capsys)["version"] == 1
    assert main([*base, "robots", "update", "mine", str(f), "--expected-version", "1"]) == 0
    assert _json(capsys)["version"] == 2
    assert main([*base, "robots", "update", "mine", str(f), "--expected-version", "1"]) == 1
    assert "409" in capsys.readouterr().err
    pose = ["--pose", "1.5", "0.35", "0.59", "0", "0", "0"]
    assert main([*base, "distribute", "rowc", *pose, "--method", "sotda_corners"]) == 0
    assert _json(capsys)["status"] == "feasible"
    assert main([*base, "polygon", "rowc", *pose]) == 0
    assert _json(capsys)["kind"] == "polygon"
    png = tmp_path / "ws.png"
    assert (
        main(
            [
                *base,
                "workspace",
                "romp",
                "--slice",
                "z=1.5175",
                "--shape",
                "12",
                "12",
                "--job",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert json.loads(captured.out)["n_points"] == 144
    assert "succeeded 100 %" in captured.err  # progress: plain lines (stderr is no terminal)
    assert "\r" not in captured.err
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main([*base, "trajectory", "rowc", "--reference", "rowc_line", "--model", "I"]) == 0
    assert _json(capsys)["feasibility"] == "feasible"
    assert (
        main(
            [
                *base,
                "estop",
                "rowc",
                *pose,
                "--twist",
                "0.1",
                "0",
                "0",
                "0",
                "0",
                "0",
                "--model",
                "I",
            ]
        )
        == 0
    )
    assert _json(capsys)["status"] == "feasible"
    assert main([*base, "calibrate", "romp", "--simulate", "M1"]) == 0
    assert _json(capsys)["status"] in ("converged", "stationary")


def test_remote_commands_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with LiveServer(tmp_path / "srv.sqlite3", token="cli-token") as srv:
        base = ["--url", srv.url, "--token", "cli-token"]
        assert main([*base, "robots", "show", "romp"]) == 0
        assert _json(capsys)["cables"] == 8
        assert main([*base, "robots", "delete", "romp"]) == 1
        assert "403" in capsys.readouterr().err
        assert main(["--url", srv.url, "robots", "delete", "nope"]) == 1
        assert "401" in capsys.readouterr().err
        assert main([*base, "bench", "--seconds", "0.2", "--encoding", "msgpack"]) == 0
        assert "p99" in capsys.readouterr().out
    assert main(["--url", "http://127.0.0.1:9", "robots", "list"]) == 2


def test_bench_summary_of_an_empty_sample() -> None:
    """A run too short to finish one request prints what it has (n = 0) instead of crashing."""
    from cdpr_client.benchmark import summarize

    st = summarize("tiny", [], [])
    assert st.n == 0
    assert "n=     0" in st.line()


def test_local_errors_are_one_line_with_exit_code_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """12.11: a NaN in --pose and an unexpected server error print one line on stderr (no
    traceback) and exit with 2; an unknown method is refused by the parser (exit 2)."""
    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    assert main([*base, "distribute", "rowc", "--pose", "nan", "0.35", "0.59", "0", "0", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: invalid input: pose")
    assert err.count("\n") == 1
    assert "Traceback" not in err
    with pytest.raises(SystemExit) as exit_:  # argparse knows the methods: usage + reason
        main([*base, "distribute", "rowc", "--method", "nope"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "argument --method: invalid choice: 'nope'" in err
    assert "Traceback" not in err
    import service.routes.tension as routes

    def bug(*a: object, **k: object) -> object:
        raise KeyError("injected")

    monkeypatch.setattr(routes, "distribute", bug)
    assert main([*base, "distribute", "rowc"]) == 2
    err = capsys.readouterr().err
    assert "500 internal_error" in err
    assert "request id" in err
    assert err.count("\n") == 1
    assert main([*base, "estimate", "rowc", "--samples", str(tmp_path / "missing.json")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_tension_bounds_per_call(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--t-min/--t-max reach the solver: a scalar for every cable, or one value per cable."""
    base = ["--local", "--db", str(tmp_path / "b.sqlite3")]
    pose = ["--pose", "1.5", "0.35", "0.59", "0", "0", "0"]
    assert main([*base, "distribute", "rowc", *pose, "--t-min", "20", "--t-max", "100"]) == 0
    t = _json(capsys)["tensions"]
    assert min(t) >= 20 - 1e-6
    assert max(t) <= 100 + 1e-6
    per_cable = [str(v) for v in (30, 10, 10, 10, 10, 10, 10, 10)]
    assert main([*base, "distribute", "rowc", *pose, "--t-min", *per_cable]) == 0
    assert _json(capsys)["tensions"][0] >= 30 - 1e-6
    assert main([*base, "polygon", "rowc", *pose, "--t-max", "60"]) == 0
    corners = _json(capsys)["corner_tensions"]
    assert corners
    assert max(max(c) for c in corners) <= 60 + 1e-6  # every corner has some t_i = 60
    assert any(abs(max(c) - 60) < 1e-6 for c in corners)
    # a bound below t_min is refused with a clear message and exit code 2
    assert main([*base, "distribute", "rowc", *pose, "--t-min", "-5"]) == 2
    assert "t_min" in capsys.readouterr().err
