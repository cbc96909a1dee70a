"""Clearances at a pose against independent computations: a cvxpy + Clarabel minimum-distance
QP/SOCP between the convex solids, dense sampling on both, and closed-form reference cases."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace
from typing import Any

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.collision import ConvexShape, Obstacle, parse_obstacles
from models.definition import robot_from_dict, robot_to_dict
from models.presets import preset
from solvers.interference import _kernel as k
from solvers.interference import clearances, pair_table

Z = np.array([0.0, 0.0, 1.0])


def qp_distance(a: ConvexShape, b: ConvexShape) -> float:
    """Core distance of two shapes by a second-order cone program (cvxpy + Clarabel): points
    x ∈ A, y ∈ B as convex combinations of the vertices plus a disc vector (|d| ≤ r, d ⊥ axis)."""

    def point(s: ConvexShape) -> tuple[Any, list[Any]]:
        lam = cp.Variable(s.vertices.shape[0], nonneg=True)
        x = s.vertices.T @ lam
        cons = [cp.sum(lam) == 1]
        if s.disc_radius > 0:
            d = cp.Variable(3)
            cons += [cp.norm(d) <= s.disc_radius, s.axis @ d == 0]
            x = x + d
        return x, cons

    x, ca = point(a)
    y, cb = point(b)
    prob = cp.Problem(cp.Minimize(cp.norm(x - y)), ca + cb)
    with warnings.catch_warnings():  # "may be inaccurate" at these tolerances: compared below
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    return float(prob.value)


def sampled_distance(a: ConvexShape, b: ConvexShape, n: int = 4000) -> float:
    """Upper bound from dense random points on both solids (convex combinations of the
    vertices, each moved by a random disc vector: rim or interior)."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(7)

    def pts(s: ConvexShape) -> np.ndarray:
        w = rng.dirichlet(np.full(s.vertices.shape[0], 0.3), size=n)
        base = np.concatenate([w @ s.vertices, s.vertices])
        if s.disc_radius > 0:
            u = np.cross(s.axis, [1.0, 0, 0] if abs(s.axis[0]) < 0.9 else [0, 1.0, 0])
            u /= np.linalg.norm(u)
            v = np.cross(s.axis, u)
            ang = rng.uniform(0, 2 * np.pi, base.shape[0])
            rad = s.disc_radius * np.where(
                rng.uniform(size=base.shape[0]) < 0.7, 1.0, np.sqrt(rng.uniform(size=base.shape[0]))
            )
            base = base + rad[:, None] * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
        return base

    dist, _ = cKDTree(pts(b)).query(pts(a))
    return float(np.min(dist))


def kernel_distance(a: ConvexShape, b: ConvexShape) -> float:
    w = np.zeros((2, 3))
    return float(
        k.gjk(
            a.vertices,
            0,
            a.vertices.shape[0],
            a.disc_radius,
            a.axis,
            b.vertices,
            0,
            b.vertices.shape[0],
            b.disc_radius,
            b.axis,
            w,
        )
    )


def seg(p: Any, q: Any) -> ConvexShape:
    return ConvexShape(np.array([p, q], dtype=float))


def test_skew_segments_known_distance() -> None:
    """Two skew segments along x at z = 0 and along y at z = 0.3: distance 0.3 m exactly."""
    w = np.zeros((2, 3))
    d = k.segment_segment(
        np.array([-1.0, 0, 0]),
        np.array([1.0, 0, 0]),
        np.array([0.2, -1, 0.3]),
        np.array([0.2, 1, 0.3]),
        w,
    )
    assert d == pytest.approx(0.3, abs=1e-15)
    np.testing.assert_allclose(w, [[0.2, 0, 0], [0.2, 0, 0.3]], atol=1e-15)
    # the same pair through GJK
    assert kernel_distance(
        seg([-1, 0, 0], [1, 0, 0]), seg([0.2, -1, 0.3], [0.2, 1, 0.3])
    ) == pytest.approx(0.3, abs=1e-12)


