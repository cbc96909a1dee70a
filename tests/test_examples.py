"""The numbered examples run as smoke tests so they cannot rot (02 runs in the workspace tests,
01 in the tension reference-case tests). Each must exit 0 and write its PNGs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CASES = [
    ("03_trajectories.py", [], "out", "trajectory_romp_path.png"),
    ("04_calibration.py", ["--out", "{tmp}"], "{tmp}", "calibration_M1_data_M1_solve.png"),
    ("05_tension_reference_cases.py", ["--quick"], "out", "tension_rowc_overwhelming.png"),
    ("06_controller_loop.py", ["--quick"], "out/simulation/quick", "report.md"),
    (
        "06_controller_loop.py",
        ["--robot", "planar4"],
        "out/simulation/planar4",
        "planar4_tensions.png",
    ),
    ("07_3dof_robots.py", ["--quick", "--out", "{tmp}"], "{tmp}/3dof", "planar4_theta_set.png"),
    (
        "08_orientation_workspace.py",
        ["--quick", "--out", "{tmp}"],
        "{tmp}",
        "orientation_romp_max_tilt_slice.png",
    ),
    ("10_opcua_client.py", ["--cycles", "5", "--out", "{tmp}"], "{tmp}", "opcua_loop.json"),
    ("11_sag.py", ["--quick", "--out", "{tmp}"], "{tmp}/sag", "sag_side_by_side.png"),
    (
        "12_interference_cell.py",
        ["--quick", "--out", "{tmp}"],
        "{tmp}/interference",
        "cell_map.png",
    ),
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("script", "args", "out_dir", "artefact"),
    CASES,
    ids=[c[0] + (f"-{c[1][1]}" if c[1][:1] == ["--robot"] else "") for c in CASES],
)
def test_example_runs(script, args, out_dir, artefact, tmp_path):
    argv = [a.format(tmp=tmp_path) for a in args]
    env = {**os.environ, "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *argv],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = Path(out_dir.format(tmp=tmp_path))
    target = out if out.is_absolute() else ROOT / out
    assert (target / artefact).is_file()
