"""distribute(): every method, status and action semantics, verdicts against an LP (clarabel)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import wrench_matrix
from solvers.tension import Distribution, DistributionContext, Method, Status, distribute
from solvers.tension.reference import lp_margin, qp_reference
from solvers.tension.verdict import VERDICT_BAND
from tests.solvers.tension.tension_helpers import extended_robot, random_robot

WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
ALL = list(Method)
ANY_REDUNDANCY = [
    Method.QP_MIN_NORM,
    Method.QP_REFERENCE,
    Method.QP_STIFFNESS,
    Method.LP_FEASIBILITY,
]


def check_feasible(d: Distribution, robot, W=None, lo=None, hi=None):
    lo = robot.t_min if lo is None else lo
    hi = robot.t_max if hi is None else hi
    assert d.status in (Status.FEASIBLE, Status.DEGENERATE), d.message
    assert d.action == "none"
    assert d.scaled_residual <= 1e-9
    if W is not None:
        scale = 1.0 + np.abs(d.wrench).max() + np.abs(W).sum(axis=1).max() * d.tensions.max()
        assert np.abs(W @ d.tensions + d.wrench).max() <= 1e-9 * scale
    assert (d.tensions >= lo - 1e-9).all()
    assert (d.tensions <= hi + 1e-9).all()


@pytest.mark.parametrize("method", [m for m in ALL if m is not Method.PSEUDO_INVERSE])
def test_all_methods_feasible_rowc(rowc, method):
    d = distribute(rowc, rowc.home_pose, external_wrench=WATER, method=method, nu=0.5)
    check_feasible(d, rowc, wrench_matrix(rowc, rowc.home_pose))
    np.testing.assert_allclose(d.motor_torques, d.tensions * 0.04 / 5.0)


@pytest.mark.parametrize("method", ALL)
def test_all_methods_romp_model_ii(romp, method):
    d = distribute(romp, romp.home_pose, method=method, model="II", nu=0.9)
    check_feasible(d, romp, wrench_matrix(romp, romp.home_pose, "II"))


def test_pseudo_inverse_out_of_bounds_is_a_status(rowc):
    """Eq. 4.7 ignores the bounds: ROWC's pseudo-inverse goes negative; flagged, not clipped."""
    d = distribute(rowc, rowc.home_pose, external_wrench=WATER, method="pseudo_inverse")
    assert d.status is Status.OUT_OF_BOUNDS
    assert d.action == "emergency_stop"
    assert d.margin_min < 0
    assert d.scaled_residual <= 1e-12


def test_infeasible_is_status_not_exception(rowc):
    for method in ALL:
        d = distribute(rowc, rowc.home_pose, external_wrench=[0, 400, 0, 0, 0, 0], method=method)
        # smooth_slack answers within the bounds with its wrench error (threshold 0: stop)
        expected = Status.WRENCH_ERROR if method is Method.SMOOTH_SLACK else Status.INFEASIBLE
        assert d.status is expected, method
        assert d.action == "emergency_stop"


def test_polygon_methods_outside_redundancy_one_to_four_are_refused(rowc):
    """Redundancy 1 is served (a segment; ROWC without a cable cannot hold the platform at
    home: infeasible + stop); redundancy 0 and > 4 name the reason and the QP methods."""
    r7 = rowc.without_cable(7)
    for method in (Method.BARYCENTER, Method.SOTDA_CORNERS, Method.INTERMEDIATE):
        d = distribute(r7, r7.home_pose, method=method)
        assert d.status is Status.INFEASIBLE
        assert d.action == "emergency_stop"
    r6 = r7.without_cable(6)
    with pytest.raises(UnsupportedError, match="redundancy is 0") as e:
        distribute(r6, r6.home_pose, method="barycenter")
    assert e.value.field == "method"
    r11 = extended_robot(rowc, 11, 3, "user11")
    with pytest.raises(UnsupportedError, match="redundancy 5.*qp_min_norm") as e:
        distribute(r11, r11.home_pose, method="sotda_corners")
    assert e.value.field == "method"
    d = distribute(r7, r7.home_pose, method="qp_min_norm")
    assert d.status in (Status.FEASIBLE, Status.INFEASIBLE)


def test_bad_inputs(rowc, romp):
    with pytest.raises(UnsupportedError):
        distribute(rowc, rowc.home_pose, method="nonsense")
    with pytest.raises(InvalidInputError):
        distribute(rowc, rowc.home_pose, method="intermediate", nu=1.0)
    with pytest.raises(InvalidInputError):
        distribute(rowc, [0, 0, np.nan, 0, 0, 0])
    with pytest.raises(InvalidInputError):
        distribute(rowc, rowc.home_pose, context=DistributionContext(romp))