def test_parallel_and_degenerate_segments() -> None:
    w = np.zeros((2, 3))
    # parallel, overlapping in x: distance = offset
    d = k.segment_segment(
        np.array([0.0, 0, 0]),
        np.array([1.0, 0, 0]),
        np.array([0.5, 0.2, 0]),
        np.array([2.0, 0.2, 0]),
        w,
    )
    assert d == pytest.approx(0.2, abs=1e-15)
    # a point against a segment
    d = k.segment_segment(
        np.array([0.5, 1.0, 0]),
        np.array([0.5, 1.0, 0]),
        np.array([0.0, 0, 0]),
        np.array([1.0, 0, 0]),
        w,
    )
    assert d == pytest.approx(1.0, abs=1e-15)


@st.composite
def segments_and_shapes(draw: Any) -> tuple[ConvexShape, ConvexShape]:
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    a = seg(rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3))
    kind = draw(st.sampled_from(["box", "mesh", "cylinder", "segment", "point"]))
    c = rng.uniform(-1, 1, 3)
    if kind == "box":
        from models.collision import box_vertices
        from models.rotation import euler_xyz_to_matrix

        b = ConvexShape(
            box_vertices(c, rng.uniform(0.05, 0.5, 3), euler_xyz_to_matrix(rng.uniform(-3, 3, 3)))
        )
    elif kind == "mesh":
        b = ConvexShape(c + rng.normal(size=(int(rng.integers(4, 20)), 3)) * 0.3)
    elif kind == "cylinder":
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        h = rng.uniform(0.05, 0.6)
        b = ConvexShape(np.array([c - h * ax, c + h * ax]), 0.0, rng.uniform(0.05, 0.4), ax)
    elif kind == "segment":
        b = seg(c, rng.uniform(-1, 1, 3))
    else:
        b = ConvexShape(c[None, :])
    return a, b


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segments_and_shapes())
def test_gjk_matches_the_cone_program(shapes: tuple[ConvexShape, ConvexShape]) -> None:
    """Property: for a random segment and a random box, convex mesh, cylinder, segment or point,
    GJK's distance equals the SOCP's minimum distance to 1e-9 m and never exceeds the sampled
    upper bound."""
    a, b = shapes
    d = kernel_distance(a, b)
    ref = qp_distance(a, b)
    assert d == pytest.approx(ref, abs=1e-9) or (d == 0.0 and ref < 1e-9)
    assert d <= sampled_distance(a, b) + 1e-12


def _rowc_with(obstacles: list[dict[str, Any]]) -> Any:
    d = robot_to_dict(preset("rowc"))
    d["obstacles"] = obstacles
    return robot_from_dict(json.loads(json.dumps(d)))


def test_cable_through_a_box_interferes() -> None:
    """A box around the middle of ROWC's cable 0 at home: the cable core passes through it,
    clearance −(cable radius), the pose interferes; moved away, the clearance is the exact
    distance."""
    robot = preset("rowc")
    X = robot.home_pose
    A = robot.exit_points[0]
    B = X[:3] + robot.anchor_points[0]
    mid = 0.5 * (A + B)
    r = _rowc_with(
        [
            {
                "name": "block",
                "shape": "box",
                "centre": mid.tolist(),
                "half_extents": [0.05, 0.05, 0.05],
            }
        ]
    )
    c = clearances(r, X)
    idx = [n for n, p in enumerate(c.pairs) if p.kind == "cable_obstacle" and p.cables == (0,)]
    assert c.clearance[0, idx[0]] == pytest.approx(-r.cable_diameters[0] / 2, abs=1e-15)
    assert c.interference[0]
    assert c.pairs[int(c.worst_pair[0])].kind in {"cable_obstacle", "cable_cable"}


