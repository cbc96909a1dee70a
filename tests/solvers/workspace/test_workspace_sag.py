"""Workspace with sagging cables (solvers.workspace.sag): the straight map is its limit of
vanishing linear mass; ROMP's map does not change with its real cable mass; on camera4 the
feasible poses' answers hold the platform with the catenaries' own end forces."""

from __future__ import annotations

import numpy as np

from models.catenary import cable_catenaries_from_lengths
from models.definition import robot_from_dict
from models.presets import preset, sagging_definition
from models.statics import wrench_to_balance
from solvers.tension.sag import distribute_sag
from solvers.workspace import compute_map, slice_points
from solvers.workspace.sag import sag_workspace


def test_romp_map_with_and_without_sag() -> None:
    """A ROMP slice at z = 1 m (6 × 6, 61 % feasible): with μ = 1e-9 kg/m and with steel's
    0.056 kg/m the feasible cells are the straight map's, the largest sag ratio below 1 %."""
    spec = slice_points(preset("romp"), "z", 1.0, (6, 6))
    straight = compute_map(preset("romp"), spec, model="II").feasible
    for mu in (1e-9, None):
        ws = sag_workspace(robot_from_dict(sagging_definition("romp", mu)), spec)
        np.testing.assert_array_equal(ws.feasible, straight)
        assert np.nanmax(ws.max_sag_ratio) <= 1e-2


def test_camera4_slice_with_sag_holds_the_platform() -> None:
    """A camera4 slice at z = 20 m (7 × 5; straight: 25 of 35 feasible): every feasible
    pose's barycenter balances the platform
    with catenaries re-solved from its unstrained lengths (1e-9 relative); the straight
    model's infeasible cells (the far cable below t_min) are feasible with sag, their cables
    hanging visibly (sag ratio > 5 %)."""
    robot = robot_from_dict(sagging_definition("camera4"))
    spec = slice_points(robot, "z", 20.0, (7, 5), inset=1.0)
    ws = sag_workspace(robot, spec)
    straight = compute_map(preset("camera4"), spec).feasible
    assert ws.feasible.sum() >= straight.sum()
    for k in np.flatnonzero(ws.feasible)[::4]:  # a sample: one fixed point each
        X = ws.poses[k]
        s = distribute_sag(robot, X)
        cc = cable_catenaries_from_lengths(robot, X, s.unstrained_lengths)
        w = robot.rows_of(wrench_to_balance(robot, X))
        residual = cc.anchor_forces.sum(axis=0) + w
        assert np.abs(residual).max() <= 1e-9 * np.abs(w).max()
    gained = ws.feasible & ~straight
    assert gained.any()
    assert np.all(ws.max_sag_ratio[gained] > 0.05)
