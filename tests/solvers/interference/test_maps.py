"""Interference maps: the clear layer agrees with exact clearances point by point, the
conjunction is the two layers' and, and the PNG draws the obstacles."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.definition import robot_from_dict, robot_to_dict
from models.presets import preset
from models.robot import Robot
from solvers.interference import clearances
from solvers.interference.maps import interference_figure, interference_map
from solvers.workspace import slice_points
from solvers.workspace.plots import save_png


def _cell() -> Robot:
    d = robot_to_dict(preset("romp"))
    d["obstacles"] = [
        {
            "name": "pallet",
            "shape": "box",
            "centre": [0.0, -1.2, 0.15],
            "half_extents": [0.6, 0.4, 0.15],
        },
        {
            "name": "column",
            "shape": "cylinder",
            "centre": [1.5, 1.0, 1.5],
            "axis": [0, 0, 1],
            "radius": 0.15,
            "length": 3.0,
        },
    ]
    return robot_from_dict(d)


def test_clear_layer_matches_exact_clearances(tmp_path: Path) -> None:
    robot = _cell()
    spec = slice_points(robot, "z", 1.5175, (12, 12))
    wmap, layers = interference_map(robot, spec, margin=0.001, executor="serial")
    X = np.zeros((wmap.points.shape[0], 6))
    X[:, :3] = wmap.points
    exact = clearances(robot, X, margin=0.001)
    np.testing.assert_array_equal(layers.clear, ~exact.interference)
    np.testing.assert_array_equal(layers.feasible_and_clear, layers.feasible & layers.clear)
    below = exact.worst < 0.001
    np.testing.assert_allclose(layers.worst[below], exact.worst[below], atol=0)
    png = save_png(interference_figure(robot, wmap, layers), tmp_path / "map.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