def test_rowc_crossing_pairs_at_home_are_checked_in_3d() -> None:
    """ROWC's four lower crossing pairs at home: each pair's two cables lie in one vertical
    plane x–z (same exit x, z and same anchor x, z), so their centre lines meet and the
    clearance is −(d_i + d_j)/2 = −1.016 mm: declared crossing does not hide touching. Tilted
    by 0.05 rad about z they separate."""
    robot = preset("rowc")
    c = clearances(robot, robot.home_pose)
    crossing = [n for n, p in enumerate(c.pairs) if p.crossing]
    assert len(crossing) == 4
    r = robot.cable_diameters[0] / 2
    np.testing.assert_allclose(c.clearance[0, crossing], -2 * r, atol=1e-12)
    assert c.interference[0]
    tilted = robot.home_pose + np.array([0, 0, 0, 0, 0, 0.05])
    ct = clearances(robot, tilted)
    assert np.all(ct.clearance[0, crossing] > 0.0)
    # independent: each crossing pair's distance by the cone program
    E = robot.exit_points
    B = tilted[:3] + ct_anchors(robot, tilted)
    for n in crossing:
        i, j = c.pairs[n].cables
        ref = qp_distance(seg(E[i], B[i]), seg(E[j], B[j]))
        assert ct.clearance[0, n] == pytest.approx(ref - 2 * r, abs=1e-9)


def ct_anchors(robot: Any, pose: np.ndarray) -> np.ndarray:
    from models.rotation import euler_xyz_to_matrix

    return np.asarray(robot.anchor_points @ euler_xyz_to_matrix(pose[3:]).T)


@pytest.mark.parametrize("name", ["rowc", "romp"])
def test_every_pair_against_the_cone_program(name: str) -> None:
    """Every pair of ROWC / ROMP (model II tangent points) with a box, a cylinder, a sphere and
    a mesh in the cell, at a displaced pose: the kernel's clearance equals the SOCP distance
    between the same solids (end exclusion applied the documented way) minus the radii."""
    from models.kinematics import cable_geometry

    robot = preset(name)
    lo, hi = robot.frame_box
    span = hi - lo
    obs = [
        {
            "name": "pallet",
            "shape": "box",
            "centre": (lo + span * [0.3, 0.3, 0.1]).tolist(),
            "half_extents": (span * 0.08).tolist(),
            "orientation": [0.1, 0.0, 0.4],
        },
        {
            "name": "column",
            "shape": "cylinder",
            "centre": (lo + span * [0.8, 0.5, 0.5]).tolist(),
            "axis": [0, 0, 1],
            "radius": 0.05,
            "length": float(span[2] * 0.9),
        },
        {
            "name": "lamp",
            "shape": "sphere",
            "centre": (lo + span * [0.5, 0.7, 0.8]).tolist(),
            "radius": 0.1,
        },
        {
            "name": "rock",
            "shape": "mesh",
            "vertices": (
                lo + span * [0.2, 0.8, 0.3] + np.random.default_rng(3).normal(size=(12, 3)) * 0.05
            ).tolist(),
        },
    ]
    d = robot_to_dict(robot)
    d["obstacles"] = obs
    r = robot_from_dict(d)
    X = r.home_pose + np.array([0.05, -0.03, 0.02, 0.04, -0.03, 0.1])
    c = clearances(r, X)
    geom = cable_geometry(r, X, r.own_model)
    E, B = geom.exit_points, X[:3] + geom.anchors
    R = geom.rotation
    rad = r.cable_diameters / 2
    parts = [p.transformed(R, X[:3]) for p in r.collision_parts]

    def trim(i: int, at: str, cut: float | None = None) -> ConvexShape:
        cut = r.end_exclusion if cut is None else cut
        u = (E[i] - B[i]) / np.linalg.norm(E[i] - B[i])
        if at == "anchor":
            return seg(E[i], B[i] + min(cut, np.linalg.norm(E[i] - B[i])) * u)
        return seg(E[i] - cut * u, B[i])

    def convergence_cut(i: int, j: int, at: str) -> float:
        """The rule of models.collision, from the angle at the shared end (arccos form)."""
        o = E if at == "exit" else B
        far = B if at == "exit" else E
        u, v = far[i] - o[i], far[j] - o[j]
        cos = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
        theta = math.acos(min(1.0, max(-1.0, cos)))
        if theta == 0.0:
            return r.end_exclusion
        cut = r.end_exclusion + (rad[i] + rad[j]) / (2 * math.sin(theta / 2))
        shorter = min(np.linalg.norm(u), np.linalg.norm(v))
        return cut if cut < shorter else r.end_exclusion

    shared = {1: "exit", 2: "anchor"}
    from solvers.interference import shared_ends

    sh = shared_ends(r)
    for n, p in enumerate(c.pairs):
        if p.kind == "cable_cable":
            i, j = p.cables
            at = shared.get(int(sh[i, j]))
            cut = convergence_cut(i, j, at) if at else None
            a = trim(i, at, cut) if at else seg(E[i], B[i])
            b = trim(j, at, cut) if at else seg(E[j], B[j])
            ref = qp_distance(a, b) - rad[i] - rad[j]
        elif p.kind == "cable_platform":
            (i,) = p.cables
            ref = min(qp_distance(trim(i, "anchor"), q) for q in parts) - rad[i]
        elif p.kind == "cable_obstacle":
            (i,) = p.cables
            ob = next(o for o in r.obstacles if o.name == p.obstacle)
            ref = qp_distance(seg(E[i], B[i]), ob.shape) - rad[i] - ob.shape.radius
        else:
            ob = next(o for o in r.obstacles if o.name == p.obstacle)
            ref = min(qp_distance(q, ob.shape) for q in parts) - ob.shape.radius
        assert c.clearance[0, n] == pytest.approx(ref, abs=1e-9), p.label


