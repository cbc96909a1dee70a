"""Vectorised margins equal a per-pose LP (cvxpy + Clarabel): presets and random robots."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.kinematics import wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from solvers.workspace import compute_map, grid_points
from solvers.workspace.feasibility import lp_margin, pose_margins, wrench_margins
from tests.solvers.workspace.workspace_testlib import random_robot, reference_margins

BAND = 1e-3  # [N] points this close to the boundary may differ in the boolean map


def _random_poses(robot, n, seed, tilt=0.1):
    rng = np.random.default_rng(seed)
    lo, hi = robot.frame_box
    return np.hstack([rng.uniform(lo, hi, (n, 3)), rng.normal(0.0, tilt, (n, 3))])


def _compare(robot, poses, **kw):
    got = pose_margins(robot, poses, **kw).margin
    ref = reference_margins(robot, poses, **kw)
    both_inf = np.isinf(got) & np.isinf(ref) & (np.sign(got) == np.sign(ref))
    capped = (ref >= 0.999e6) & (got >= 0.999e6)  # wrench-closure reference is capped
    close = np.isclose(got, ref, rtol=1e-6, atol=1e-4 * robot.t_max.max())
    assert np.all(both_inf | capped | close), np.c_[got, ref][~(both_inf | capped | close)]
    far = np.abs(ref) > BAND
    assert np.array_equal((got >= 0)[far], (ref >= 0)[far])
    return got, ref


@pytest.mark.parametrize("name", ["romp", "rowc"])
@pytest.mark.parametrize("model", ["I", "II"])
def test_presets_match_lp(name, model):
    """Gravity only, random poses over the frame: margins equal the LP value."""
    robot = preset(name)
    got, _ = _compare(robot, _random_poses(robot, 60, seed=1), model=model)
    assert 0.05 < np.mean(got >= 0) < 0.95  # the sample straddles the boundary


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_grid_map_matches_lp(name):
    """The boolean map of a random-offset grid equals the per-pose LP check off the boundary."""
    robot = preset(name)
    spec = grid_points(robot, (5, 4, 4), inset=0.05)
    wmap = compute_map(robot, spec, executor="serial")
    ref = reference_margins(robot, np.hstack([spec.points, np.zeros((spec.n, 3))]))
    far = np.abs(ref) > BAND
    assert np.array_equal(wmap.feasible[far], (ref >= 0)[far])


def test_cable_removed_matches_lp():
    """Redundancy 1 (ROMP without cable 1) takes the general-r branch."""
    robot = preset("romp").without_cable(0)
    _compare(robot, _random_poses(robot, 40, seed=2))


def test_boxes_match_vertex_lp():
    """Wrench and acceleration boxes: closed form equals the LP over all box vertices."""
    robot = preset("rowc")
    wbox = (np.array([0, -30.0, 0, 0, 0, -2.0]), np.array([0, 30.0, 0, 0, 0, 2.0]))
    abox = (np.array([-0.5, 0, 0, 0, 0, 0]), np.array([0.5, 0, 0.2, 0, 0, 0]))
    _compare(
        robot, _random_poses(robot, 25, seed=3), external_wrench_box=wbox, acceleration_box=abox
    )


def test_wrench_closure_matches_lp():
    """t_max -> inf: +inf margins where the LP is unbounded, equal values elsewhere."""
    robot = preset("romp")
    got, _ = _compare(robot, _random_poses(robot, 30, seed=4), wrench_closure=True)
    robot = preset("rowc")
    got, _ = _compare(robot, _random_poses(robot, 30, seed=5), wrench_closure=True)
    assert np.isinf(got).any()
    jet = np.array([0, 30.0, 0, 0, 0, 0])
    _compare(
        robot,
        _random_poses(robot, 20, seed=9),
        wrench_closure=True,
        external_wrench_box=(-jet, jet),
    )
    # r = 1: the general one-sided candidates
    _compare(
        preset("romp").without_cable(3), _random_poses(robot, 20, seed=10), wrench_closure=True
    )


def test_point_mass_robot_matches_lp():
    """A 3-DoF (point-mass) robot: W is 3 x m, gravity and inertia reduce to the force rows."""
    from dataclasses import replace

    robot = replace(preset("romp"), dof=3, anchor_points=np.zeros((8, 3)))
    robot = robot.without_cable(7).without_cable(5).without_cable(3).without_cable(1)
    poses = _random_poses(robot, 40, seed=11, tilt=0.0)
    abox = (-np.ones(6), np.ones(6))
    got = pose_margins(robot, poses, acceleration_box=abox)
    assert not got.lp_mask.any()
    W = wrench_matrix(robot, poses)
    b = -gravity_wrench(robot, poses)[:, :3]
    G = np.broadcast_to(robot.platform.mass * np.eye(3), (40, 3, 3))
    ref = [lp_margin(W[k], b[k], robot.t_min, robot.t_max, G[k]) for k in range(40)]
    np.testing.assert_allclose(got.margin, ref, rtol=1e-7, atol=1e-6)


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.sampled_from([7, 8, 9]), suspended=st.booleans())
def test_random_robots_match_lp(seed, m, suspended):
    """Property: for random robots (r = 1, 2, 3) the vectorised margin is the LP optimum."""
    robot = random_robot(seed, m=m, suspended=suspended)
    robot = robot.with_platform(robot.platform.with_mass(float(5 + seed % 20)))
    _compare(robot, _random_poses(robot, 20, seed=seed, tilt=0.3))


def test_lp_fallback_for_degenerate_pose():
    """A rank-deficient W takes the per-pose LP: W t = b unsolvable gives −inf."""
    W = np.zeros((1, 6, 8))
    W[0, 0, :] = 1.0
    b = np.array([[10.0, 1.0, 0, 0, 0, 0]])
    res = wrench_margins(W, b, np.full(8, 1.0), np.full(8, 100.0))
    assert res.lp_mask.all()
    assert res.margin[0] == -np.inf
    W[0, 1, 2] = np.nan  # non-finite geometry (zero-length cable): infeasible, no exception
    assert wrench_margins(W, b, np.full(8, 1.0), np.full(8, 100.0)).margin[0] == -np.inf


def test_lp_margin_agrees_with_fast_path():
    """The scipy fallback and the vectorised path agree (both are used in production)."""
    robot = preset("romp")
    poses = _random_poses(robot, 30, seed=6)
    W = wrench_matrix(robot, poses)
    b = -gravity_wrench(robot, poses)
    fast = wrench_margins(W, b, robot.t_min, robot.t_max).margin
    slow = np.array([lp_margin(W[k], b[k], robot.t_min, robot.t_max) for k in range(30)])
    np.testing.assert_allclose(fast, slow, rtol=1e-7, atol=1e-6)


def test_qr_basis_fallback_equals_lu_path(monkeypatch):
    """Forcing the orthonormal (QR) basis for every pose gives the same margins as the LU basis."""
    import solvers.workspace.feasibility as feas

    robot = preset("romp")
    poses = _random_poses(robot, 200, seed=7)
    box = (np.array([-50.0, 0, -20, 0, 0, 0]), np.array([50.0, 0, 20, 5, 0, 0]))
    fast = pose_margins(robot, poses, external_wrench_box=box)
    monkeypatch.setattr(feas, "BASIS_GROWTH", 0.0)
    slow = pose_margins(robot, poses, external_wrench_box=box)
    assert not fast.lp_mask.any()
    assert not slow.lp_mask.any()
    np.testing.assert_allclose(fast.margin, slow.margin, rtol=1e-9, atol=1e-7)


def test_chunking_does_not_change_the_map():
    robot = preset("rowc")
    spec = grid_points(robot, (9, 3, 7))
    a = compute_map(robot, spec, chunk_size=7)
    b = compute_map(robot, spec, chunk_size=10_000)
    np.testing.assert_array_equal(a.margin, b.margin)


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_agrees_with_feasible_polygon(name):
    """Cross-check with the tension solver: margin >= 0 iff the feasible polygon is non-empty.

    Also: the barycenter distribution never keeps more uniform slack than the margin (the margin
    is the largest uniform slack over the whole polygon).
    """
    tension = pytest.importorskip("solvers.tension")
    robot = preset(name)
    poses = _random_poses(robot, 80, seed=8)
    got = pose_margins(robot, poses).margin
    W = wrench_matrix(robot, poses)
    w = gravity_wrench(robot, poses)
    for k in range(len(poses)):
        poly = tension.feasible_polygon(W[k], w[k], robot.t_min, robot.t_max)
        if abs(got[k]) > BAND:
            assert (poly.kind != "empty") == (got[k] >= 0), k
        if poly.kind != "empty":
            t = poly.barycenter_tensions
            slack = np.minimum(t - robot.t_min, robot.t_max - t).min()
            assert slack <= got[k] + 1e-6