def test_wrench_composition(rowc):
    """Explicit wrench == gravity + external − controller force; dynamic term at rest is zero."""
    X = rowc.home_pose
    fc = np.array([1.0, -2.0, 3.0, 0.1, 0.0, -0.1])
    a = distribute(rowc, X, external_wrench=WATER, controller_force=fc)
    b = distribute(rowc, X, wrench=np.array(WATER) + [0, 0, -14 * 9.81, 0, 0, 0] - fc)
    np.testing.assert_allclose(a.tensions, b.tensions, atol=1e-9)
    c = distribute(
        rowc,
        X,
        external_wrench=WATER,
        controller_force=fc,
        twist=np.zeros(6),
        acceleration=np.zeros(6),
    )
    np.testing.assert_allclose(a.tensions, c.tensions, atol=1e-9)
    # accelerating upward needs more vertical force
    up = distribute(rowc, X, acceleration=[0, 0, 1.0, 0, 0, 0], method="qp_min_norm")
    rest = distribute(rowc, X, method="qp_min_norm")
    assert up.wrench[2] == pytest.approx(rest.wrench[2] - 14.0)


def test_qp_matches_clarabel(rowc, romp):
    """proxsuite (polished) and clarabel give the same QP optimum."""
    ctx = DistributionContext(romp)
    rng = np.random.default_rng(0)
    for _ in range(5):
        X = romp.home_pose + np.r_[rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.05, 0.05, 3)]
        for meth in (Method.QP_MIN_NORM, Method.QP_STIFFNESS):
            d = distribute(romp, X, method=meth, context=ctx)
            check_feasible(d, romp)
            W = wrench_matrix(romp, X)
            h = np.ones(8)
            if meth is Method.QP_STIFFNESS:
                from models.stiffness import cable_stiffness

                k = cable_stiffness(romp, X)
                h = k.mean() / k
            t, _ = qp_reference(W, d.wrench, romp.t_min, romp.t_max, h, np.zeros(8))
            np.testing.assert_allclose(d.tensions, t, atol=1e-3 * romp.t_max.max())


def _verdict_agrees(robot, X, w, method, lo=None, hi=None):
    lo = robot.t_min if lo is None else np.broadcast_to(lo, (robot.m,))
    hi = robot.t_max if hi is None else np.broadcast_to(hi, (robot.m,))
    W = wrench_matrix(robot, X)
    if np.linalg.svd(W, compute_uv=False)[-1] < 1e-6:
        return  # singular pose: out of scope
    d = distribute(robot, X, wrench=w, method=method, t_min=lo, t_max=hi)
    lp = lp_margin(W, w, lo, hi)
    band = VERDICT_BAND * max(1.0, float(hi.max()))
    if d.status in (Status.FEASIBLE, Status.DEGENERATE):
        check_feasible(d, robot, W, lo, hi)
        assert lp.margin >= -band
    elif d.status is Status.INFEASIBLE:
        assert lp.margin <= band, (lp.margin, method)
    else:
        assert d.status is Status.OUT_OF_BOUNDS
        assert method in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED)
        assert lp.margin >= -band


@settings(max_examples=20)
@given(
    x=st.floats(0.2, 2.7),
    y=st.floats(0.15, 0.55),
    z=st.floats(0.3, 2.4),
    phi=st.tuples(*[st.floats(-0.2, 0.2)] * 3),
    f=st.tuples(*[st.floats(-80, 80)] * 3),
    method=st.sampled_from(
        [Method.BARYCENTER, Method.SOTDA_CORNERS, Method.QP_MIN_NORM, Method.CLOSED_FORM_IMPROVED]
    ),
)
def test_verdict_agrees_with_lp_rowc(rowc, x, y, z, phi, f, method):
    """Property: FEASIBLE ⇒ LP margin ≥ −band and the result is valid; INFEASIBLE ⇒ LP ≤ band."""
    X = np.array([x, y, z, *phi])
    w = np.array([f[0], f[1], f[2] - 137.34, 0.0, 0.0, 0.0])
    _verdict_agrees(rowc, X, w, method)


