"""Forward kinematics NLLS (thesis §2.5): exact recovery, warm start, elasticity, statuses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.kinematics import cable_lengths
from models.presets import preset
from solvers.estimation import FKStatus, ForwardKinematics

ROMP = preset("romp")

poses = st.tuples(
    st.floats(-0.8, 0.8),
    st.floats(-1.4, 1.4),
    st.floats(0.8, 2.2),
    st.floats(-0.25, 0.25),
    st.floats(-0.25, 0.25),
    st.floats(-0.4, 0.4),
).map(np.array)


@given(poses, st.sampled_from(["I", "II"]))
def test_recovers_pose_from_its_lengths(pose, model):
    """From a guess 10 cm / 0.05 rad away the solver returns the pose that made the lengths."""
    fk = ForwardKinematics(ROMP, model)
    guess = pose + np.array([0.1, -0.1, 0.1, 0.05, -0.05, 0.05])
    res = fk.solve(cable_lengths(ROMP, pose, model), guess=guess)
    assert res.status is FKStatus.CONVERGED
    assert np.abs(res.pose - pose).max() < 1e-9
    assert res.residual < 1e-10


def test_warm_start_along_a_path_takes_one_call():
    fk = ForwardKinematics(ROMP, "II")
    # 2 mm per cycle (1 m/s at 500 Hz, twice the ROMP speed limit)
    path = np.c_[np.zeros(200), np.linspace(-0.2, 0.2, 200), np.full(200, 1.5), np.zeros((200, 3))]
    lengths = cable_lengths(ROMP, path, "II")
    fk.reset(path[0])
    for X, lm in zip(path, lengths, strict=True):
        res = fk.solve(lm)
        assert res.status is FKStatus.CONVERGED
        assert res.iterations == fk.steps_per_call
        assert np.abs(res.pose - X).max() < 1e-10
    assert np.allclose(fk.last_pose, path[-1])


def test_elastic_forward_kinematics():
    """Encoders see the unstretched length l − (l + l_dead)(t − t0)/(E S)."""
    pose = np.array([0.2, 0.3, 1.2, 0.02, -0.01, 0.05])
    t = np.linspace(800, 1600, ROMP.m)
    l_geom = cable_lengths(ROMP, pose, "II")
    elong = (l_geom + ROMP.dead_lengths) * (t - ROMP.pretension) / ROMP.stiffness_coefficients
    fk = ForwardKinematics(ROMP, "II", elastic=True)
    res = fk.solve(l_geom - elong, guess=ROMP.home_pose, tensions=t)
    assert res.status is FKStatus.CONVERGED
    assert np.abs(res.pose - pose).max() < 1e-9
    rigid = ForwardKinematics(ROMP, "II").solve(l_geom - elong, guess=ROMP.home_pose)
    assert np.abs(rigid.pose - pose).max() > 1e-3  # millimetres of elastic error ignored
    with pytest.raises(InvalidInputError) as err:
        fk.solve(l_geom)
    assert err.value.field == "tensions"


def test_inconsistent_lengths_are_a_status_not_an_exception():
    lm = cable_lengths(ROMP, ROMP.home_pose, "I")
    lm[0] += 0.05  # 5 cm off: no pose closes all eight loops
    res = ForwardKinematics(ROMP, "I").solve(lm)
    assert res.status is FKStatus.INCONSISTENT
    assert res.residual > 1e-3
    with pytest.raises(InvalidInputError) as err:
        ForwardKinematics(ROMP).solve(np.ones(3))
    assert err.value.field == "lengths"


@pytest.mark.parametrize("scale", [0.1, 3.0])
def test_a_bad_solve_does_not_poison_the_next_ones(scale):
    """Regression (14.4): an inconsistent / non-converged result used to become the next warm
    start, and later solves with good lengths stayed inconsistent (0.18 m, 40 rad off)."""
    fk = ForwardKinematics(ROMP, "I")
    good = cable_lengths(ROMP, ROMP.home_pose, "I")
    bad = fk.solve(good * scale)
    assert bad.status is not FKStatus.CONVERGED
    assert np.allclose(fk.last_pose, ROMP.home_pose)  # restart point after a failure
    for pose in (ROMP.home_pose, ROMP.home_pose + np.array([0.3, -0.2, 0.1, 0.05, 0, 0.1])):
        res = fk.solve(cable_lengths(ROMP, pose, "I"))
        assert res.status is FKStatus.CONVERGED
        assert np.abs(res.pose - pose).max() < 1e-9


def test_a_wild_guess_is_recovered_from_robust_restarts():
    """A guess far from the pose (angles of tens of rad) restarts from the home pose; the
    result's Euler angles are wrapped to (−π, π]."""
    pose = np.array([0.2, 0.3, 1.2, 0.02, -0.01, 0.05])
    res = ForwardKinematics(ROMP, "I").solve(
        cable_lengths(ROMP, pose, "I"), guess=[0.7, 0.0, 10.0, 40.0, 8.8, -44.6]
    )
    assert res.status is FKStatus.CONVERGED
    assert np.abs(res.pose - pose).max() < 1e-9


@pytest.mark.parametrize(("scale", "offset"), [(100.0, 0.0), (100.0, 1.0), (10.0, 1.0)])
def test_a_diverged_solve_is_failed_and_has_no_pose(scale, offset):
    """Lengths no pose comes near send Gauss–Newton off to ≈ 1e80–1e150 m: that is FAILED with
    no pose (the diverged iterate used to be returned beside the status), not MAX_ITERATIONS."""
    good = cable_lengths(ROMP, ROMP.home_pose, "I")
    res = ForwardKinematics(ROMP, "I").solve(good * scale + offset * np.arange(ROMP.m))
    assert res.status is FKStatus.FAILED
    assert res.pose is None
    assert res.residual == np.inf
