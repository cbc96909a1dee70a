"""`cdpr demo` runs a closed-loop scenario end to end (in process here; the real-socket path is
covered by test_service_loop.py)."""

from __future__ import annotations

import json

from service.cli.commands import main


def test_cdpr_demo_runs_the_rowc_jet_scenario(capsys):
    assert main(["--local", "demo", "--scenario", "rowc_jet", "--duration", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["scenario"] == "rowc_jet"
    assert report["BM"]["all_feasible"]
    assert report["SO-0.9"]["all_feasible"]
    # SO(ν = 0.9) is stiffer along y than the barycenter under the 30 N jet
    assert report["SO-0.9"]["dy_mm"] < report["BM"]["dy_mm"]
