"""Compiled kernel (solvers.tension.kernel) == Python reference path."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.robot import Platform
from models.stiffness import stiffness_matrix
from solvers.tension import (
    DistributionContext,
    Method,
    Status,
    distribute,
    distribute_batch,
    warmup,
)
from solvers.tension.kernel import compiled
from solvers.tension.kernel.records import (
    O_CODE,
    R_BASIC,
    R_J1,
    R_J2,
    R_M,
    output_layout,
    robot_layout,
)
from tests.solvers.tension.tension_helpers import random_robot

# rerun under a generic compile target by the test command (scripts/test.sh)
pytestmark = pytest.mark.portable

FAST = [Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE]
SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warmup()


def both(robot, X, **kw):
    a = distribute(robot, X, context=DistributionContext(robot), **kw)
    b = distribute(robot, X, context=DistributionContext(robot, use_kernel=False), **kw)
    lo = np.broadcast_to(kw.get("t_min", robot.t_min), (robot.m,))
    hi = np.broadcast_to(kw.get("t_max", robot.t_max), (robot.m,))
    assert_active(a, lo, hi)
    return a, b


def assert_active(a, lo, hi):
    """Each corner's labels name bounds active there (when more than two bounds meet at a
    corner, which two label it is decided by rounding, so labels are not compared directly)."""
    poly = a.details.get("polygon")
    if poly is None or poly.kind != "polygon":
        return  # segment / point labels carry no meaning
    tol = 1e-7 * (1.0 + float(np.max(hi)))
    for tv, labels in zip(poly.tensions, poly.active):
        for c in labels:
            if c >= 0:
                assert abs(tv[c] - lo[c]) <= tol
            elif c != ~compiled.BOX_LABEL:
                assert abs(tv[~c] - hi[~c]) <= tol


def assert_same(a, b):
    """Kernel result a equals reference result b (to rounding)."""
    assert a.status is b.status, (a.status, b.status, a.message, b.message)
    assert a.action == b.action
    assert set(a.details) == set(b.details)
    scale = 1.0 + float(np.abs(b.tensions).max())
    wscale = 1.0 + float(np.abs(b.wrench).max())
    np.testing.assert_allclose(a.wrench, b.wrench, rtol=0, atol=1e-12 * wscale)
    np.testing.assert_allclose(a.tensions, b.tensions, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(a.motor_torques, b.motor_torques, rtol=0, atol=1e-8 * scale)
    assert abs(a.margin_min - b.margin_min) <= 1e-8 * scale
    assert abs(a.margin_max - b.margin_max) <= 1e-8 * scale
    assert a.scaled_residual <= 1e-12 or b.status not in (Status.FEASIBLE, Status.DEGENERATE)
    pa, pb = a.details.get("polygon"), b.details.get("polygon")
    if pb is not None:
        assert pa.kind == pb.kind
        assert pa.vertices.shape == pb.vertices.shape
        if pb.kind != "empty":
            np.testing.assert_allclose(pa.vertices, pb.vertices, rtol=0, atol=1e-8 * scale)
            np.testing.assert_allclose(pa.tensions, pb.tensions, rtol=0, atol=1e-8 * scale)
            np.testing.assert_allclose(
                pa.barycenter_tensions, pb.barycenter_tensions, rtol=0, atol=1e-8 * scale
            )
            assert abs(pa.area - pb.area) <= 1e-9 * max(1.0, pb.area)
    for key in ("displacement", "bm_displacement", "so_displacement"):
        if key in b.details:
            assert abs(a.details[key] - b.details[key]) <= 1e-7 * abs(b.details[key]), key
    for key in ("so_evaluations", "so_form", "nu"):
        if key in b.details:
            assert a.details[key] == b.details[key]


poses_rowc = st.tuples(
    st.floats(0.5, 2.5),
    st.floats(0.1, 0.6),
    st.floats(0.45, 1.4),
    st.floats(-0.1, 0.1),
    st.floats(-0.1, 0.1),
    st.floats(-0.1, 0.1),
)
wrenches = st.lists(st.floats(-60.0, 60.0), min_size=6, max_size=6)
directions = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).filter(
    lambda v: float(np.linalg.norm(v)) > 0.1
)


@SETTINGS
@given(
    X=poses_rowc,
    we=wrenches,
    meth=st.sampled_from(FAST),
    nu=st.floats(0.0, 0.95),
    direction=directions,
)
def test_kernel_matches_reference_rowc(rowc, X, we, meth, nu, direction):
    we = np.array(we) * np.array([1, 1, 1, 0.05, 0.05, 0.05])
    a, b = both(
        rowc, np.array(X), external_wrench=we, method=meth, nu=nu, direction=tuple(direction)
    )
    assert_same(a, b)


@SETTINGS
@given(
    y=st.floats(-1.4, 1.4),
    z=st.floats(0.6, 1.6),
    phi=st.floats(-0.08, 0.08),
    meth=st.sampled_from(FAST),
    model=st.sampled_from(["I", "II"]),
)
def test_kernel_matches_reference_romp(romp, y, z, phi, meth, model):
    X = np.array([0.2 * y, y, z, phi, -phi, 2 * phi])
    a, b = both(romp, X, method=meth, nu=0.5, model=model)
    assert_same(a, b)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), meth=st.sampled_from(FAST), we=wrenches)
def test_kernel_matches_reference_random_robots(seed, meth, we):
    robot = random_robot(seed)
    X = robot.home_pose + np.random.default_rng(seed).normal(0, 0.05, 6)
    a, b = both(robot, X, external_wrench=np.array(we) * 0.5, method=meth, nu=0.3)
    assert_same(a, b)


@pytest.mark.parametrize("meth", FAST)
def test_wrench_inputs(rowc, meth):
    """Gravity added in the kernel, controller force, dynamic term and a given wrench."""
    p = rowc.platform
    robot = rowc.with_platform(Platform(p.mass, np.array([0.01, 0.02, -0.03]), p.inertia, p.box))
    X = np.array([1.2, 0.3, 0.7, 0.02, -0.03, 0.05])
    cases = [
        dict(external_wrench=[1.0, 20.0, -3.0, 0.1, 0.2, -0.1]),
        dict(controller_force=[2.0, -1.0, 4.0, 0.05, 0.0, 0.1]),
        dict(
            external_wrench=[0, 10.0, 0, 0, 0, 0],
            twist=[0.1, 0.2, 0, 0, 0, 0.3],
            acceleration=[0.5, 0, -0.2, 0, 0.1, 0],
            controller_force=[1, 1, 1, 0, 0, 0],
        ),
        dict(wrench=[3.0, -25.0, -120.0, 1.0, -2.0, 0.5]),
    ]
    for kw in cases:
        a, b = both(robot, X, method=meth, nu=0.5, **kw)
        assert_same(a, b)


@pytest.mark.parametrize("meth", FAST)
def test_empty_polygon(rowc, meth):
    X = np.array([1.5, 0.35, 1.2, 0, 0, 0])
    a, b = both(rowc, X, external_wrench=[0, 95.0, 0, 0, 0, 0], method=meth)
    assert a.status is Status.INFEASIBLE
    assert a.action == "emergency_stop"
    assert a.details["polygon"].kind == "empty"
    assert_same(a, b)


@pytest.mark.parametrize("meth", FAST)
def test_degenerate_polygons(rowc, meth):
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    ref = distribute(rowc, X, method="barycenter")
    poly = ref.details["polygon"]
    fp = DistributionContext(rowc).free_pair()
    assert fp is not None
    (j1, _), basic = fp
    i = int(basic[0])
    kinds = set()
    # basic cable bound at the polygon's extreme: collapses to an edge or a corner
    lo = np.array(rowc.t_min, dtype=float)
    hi = np.array(rowc.t_max, dtype=float)
    lo[i] = float(poly.tensions[:, i].max())
    a, b = both(rowc, X, method=meth, t_min=lo, t_max=hi)
    assert_same(a, b)
    kinds.add(a.details["polygon"].kind)
    # free cable with t_min = t_max: the box is a segment
    lo = np.array(rowc.t_min, dtype=float)
    hi = np.array(rowc.t_max, dtype=float)
    lo[j1] = hi[j1] = float(ref.tensions[j1])
    a, b = both(rowc, X, method=meth, t_min=lo, t_max=hi)
    assert_same(a, b)
    kinds.add(a.details["polygon"].kind)
    assert kinds & {"segment", "point"}


def test_fallback_on_singular_partition():
    """A singular W_B (two equal basic columns) returns FALLBACK (the reference decides)."""
    m = 8
    rng = np.random.default_rng(0)
    W = rng.normal(size=(6, m))
    W[:, 3] = W[:, 2]
    robot = np.zeros(robot_layout(m).size)
    robot[R_M], robot[R_J1], robot[R_J2] = m, 0, 1
    robot[R_BASIC : R_BASIC + 6] = [2, 3, 4, 5, 6, 7]
    out = np.empty(output_layout(m).size)
    code = compiled.core(
        W,
        np.ones(m),
        np.zeros((m, 3)),
        np.zeros(6),
        np.ones(m),
        np.zeros(1),
        False,
        np.zeros((6, 6)),
        robot,
        np.array([np.zeros(m), np.ones(m)]),
        np.ones((2, 6)),
        compiled.MODE_BM,
        0.0,
        0,
        out,
    )
    assert code == compiled.FALLBACK == out[O_CODE]


@pytest.mark.parametrize("model", ["I", "II"])
def test_kernel_stiffness_includes_gravity_term(romp, model):
    """Offset CoM: the displacement equals dᵀ K⁻¹ δw with K from models.stiffness (K_g on)."""
    p = romp.platform
    robot = romp.with_platform(Platform(p.mass, np.array([0.05, -0.04, -0.1]), p.inertia, p.box))
    X = np.array([0.1, 0.3, 1.1, 0.03, -0.02, 0.05])
    direction = (0.3, 1.0, 0.0, 0.0, 0.0, 0.2)
    for meth in (Method.SOTDA_CORNERS, Method.INTERMEDIATE):
        a, b = both(robot, X, method=meth, nu=0.4, model=model, direction=direction)
        assert_same(a, b)
        S = stiffness_matrix(robot, X, a.tensions, model)  # type: ignore[arg-type]
        assert np.abs(S.K_g).max() > 0
        dw = np.array(direction)
        ref = float(np.linalg.solve(S.K, dw) @ (dw / np.linalg.norm(dw)))
        assert abs(a.details["displacement"] - ref) <= 1e-6 * abs(ref)


def test_rate_limited_context_matches_reference(rowc):
    """Continuity (max_step / max_deviation) through the kernel equals the reference path."""
    ca = DistributionContext(rowc, max_step=1.0, max_deviation=20.0)
    cb = DistributionContext(rowc, max_step=1.0, max_deviation=20.0, use_kernel=False)
    X = np.array([1.5, 0.35, 0.59, 0, 0, 0])
    for k in range(40):
        ang = np.pi * k / 39
        direction = (float(np.cos(ang)), float(np.sin(ang)), 0.0, 0.0, 0.0, 0.0)
        a = distribute(
            rowc,
            X,
            external_wrench=[0, 30, 0, 0, 0, 0],
            method="intermediate",
            nu=0.8,
            direction=direction,
            context=ca,
        )
        b = distribute(
            rowc,
            X,
            external_wrench=[0, 30, 0, 0, 0, 0],
            method="intermediate",
            nu=0.8,
            direction=direction,
            context=cb,
        )
        assert_same(a, b)
        if "continuity" in b.details:
            for key, v in b.details["continuity"].items():
                assert abs(a.details["continuity"][key] - v) <= 1e-7 * max(1.0, abs(v))


@pytest.mark.parametrize("meth", FAST)
def test_batch_matches_single_and_reference(rowc, meth):
    rng = np.random.default_rng(3)
    n = 200
    X = np.zeros((n, 6))
    X[:, 0] = rng.uniform(0.5, 2.5, n)
    X[:, 1] = rng.uniform(0.1, 0.6, n)
    X[:, 2] = rng.uniform(0.45, 1.4, n)
    X[:, 3:] = rng.uniform(-0.1, 0.1, (n, 3))
    we = [0.0, 70.0, 0.0, 0.0, 0.0, 0.0]  # some poses infeasible
    kb = distribute_batch(rowc, X, external_wrench=we, method=meth, nu=0.5)
    kp = distribute_batch(rowc, X, external_wrench=we, method=meth, nu=0.5, parallel=True)
    rb = distribute_batch(rowc, X, external_wrench=we, method=meth, nu=0.5, use_kernel=False)
    assert list(kb.status) == list(rb.status) == list(kp.status)
    assert {Status.INFEASIBLE, Status.FEASIBLE} <= set(kb.status)
    ok = np.array([s is not Status.INFEASIBLE for s in kb.status])
    np.testing.assert_array_equal(kb.tensions, kp.tensions)
    np.testing.assert_allclose(kb.tensions[ok], rb.tensions[ok], rtol=0, atol=1e-8)
    ctx = DistributionContext(rowc)
    for i in range(0, n, 17):
        d = distribute(rowc, X[i], external_wrench=we, method=meth, nu=0.5, context=ctx)
        assert d.status is kb.status[i]
        np.testing.assert_allclose(d.tensions, kb.tensions[i], rtol=0, atol=1e-9)


def test_warmup_reports_times():
    times = warmup()
    assert {"cycle_point", "cycle_pulleys", "batch_serial"} <= set(times)
    assert all(v >= 0 for v in times.values())


def test_corner_solves_at_once_equal_one_at_a_time_and_numpy():
    """``displacements`` (the corners' 6×6 solves side by side, ``solve_lanes``) gives the
    bits of ``displacement`` per corner, NaN for a singular K(λ), and agrees with numpy's
    solve; systems that need row swaps (this random K) are solved alone, with the same bits.
    Corner counts n + 1 = 8, 7, 6, 2: whole blocks of four, a last block of three
    (``solve_lanes3``), of two and of one padded."""
    rng = np.random.default_rng(3)
    K = rng.normal(size=108) + np.concatenate([np.eye(6).ravel() * 8.0, np.zeros(72)])
    xs, ys = rng.normal(size=20) * 0.3, rng.normal(size=20) * 0.3
    probe = rng.normal(size=6)
    d = probe / np.linalg.norm(probe)
    for n in (7, 6, 5, 1):
        f = np.full(n + 2, -1.0)
        lanes = np.empty(compiled.LANE_SCRATCH)
        compiled.displacements(K, xs, ys, n, 0.1, -0.2, probe, d, lanes, f)
        assert f[n + 1] == -1.0  # nothing written past the barycenter's
        for k in range(n + 1):
            l1, l2 = (xs[k], ys[k]) if k < n else (0.1, -0.2)
            one = compiled.displacement(K, l1, l2, probe, d, np.empty(36), np.empty(6))
            assert f[k] == one  # the same operations in the same order
            Kl = (K[:36] + l1 * K[36:72] + l2 * K[72:]).reshape(6, 6)
            assert f[k] == pytest.approx(d @ np.linalg.solve(Kl, probe), rel=1e-10)
    Ks = np.zeros(108)  # K(λ) = 0: singular at every λ
    compiled.displacements(
        Ks, xs, ys, 2, 0.0, 0.0, probe, d, np.empty(compiled.LANE_SCRATCH), f[:3]
    )
    assert np.isnan(f[:3]).all()


def test_side_by_side_solves_flag_the_systems_that_need_row_swaps():
    """``solve_lanes`` flags a lane where partial pivoting would swap rows and gives the bits
    of ``displacement`` in the other lanes (a diagonally dominant K(λ) needs no swap)."""
    rng = np.random.default_rng(5)
    K = rng.normal(size=108) * 0.1
    K[:36] += np.eye(6).ravel() * 10.0
    K[36 + 6] = 50.0  # K1[1, 0]: at λ1 = 1 row 1 has the larger entry of column 0
    probe = rng.normal(size=6)
    d = probe / np.linalg.norm(probe)
    a = np.zeros(compiled.LANE_SCRATCH)
    lam = [(0.0, 0.0), (1.0, 0.0), (0.01, 0.2), (-0.05, 0.1)]
    for q, (l1, l2) in enumerate(lam):
        a[compiled._L1 + q], a[compiled._L2 + q] = l1, l2
    compiled.solve_lanes(K, probe, d, a)
    flags = a[compiled._FLAGS : compiled._FLAGS + compiled.LANES]
    assert list(flags) == [0.0, 1.0, 0.0, 0.0]
    for q, (l1, l2) in enumerate(lam):
        if flags[q] == 0.0:
            one = compiled.displacement(K, l1, l2, probe, d, np.empty(36), np.empty(6))
            assert a[compiled._F + q] == one
    # three lanes: the same flags and bits in the first three, the fourth flagged and NaN
    b = np.zeros(compiled.LANE_SCRATCH)
    b[compiled._L1 : compiled._L1 + 4] = a[compiled._L1 : compiled._L1 + 4]
    b[compiled._L2 : compiled._L2 + 4] = a[compiled._L2 : compiled._L2 + 4]
    compiled.solve_lanes3(K, probe, d, b)
    assert list(b[compiled._FLAGS : compiled._FLAGS + compiled.LANES]) == [0.0, 1.0, 0.0, 1.0]
    assert b[compiled._F] == a[compiled._F]
    assert b[compiled._F + 2] == a[compiled._F + 2]
    assert np.isnan(b[compiled._F + 3])


@pytest.mark.parametrize("case", ["pulleys", "one without pulley", "anchor at the sheave"])
def test_branch_free_pulley_columns_equal_the_scalar_form(romp, case):
    """``pulley_directions`` (the finite differences' W) gives the bits of ``pulley_columns``
    and its verdict, including the cases its branch-free loop hands to the scalar form."""
    A = np.array(romp.exit_points, dtype=float)
    axis = np.array(romp.pulley_axis, dtype=float)
    radius = np.array(romp.pulley_radius, dtype=float)
    P = np.empty((romp.m, 3))
    compiled.rotate_anchors(
        compiled.rotation(0.05, -0.03, 0.1), np.array(romp.anchor_points, dtype=float), P
    )
    x, y, z = 0.1, 0.3, 1.1
    if case == "one without pulley":
        radius[2] = 0.0
    elif case == "anchor at the sheave":  # B at exit point 0: the free length is ~0
        x, y, z = A[0] - P[0]
    ext = compiled.exit_extent(A)
    W1, W2 = np.full((6, romp.m), 7.0), np.full((6, romp.m), 7.0)
    ok1 = compiled.pulley_directions(x, y, z, P, A, axis, radius, ext, W1)
    ok2 = compiled.pulley_columns(x, y, z, P, A, axis, radius, ext, W2, np.empty(romp.m), False)
    assert ok1 == ok2 == (case != "anchor at the sheave")
    if ok1:
        assert np.array_equal(W1, W2)
