"""The CasADi models equal the numpy models (IGM I/II, W) to machine precision."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.errors import InvalidInputError
from models.kinematics import cable_geometry, wrench_matrix
from models.presets import preset
from models.rotation import euler_xyz_to_matrix
from solvers.estimation.casadi_models import (
    check_model,
    evaluate_igm,
    lengths_function,
    rotation_xyz,
)

ROMP = preset("romp")
ROWC = preset("rowc")

poses = st.tuples(
    st.floats(-0.9, 0.9),
    st.floats(-1.5, 1.5),
    st.floats(0.6, 2.4),
    st.floats(-0.4, 0.4),
    st.floats(-0.4, 0.4),
    st.floats(-0.6, 0.6),
).map(np.array)


@given(poses, st.sampled_from(["I", "II"]))
def test_igm_and_wrench_match_numpy_models(pose, model):
    """For any pose in the workspace, CasADi lengths and W equal models.kinematics (1e-12)."""
    lengths, W = evaluate_igm(ROMP, pose, model)
    geom = cable_geometry(ROMP, pose, model)
    assert np.abs(lengths - geom.lengths).max() < 1e-12
    assert np.abs(W - wrench_matrix(ROMP, pose, model)).max() < 1e-12


def test_rowc_without_pulleys_and_rotation():
    pose = np.array([1.5, 0.35, 0.59, 0.05, -0.02, 0.1])
    for model in ("I", "II"):
        lengths, W = evaluate_igm(ROWC, pose, model)
        assert np.allclose(lengths, cable_geometry(ROWC, pose, model).lengths, atol=1e-12)
        assert np.allclose(W, wrench_matrix(ROWC, pose, model), atol=1e-12)
    import casadi as ca

    R = np.asarray(ca.DM(rotation_xyz(ca.DM([0.3, -0.2, 0.7]))))
    assert np.allclose(R, euler_xyz_to_matrix([0.3, -0.2, 0.7]), atol=1e-15)


def test_symbolic_exit_points_and_derivative():
    """lengths(pose, a) with the robot's exit points equals the IGM; d l/d a_i = u-direction."""
    f = lengths_function(ROMP, "II")
    pose = np.array([0.2, -0.3, 1.4, 0.05, 0.02, -0.1])
    out = np.asarray(f(pose, ROMP.exit_points.ravel())).ravel()
    assert np.allclose(out, cable_geometry(ROMP, pose, "II").lengths, atol=1e-12)
    # finite-difference check of d l / d a (the calibration Jacobian is CasADi AD)
    import casadi as ca

    a = ca.SX.sym("a", 3 * ROMP.m)
    J = ca.Function("J", [a], [ca.jacobian(f(pose, a), a)])
    Ja = np.asarray(ca.densify(J(ROMP.exit_points.ravel())))
    h = 1e-7
    a0 = ROMP.exit_points.ravel().copy()
    for k in (0, 4, 11, 23):
        ap, am = a0.copy(), a0.copy()
        ap[k] += h
        am[k] -= h
        fd = (np.asarray(f(pose, ap)) - np.asarray(f(pose, am))).ravel() / (2 * h)
        assert np.abs(fd - Ja[:, k]).max() < 1e-6


def test_unknown_model_rejected():
    with pytest.raises(InvalidInputError) as err:
        check_model("III")
    assert err.value.field == "model"
