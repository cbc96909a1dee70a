"""Plots render to PNG (smoke) and reject maps of the wrong kind; the example script runs."""

from __future__ import annotations

import runpy
import sys

import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.workspace import compute_map, grid_points, slice_points
from solvers.workspace.plots import grid_slices_figure, save_png, slice_figure, view3d_figure


def test_figures_write_png(tmp_path):
    robot = preset("romp")
    sl = compute_map(robot, slice_points(robot, "z", 1.5175, (20, 30)), remove_cable=0)
    grid = compute_map(robot, grid_points(robot, (8, 8, 6)))
    for name, fig in [
        ("slice", slice_figure(robot, sl)),
        ("layers", grid_slices_figure(robot, grid, levels=3)),
        ("3d", view3d_figure(robot, grid)),
    ]:
        path = save_png(fig, tmp_path / f"{name}.png", dpi=60)
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(InvalidInputError):
        slice_figure(robot, grid)
    with pytest.raises(InvalidInputError):
        grid_slices_figure(robot, sl)


def test_example_script_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["02_workspace_maps.py", "--quick", "--out", str(tmp_path)])
    runpy.run_path("examples/02_workspace_maps.py", run_name="__main__")
    assert len(list(tmp_path.glob("*.png"))) == 8