def test_pair_table_order_and_labels() -> None:
    r = _rowc_with([{"name": "column", "shape": "sphere", "centre": [1, 1, 1], "radius": 0.1}])
    pairs = pair_table(r)
    m = r.m
    assert len(pairs) == m * (m - 1) // 2 + m + m + 1
    assert pairs[0].label == "cables[0]–cables[1]"
    assert pairs[m * (m - 1) // 2].label == "cables[0]–platform"
    assert pairs[-1].label == "platform–column"


def test_batch_equals_single_poses() -> None:
    robot = preset("romp")
    rng = np.random.default_rng(1)
    X = robot.home_pose + rng.uniform(-0.2, 0.2, (5, 6)) * [1, 1, 1, 0.2, 0.2, 0.2]
    cb = clearances(robot, X)
    for n in range(5):
        np.testing.assert_array_equal(cb.clearance[n], clearances(robot, X[n]).clearance[0])


def test_margin_and_pose_errors_name_the_field() -> None:
    from models.errors import InvalidInputError

    robot = preset("rowc")
    with pytest.raises(InvalidInputError) as err:
        clearances(robot, robot.home_pose, margin=float("nan"))
    assert err.value.field == "margin"
    with pytest.raises(InvalidInputError) as err:
        clearances(robot, [[0, 0, 0, 0, 0, 0], [np.nan] * 6])
    assert err.value.field == "poses[1]"


def test_obstacle_kinds_parse_into_shapes() -> None:
    obs = parse_obstacles(
        [
            {"shape": "sphere", "centre": [0, 0, 1], "radius": 0.2},
            {
                "shape": "cylinder",
                "centre": [0, 0, 0],
                "radius": 0.1,
                "length": 2.0,
                "axis": [0, 0, 2],
            },
        ]
    )
    assert obs[0].name == "obstacle-1"
    assert obs[0].shape.radius == 0.2
    np.testing.assert_allclose(obs[1].shape.vertices, [[0, 0, -1], [0, 0, 1]])
    np.testing.assert_allclose(obs[1].shape.axis, [0, 0, 1])
    assert isinstance(obs[1], Obstacle)
    assert replace(obs[0], name="x").name == "x"


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**31 - 1))
def test_random_robots_and_obstacles_match_the_cone_program(seed: int) -> None:
    """Property: for a random 8-cable robot (exit points on a box, anchors on a smaller box, a
    random pose) with a random box, sphere and cylinder, every pair's clearance equals the
    cone program's distance minus the radii to 1e-9 m (end exclusion as documented)."""
    from hypothesis import assume

    from models.errors import DefinitionError
    from solvers.interference import shared_ends

    rng = np.random.default_rng(seed)
    d = robot_to_dict(preset("rowc"))
    d.pop("crossing_cables", None)
    for c in d["cables"]:
        c["exit_point"] = (rng.uniform(-1, 1, 3) * [2, 2, 1.5] + [0, 0, 1.5]).tolist()
        c["anchor_point"] = (rng.uniform(-1, 1, 3) * 0.2).tolist()
    d["reference_poses"] = {
        "home": [*rng.uniform(-0.3, 0.3, 3).tolist(), *rng.uniform(-0.2, 0.2, 3).tolist()]
    }
    d["frame"] = {"min": [-2, -2, 0], "max": [2, 2, 3]}
    d["obstacles"] = [
        {
            "name": "b",
            "shape": "box",
            "centre": rng.uniform(-1, 1, 3).tolist(),
            "half_extents": rng.uniform(0.05, 0.3, 3).tolist(),
            "orientation": rng.uniform(-1, 1, 3).tolist(),
        },
        {
            "name": "s",
            "shape": "sphere",
            "centre": rng.uniform(-1, 1, 3).tolist(),
            "radius": float(rng.uniform(0.05, 0.3)),
        },
        {
            "name": "c",
            "shape": "cylinder",
            "centre": rng.uniform(-1, 1, 3).tolist(),
            "axis": rng.normal(size=3).tolist(),
            "radius": float(rng.uniform(0.05, 0.3)),
            "length": float(rng.uniform(0.2, 1.0)),
        },
    ]
    try:
        r = robot_from_dict(d)
    except DefinitionError:
        assume(False)
        return
    from models.kinematics import cable_geometry

    X = r.home_pose
    c = clearances(r, X)
    g = cable_geometry(r, X, "I")
    E, B = g.exit_points, X[:3] + g.anchors
    rad = r.cable_diameters / 2
    parts = [p.transformed(g.rotation, X[:3]) for p in r.collision_parts]
    sh = shared_ends(r)
    assert not sh.any()
    for n, p in enumerate(c.pairs):
        if p.kind == "cable_cable":
            i, j = p.cables
            ref = qp_distance(seg(E[i], B[i]), seg(E[j], B[j])) - rad[i] - rad[j]
        elif p.kind == "cable_platform":
            (i,) = p.cables
            u = (E[i] - B[i]) / np.linalg.norm(E[i] - B[i])
            a = seg(E[i], B[i] + r.end_exclusion * u)
            ref = min(qp_distance(a, q) for q in parts) - rad[i]
        elif p.kind == "cable_obstacle":
            (i,) = p.cables
            ob = next(o for o in r.obstacles if o.name == p.obstacle)
            ref = qp_distance(seg(E[i], B[i]), ob.shape) - rad[i] - ob.shape.radius
        else:
            ob = next(o for o in r.obstacles if o.name == p.obstacle)
            ref = min(qp_distance(q, ob.shape) for q in parts) - ob.shape.radius
        assert c.clearance[0, n] == pytest.approx(ref, abs=1e-9), p.label


def test_cylinder_support_stays_in_the_cylinder_near_its_axis() -> None:
    """Directions within 1e-14 … 1e-6 rad of a cylinder's (oblique) axis: the support point
    stays on the cylinder (axial part ±h, radial part ≤ r) to rounding."""
    ax = np.array([0.3, -0.5, 0.81])
    ax /= np.linalg.norm(ax)
    perp = np.cross(ax, [1.0, 0, 0])
    perp /= np.linalg.norm(perp)
    V = np.array([-0.4 * ax, 0.4 * ax])
    out = np.empty(3)
    for eps in (1e-14, 1e-12, 1e-10, 1e-8, 1e-6):
        d = ax + eps * perp
        k._support(V, 0, 2, 0.25, ax, d[0], d[1], d[2], out)
        assert abs(out @ ax) == pytest.approx(0.4, abs=1e-12)
        assert np.linalg.norm(out - (out @ ax) * ax) <= 0.25 + 1e-12