@settings(max_examples=15)
@given(
    dx=st.tuples(*[st.floats(-1.2, 1.2)] * 2),
    z=st.floats(0.3, 2.5),
    mass=st.floats(100, 900),
    method=st.sampled_from([Method.BARYCENTER, Method.INTERMEDIATE, Method.QP_REFERENCE]),
)
def test_verdict_agrees_with_lp_romp(romp, dx, z, mass, method):
    X = np.array([dx[0], dx[1], z, 0.0, 0.0, 0.0])
    w = np.array([0.0, 0.0, -mass * 9.81, 0.0, 0.0, 0.0])
    _verdict_agrees(romp, X, w, method)


@settings(max_examples=15)
@given(
    seed=st.integers(0, 10_000),
    m=st.sampled_from([7, 8]),
    f=st.tuples(*[st.floats(-60, 60)] * 6),
    hi=st.floats(60, 400),
)
def test_verdict_agrees_with_lp_random_robots(seed, m, f, hi):
    """Random robots (redundancy 1 via QP/LP, 2 via the polygon); random wrenches and bounds."""
    robot = random_robot(seed, m)
    X = robot.home_pose
    w = np.array(f) + [0, 0, -137.34, 0, 0, 0]
    methods = [Method.QP_MIN_NORM, Method.LP_FEASIBILITY]
    if m == 8:
        methods += [Method.BARYCENTER, Method.SOTDA_EXACT]
    for method in methods:
        _verdict_agrees(robot, X, w, method, 10.0, hi)


def test_improved_closed_form_recovers(rowc):
    """At w_e,y = −85 N (p = [1.5, 0.35, 1.2]) Pott's closed form leaves the bounds, the
    improved closed form (clamp and re-solve) does not."""
    X = [1.5, 0.35, 1.2, 0, 0, 0]
    a = distribute(rowc, X, external_wrench=[0, -85, 0, 0, 0, 0], method="closed_form")
    assert a.status is Status.OUT_OF_BOUNDS
    assert a.action == "emergency_stop"
    b = distribute(rowc, X, external_wrench=[0, -85, 0, 0, 0, 0], method="closed_form_improved")
    check_feasible(b, rowc)
    assert len(b.details["clamped"]) == 2


def test_degenerate_polygon_at_the_emptying_wrench(rowc):
    """Just inside the Fig. 5.8 threshold the polygon is a sliver: still a valid answer."""
    X = [1.5, 0.35, 1.2, 0, 0, 0]
    d = distribute(
        rowc, X, external_wrench=[0, -90.5103, 0, 0, 0, 0], method="intermediate", nu=0.9
    )
    check_feasible(d, rowc)
    assert d.details["polygon"].area < 1e-2
    assert d.margin <= 1e-3


def test_singular_pose_is_a_status(rowc):
    """All anchors at P: W has rank 3, polygon methods report SINGULAR with an emergency stop."""
    from dataclasses import replace

    r = replace(rowc, anchor_points=np.zeros((8, 3)))
    d = distribute(r, r.home_pose, method="barycenter")
    assert d.status is Status.SINGULAR
    assert d.action == "emergency_stop"
    assert d.details["rank"] == 3


@pytest.mark.parametrize("method", ["barycenter", "sotda_corners", "intermediate", "closed_form"])
def test_batch_equals_loop(rowc, method):
    from solvers.tension import distribute_batch

    X = np.zeros((25, 6))
    X[:, 0] = np.linspace(0.5, 2.5, 25)
    X[:, 1] = 0.35
    X[:, 2] = 0.59
    X[:, 5] = np.linspace(-0.1, 0.1, 25)
    b = distribute_batch(rowc, X, external_wrench=WATER, method=method, nu=0.5)
    for i in range(25):
        d = distribute(rowc, X[i], external_wrench=WATER, method=method, nu=0.5)
        assert b.status[i] is d.status
        np.testing.assert_allclose(b.tensions[i], d.tensions, atol=1e-8)
    assert b.residual.max() <= 1e-9


def test_batch_other_methods_loop(romp):
    """Methods without a vectorised form (QP, model-II SOTDA) are served by a loop."""
    from solvers.tension import distribute_batch

    X = np.zeros((4, 6))
    X[:, 1] = np.linspace(-1.0, 1.0, 4)
    X[:, 2] = 1.2
    for method, model in (("qp_min_norm", "I"), ("sotda_corners", "II")):
        b = distribute_batch(romp, X, method=method, model=model)
        assert all(s is Status.FEASIBLE for s in b.status)
        d = distribute(romp, X[2], method=method, model=model)
        np.testing.assert_allclose(b.tensions[2], d.tensions, atol=1e-6)
