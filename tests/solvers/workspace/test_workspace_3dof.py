"""Workspace maps of 3-DoF robots: planar4 over its x–y plane (and a set of
platform angles θ), camera4 over its 3-D frame. Margins are checked against clarabel's LP on
a W built in the test; poses off a planar robot's plane are refused."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.workspace import compute_map, grid_points, slice_points
from tests.robots_testlib import planar_wrench_matrix


def lp_margin(W: np.ndarray, bs: list[np.ndarray], lo, hi) -> float:
    """max s : W t_v = b_v, lo + s ≤ t_v ≤ hi − s for every wrench b_v (clarabel)."""
    s = cp.Variable()
    cons = []
    for b in bs:
        t = cp.Variable(W.shape[1])
        cons += [W @ t == b, t >= lo + s, t <= hi - s]
    prob = cp.Problem(cp.Maximize(s), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(s.value) if prob.status == cp.OPTIMAL else -np.inf


@pytest.fixture(scope="module")
def planar4():
    return preset("planar4")


def test_planar_slice_matches_lp(planar4) -> None:
    """x–y slice at θ = 0 and θ = 0.05 rad with an in-plane wrench box (fx ±5 N, mz ±0.1 N·m):
    the map's margins equal the vertex LP; the box's fz (the table's) changes nothing."""
    spec = slice_points(planar4, "z", None, (8, 6))
    ebox = (np.array([-5.0, 0, -50, 0, 0, -0.1]), np.array([5.0, 0, 50, 0, 0, 0.1]))
    wmap = compute_map(
        planar4,
        spec,
        orientations=[[0, 0, 0], [0, 0, 0.05]],
        orientation_mode="all",
        external_wrench_box=ebox,
        executor="serial",
    )
    assert wmap.per_orientation_margin is not None
    verts = [np.array([fx, 0.0, mz]) for fx in (-5.0, 5.0) for mz in (-0.1, 0.1)]
    lo, hi = np.asarray(planar4.t_min), np.asarray(planar4.t_max)
    for k, theta in enumerate((0.0, 0.05)):
        for i in range(0, spec.n, 5):
            q = np.array([*spec.points[i, :2], theta])
            ref = lp_margin(planar_wrench_matrix(planar4, q), [-v for v in verts], lo, hi)
            got = wmap.per_orientation_margin[k, i]
            if np.isfinite(ref):
                assert got == pytest.approx(ref, abs=1e-5)
            else:
                assert got < 0
    assert 0.0 < wmap.feasible_fraction < 1.0
    assert wmap.feasible_area == pytest.approx(wmap.feasible.sum() * spec.cell_area)


def test_planar_default_grid_is_the_plane(planar4) -> None:
    """The frame of planar4 is flat in z: its default grid is a grid of the plane."""
    spec = grid_points(planar4, (6, 5, 1))
    assert np.all(spec.points[:, 2] == planar4.plane_height)
    assert compute_map(planar4, spec, executor="serial").feasible.any()


@pytest.mark.parametrize("orientation", [[0.1, 0, 0], [0, -0.1, 0]])
def test_planar_maps_refuse_off_plane_orientations(planar4, orientation) -> None:
    spec = slice_points(planar4, "z", None, (3, 3))
    with pytest.raises(InvalidInputError, match="off the plane") as err:
        compute_map(planar4, spec, orientations=[orientation], executor="serial")
    assert err.value.field == "orientations"
    with pytest.raises(InvalidInputError) as err:
        compute_map(planar4, np.array([[0.0, 0.0, 0.3]]), executor="serial")
    assert err.value.field == "points"


def test_camera4_grid_matches_lp() -> None:
    """camera4 (20 kg point mass): margins on a coarse 3-D grid equal clarabel's LP for the
    weight, and a cable failure leaves 3 cables for 3 DoF (a smaller workspace)."""
    cam = preset("camera4")
    spec = grid_points(cam, (5, 4, 4))
    wmap = compute_map(cam, spec, executor="serial")
    lo, hi = np.asarray(cam.t_min), np.asarray(cam.t_max)
    for i in range(0, spec.n, 7):
        p = spec.points[i]
        vec = np.asarray(cam.exit_points) - p
        W = (vec / np.linalg.norm(vec, axis=1, keepdims=True)).T
        ref = lp_margin(W, [np.array([0.0, 0.0, 20.0 * 9.81])], lo, hi)
        if np.isfinite(ref):
            assert wmap.margin[i] == pytest.approx(ref, abs=1e-5)
        else:
            assert wmap.margin[i] < 0
    failed = compute_map(cam, spec, remove_cable=0, executor="serial")
    assert failed.feasible.sum() < wmap.feasible.sum()
