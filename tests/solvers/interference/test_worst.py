"""The branch-and-bound worst clearance (``worst_clearance``, the map's clear layer) against
``clearances()`` pose by pose: the same verdicts, the same exact worst value and pair where it
is exact, a lower bound elsewhere; on random robots, platforms, obstacles and poses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.collision import ConvexShape, Obstacle, box_vertices, hull_vertices
from models.definition import robot_from_dict, robot_to_dict
from models.errors import InvalidInputError
from models.presets import preset
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix
from solvers.interference import clearances, worst_clearance
from solvers.interference.maps import interference_map
from solvers.workspace import slice_points

#: values agree to the reference tests' 1e-9 m: polytope pairs and the compiled geometry to
#: rounding, a cylinder's disc to GJK's convergence from another start vertex
TOL = 1e-9


def _obstacles(robot: Robot, rng: np.random.Generator, n: int) -> tuple[Obstacle, ...]:
    """n obstacles of every kind, each near a point of a cable at a pose near home (so that
    some touch, some nearly do, most do not)."""
    X = robot.home_pose
    R = euler_xyz_to_matrix(X[3:])
    out = []
    for k in range(n):
        i = int(rng.integers(robot.m))
        B = X[:3] + R @ robot.anchor_points[i]
        c = B + rng.uniform(0.05, 0.95) * (robot.exit_points[i] - B)
        c = c + rng.normal(size=3) * rng.choice([0.003, 0.02, 0.2])
        s = float(rng.uniform(0.005, 0.08))
        kind = ("box", "cylinder", "sphere", "mesh")[k % 4]
        if kind == "box":
            shape = ConvexShape(
                box_vertices(
                    c, rng.uniform(0.3, 1.0, 3) * s, euler_xyz_to_matrix(rng.normal(size=3))
                )
            )
        elif kind == "cylinder":
            ax = rng.normal(size=3)
            ax /= np.linalg.norm(ax)
            shape = ConvexShape(np.stack([c - s * ax, c + s * ax]), 0.0, 0.5 * s, ax)
        elif kind == "sphere":
            shape = ConvexShape(c[None, :], s)
        else:
            shape = ConvexShape(hull_vertices(c + rng.normal(size=(12, 3)) * s, "test"))
        out.append(Obstacle(f"o{k}", kind, shape, {}))
    return tuple(out)


def _robot(name: str, rng: np.random.Generator, n_obstacles: int, parts: bool) -> Robot:
    base = preset(name)
    if parts:  # a platform of two convex parts (a box and the anchors' hull shrunk)
        d = robot_to_dict(base)
        a = np.asarray(base.anchor_points)
        half = 0.5 * (a.max(axis=0) - a.min(axis=0))
        d["platform"]["collision"] = {
            "shape": "parts",
            "parts": [
                box_vertices(np.zeros(3), 0.6 * half).tolist(),
                (0.8 * a + rng.normal(size=a.shape) * 0.01).tolist(),
            ],
        }
        base = robot_from_dict(d)
    return replace(base, obstacles=_obstacles(base, rng, n_obstacles))


def _poses(robot: Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = robot.frame_box
    X = np.tile(robot.home_pose, (n, 1))
    X[:, :3] += rng.uniform(-0.15, 0.15, (n, 3)) * (hi - lo)
    X[:, 3:] += rng.uniform(-0.1, 0.1, (n, 3))
    return X


def _check(robot: Robot, X: np.ndarray, margin: float) -> None:
    ref = clearances(robot, X, margin=margin)
    exact = ref.worst
    near = np.abs(exact - margin) < 2 * TOL  # a verdict within rounding of the margin: not compared
    # far = inf: the exact worst clearance and its pair everywhere
    w = worst_clearance(robot, X, margin=margin)
    np.testing.assert_allclose(w.worst, exact, rtol=0, atol=TOL)
    ties = np.isclose(
        ref.clearance[np.arange(X.shape[0]), w.pair], exact, rtol=0, atol=TOL
    )  # the pair found has the worst value (ties: any of them)
    assert ties.all()
    np.testing.assert_array_equal(w.interference[~near], ref.interference[~near])
    # far = margin (maps): exact below the margin, a lower bound above, the same verdicts
    f = worst_clearance(robot, X, margin=margin, far=margin)
    np.testing.assert_array_equal(f.interference[~near], ref.interference[~near])
    below = exact < margin - 2 * TOL
    np.testing.assert_allclose(f.worst[below], exact[below], rtol=0, atol=TOL)
    np.testing.assert_array_equal(f.pair[below], w.pair[below])
    assert np.all(f.worst <= exact + TOL)
    # verdict only: the same verdicts, a lower bound everywhere
    v = worst_clearance(robot, X, margin=margin, far=margin, verdict_only=True)
    np.testing.assert_array_equal(v.interference[~near], ref.interference[~near])
    assert np.all(v.worst <= exact + TOL)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    name=st.sampled_from(["romp", "rowc"]),
    n_obstacles=st.integers(0, 7),
    parts=st.booleans(),
    margin=st.sampled_from([0.0, 0.001, 0.01, -0.0005]),
)
def test_worst_clearance_equals_clearances_pose_by_pose(
    seed: int, name: str, n_obstacles: int, parts: bool, margin: float
) -> None:
    rng = np.random.default_rng(seed)
    robot = _robot(name, rng, n_obstacles, parts)
    _check(robot, _poses(robot, rng, 40), margin)


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_map_layer_equals_clearances_on_a_grid(name: str) -> None:
    """The map's clear layer (one compiled call) on a slice with obstacles: the same verdicts
    as clearances() and, below the margin, the same worst values."""
    rng = np.random.default_rng(3)
    robot = _robot(name, rng, 6, parts=False)
    spec = slice_points(robot, "z", float(robot.home_pose[2]), (15, 15))
    for verdict_only in (False, True):
        wmap, layers = interference_map(
            robot, spec, margin=0.002, executor="serial", verdict_only=verdict_only
        )
        X = np.zeros((wmap.points.shape[0], 6))
        X[:, :3] = wmap.points
        ref = clearances(robot, X, margin=0.002)
        np.testing.assert_array_equal(layers.clear, ~ref.interference)
        assert np.all(layers.worst <= ref.worst + TOL)
        if not verdict_only:
            below = ref.worst < 0.002
            np.testing.assert_allclose(layers.worst[below], ref.worst[below], rtol=0, atol=TOL)
        assert layers.exact is not verdict_only


def test_anchor_on_a_swivel_axis_goes_to_the_reference_path() -> None:
    """A model-II pose with an anchor on its exit's swivel axis is left to clearances() (the
    kernel does not reproduce numpy's fallback direction there): the same answer, or the same
    refusal."""
    robot = preset("romp")
    X = np.tile(robot.home_pose, (3, 1))
    X[1, :3] = robot.exit_points[0] - robot.anchor_points[0] - 0.5 * robot.pulley_axis[0]
    X[1, 3:] = 0.0
    try:
        ref = clearances(robot, X)
    except InvalidInputError:
        with pytest.raises(InvalidInputError, match="undefined"):
            worst_clearance(robot, X)
    else:
        w = worst_clearance(robot, X)
        np.testing.assert_allclose(w.worst, ref.worst, rtol=0, atol=TOL)
        np.testing.assert_array_equal(w.pair, ref.worst_pair)


def test_bad_arguments_name_their_field() -> None:
    robot = preset("rowc")
    with pytest.raises(InvalidInputError) as e:
        worst_clearance(robot, robot.home_pose, margin=float("nan"))
    assert e.value.field == "margin"
    with pytest.raises(InvalidInputError) as e:
        worst_clearance(robot, [0.0, 1.0], name="pose")
    assert str(e.value.field).startswith("pose")
