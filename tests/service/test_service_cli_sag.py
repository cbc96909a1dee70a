"""``cdpr sag`` (in-process, --local): camera4 with catenary cables is not negligible at its
home pose, ROMP's sagging twin is; a call without points is one line and exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from models.presets import sagging_definition
from service.cli.commands import main


def test_sag_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    for name in ("camera4", "romp"):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(sagging_definition(name) | {"name": f"{name}-sag"}))
        assert main([*base, "robots", "create", str(f)]) == 0
        capsys.readouterr()
    assert main([*base, "sag", "camera4-sag", "--point", "0", "0", "20"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["negligible"] is False
    assert out["worst_tension_error"] > 0.1
    poses = tmp_path / "poses.json"
    poses.write_text(json.dumps({"points": [[0.0, 0.0, 1.0], [0.2, 0.1, 1.0]]}))
    assert main([*base, "sag", "romp-sag", "--points", str(poses)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["negligible"] is True, out["reason"]
    assert len(out["tension_errors"]) == 2
    assert main([*base, "sag", "romp-sag"]) == 2
    assert "--point" in capsys.readouterr().err
