"""Calibration experiment design over REST and the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.cli.commands import main
from solvers.estimation.calibration_sim import THESIS_POSITIONS

BASE = "/api/v1/robots/romp/calibration"
BODY = {"n_poses": 14, "grid": 4, "tilt": [0.5], "encoder_noise": 1e-4}


def test_design_and_expected_accuracy(client: TestClient, auth: dict[str, str]) -> None:
    r = client.post(f"{BASE}/design", json=BODY, headers=auth)
    assert r.status_code == 200, r.text
    j = r.json()
    assert len(j["poses"]) == 14
    acc = j["accuracy"]
    assert acc["n_poses"] == 14
    assert acc["max_exit_point_std"] is not None
    assert len(acc["exit_point_std"]) == 8
    # the same poses through expected-accuracy give the same numbers
    r2 = client.post(
        f"{BASE}/expected-accuracy", json={"poses": j["poses"], "encoder_noise": 1e-4}, headers=auth
    )
    assert r2.status_code == 200, r2.text
    assert r2.json()["max_exit_point_std"] == pytest.approx(acc["max_exit_point_std"], rel=1e-9)
    # level poses with unknown orientations: not identifiable -> null std, not a 500
    level = [[*p, 0.0, 0.0, 0.0] for p in THESIS_POSITIONS.tolist()]
    r3 = client.post(f"{BASE}/expected-accuracy", json={"poses": level}, headers=auth)
    assert r3.status_code == 200
    assert r3.json()["max_exit_point_std"] is None


def test_design_plot_and_errors(client: TestClient, auth: dict[str, str]) -> None:
    r = client.post(f"{BASE}/design/plot", json=BODY, headers=auth)
    assert r.status_code == 200
    assert r.headers["content-type"] == "image/png"
    assert r.content[:4] == b"\x89PNG"
    r = client.post(f"{BASE}/design", json={"n_poses": 5, "grid": 4}, headers=auth)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "n_poses"
    r = client.post(f"{BASE}/design", json={"grid": 3}, headers=auth)
    assert r.status_code == 422
    r = client.post(f"{BASE}/design", json={"n_poses": 20, "grid": 3, "tilt": [0.5]}, headers=auth)
    assert r.status_code == 422  # 14 wrench-feasible candidates only
    assert r.json()["error"]["field"] == "n_poses"
    r = client.post(f"{BASE}/expected-accuracy", json={"poses": level_poses(3)}, headers=auth)
    assert r.status_code == 422


def level_poses(n: int) -> list[list[float]]:
    return [[*p, 0.0, 0.0, 0.0] for p in THESIS_POSITIONS[:n].tolist()]


def test_cli_design_local(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "design.png"
    code = main(
        [
            "--local",
            "--db",
            str(tmp_path / "c.sqlite3"),
            "design",
            "romp",
            "--poses",
            "14",
            "--grid",
            "4",
            "--tilt",
            "0.5",
            "--plot",
            str(png),
        ]
    )
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["poses"]) == 14
    assert png.read_bytes()[:4] == b"\x89PNG"
    poses = tmp_path / "poses.json"
    poses.write_text(json.dumps({"poses": out["poses"]}))
    code = main(
        [
            "--local",
            "--db",
            str(tmp_path / "c.sqlite3"),
            "design",
            "romp",
            "--accuracy-of",
            str(poses),
        ]
    )
    assert code == 0
    assert json.loads(capsys.readouterr().out)["n_poses"] == 14
    assert main(["--local", "--db", str(tmp_path / "c.sqlite3"), "design", "romp"]) == 2
