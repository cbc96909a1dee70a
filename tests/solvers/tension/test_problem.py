"""Raw problems: solve_problem on a user's own W, w, bounds and stiffness model.

Property: for a robot's W, w and the affine stiffness built from ``models.stiffness`` (K_p
constant, G_i = K_a of a unit tension on cable i), every method answers as ``distribute``
does for that robot (tensions, status, action; the grid form's displacement, its grid depends
on the λ basis) at redundancy 2 (ROWC) and 3 (9 cables); bad
input is InvalidInputError naming the field, a method that lacks its data UnsupportedError.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import wrench_matrix
from models.robot import Robot
from models.stiffness import stiffness_matrix
from solvers.tension import Method, Status, distribute
from solvers.tension.problem import StiffnessModel, solve_problem
from solvers.tension.reference import lp_margin
from solvers.tension.verdict import VERDICT_BAND
from tests.solvers.tension.tension_helpers import redundancy_robots

WATER = [0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
PROBE = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0])


def raw_problem(robot: Robot) -> tuple[np.ndarray, np.ndarray, StiffnessModel]:
    """W, w and the stiffness model of the robot at home under the water jet (no CoM)."""
    X = robot.home_pose
    W = wrench_matrix(robot, X)
    w = distribute(robot, X, external_wrench=WATER, method="qp_min_norm").wrench
    base = stiffness_matrix(robot, X, np.zeros(robot.m), gravity=False)
    G = np.stack([stiffness_matrix(robot, X, e, gravity=False).K_a for e in np.eye(robot.m)])
    # K_p = W diag(k) Wᵀ from the cable stiffness (no constant part)
    return W, w, StiffnessModel(PROBE, per_tension=G, cable_stiffness=base.cable_stiffness)


@pytest.mark.parametrize("name", ["rowc", "rigid9"])
@pytest.mark.parametrize("method", [m for m in Method if m is not Method.QP_REFERENCE])
def test_raw_problem_answers_as_distribute(rowc: Robot, name: str, method: Method) -> None:
    robot = rowc if name == "rowc" else redundancy_robots()[name]
    W, w, model = raw_problem(robot)
    raw = solve_problem(W, w, robot.t_min, robot.t_max, method=method, nu=0.4, stiffness=model)
    ref = distribute(robot, robot.home_pose, external_wrench=WATER, method=method, nu=0.4)
    assert raw.status is ref.status, raw.message
    assert raw.action == ref.action
    if method is Method.SOTDA_GRID:  # a grid in λ depends on the basis: same optimum value
        assert raw.details["displacement"] == pytest.approx(ref.details["displacement"], rel=1e-3)
    else:
        np.testing.assert_allclose(raw.tensions, ref.tensions, atol=1e-6 * robot.t_max.max())
    assert raw.details["redundancy"] == robot.redundancy
    assert raw.motor_torques.shape == (0,)


def test_raw_point_mass_rows_and_redundancy_one() -> None:
    """A 3-row problem (a point mass with 4 cables): the segment's midpoint and SOTDA."""
    robot = redundancy_robots()["mass4"]
    X = robot.home_pose
    W = wrench_matrix(robot, X)[:3]
    w = np.array([0.0, 0.0, -5 * 9.81])
    K = stiffness_matrix(robot, X, np.zeros(4))
    G = np.stack([stiffness_matrix(robot, X, e).K_a[:3, :3] for e in np.eye(4)])
    model = StiffnessModel(np.array([0.0, 1.0, 0.0]), constant=K.K_p[:3, :3], per_tension=G)
    for method in ("barycenter", "sotda_exact", "intermediate"):
        raw = solve_problem(W, w, robot.t_min, robot.t_max, method=method, nu=0.5, stiffness=model)
        ref = distribute(robot, X, method=method, nu=0.5)
        assert raw.status is Status.FEASIBLE
        np.testing.assert_allclose(raw.tensions, ref.tensions, atol=1e-6)


def test_raw_statuses_and_refusals(rowc: Robot) -> None:
    W, w, model = raw_problem(rowc)
    far = solve_problem(W, w * 100.0, 10.0, 150.0, method="barycenter")
    assert far.status is Status.INFEASIBLE
    assert far.action == "emergency_stop"
    flat = W.copy()
    flat[5] = flat[4]  # rank 5 < 6 rows
    sing = solve_problem(flat, w, 10.0, 150.0, method="qp_min_norm")
    assert sing.status is Status.SINGULAR
    assert sing.action == "emergency_stop"
    with pytest.raises(UnsupportedError, match="stiffness"):
        solve_problem(W, w, 10.0, 150.0, method="sotda_corners")
    with pytest.raises(UnsupportedError, match="cable_stiffness"):
        solve_problem(
            W,
            w,
            10.0,
            150.0,
            method="qp_stiffness",
            stiffness=StiffnessModel(PROBE, constant=np.eye(6)),
        )
    with pytest.raises(UnsupportedError, match="redundancy is 0"):
        solve_problem(W[:, :6], w, 10.0, 150.0, method="barycenter")
    for kwargs, field in (
        ({"W": W[:, :1].ravel()}, "W"),
        ({"wrench": w[:5]}, "wrench"),
        ({"t_min": 200.0}, "t_min"),
        ({"W": W * np.nan}, "W"),
    ):
        args = {"W": W, "wrench": w, "t_min": 10.0, "t_max": 150.0, **kwargs}
        with pytest.raises(InvalidInputError) as err:
            solve_problem(args["W"], args["wrench"], args["t_min"], args["t_max"])
        assert err.value.field == field
    with pytest.raises(InvalidInputError) as err:
        solve_problem(
            W,
            w,
            10.0,
            150.0,
            method="sotda_corners",
            stiffness=StiffnessModel(PROBE[:3], constant=np.eye(6)),
        )
    assert err.value.field == "stiffness.probe"
    ref = solve_problem(W, w, 10.0, 150.0, method="qp_reference", reference=np.full(8, 80.0))
    assert ref.feasible
    assert ref.details["reference"] == "given"


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    d=st.sampled_from([3, 6]),
    r=st.integers(1, 4),
    seed=st.integers(0, 10_000),
    load=st.floats(0.0, 3.0),
    fixed=st.booleans(),
)
def test_random_raw_problems_agree_with_the_lp(
    d: int, r: int, seed: int, load: float, fixed: bool
) -> None:
    """Property: for a random W (d × (d + r)), wrench and bounds (optionally one cable with
    t_min = t_max), barycenter / sotda_corners either answer tensions within the bounds with
    a small residual, or INFEASIBLE + stop exactly when the clarabel LP finds no feasible t
    (margin < −band; a margin within the band may go either way)."""
    rng = np.random.default_rng(seed)
    m = d + r
    W = rng.normal(size=(d, m))
    lo, hi = np.full(m, 10.0), np.full(m, 150.0)
    if fixed:
        lo[0] = hi[0] = 60.0
    w = -W @ rng.uniform(10.0, 150.0, m) * load
    K = StiffnessModel(
        np.eye(d)[1], constant=np.eye(d) * 1e4, per_tension=rng.normal(0.0, 1.0, (m, d, d))
    )
    margin = lp_margin(W, w, lo, hi).margin
    band = VERDICT_BAND * 150.0
    for method in ("barycenter", "sotda_corners"):
        out = solve_problem(W, w, lo, hi, method=method, stiffness=K)
        if out.action == "none":
            assert margin >= -band
            assert np.all(out.tensions >= lo - 1e-9 * 150)
            assert np.all(out.tensions <= hi + 1e-9 * 150)
            assert out.scaled_residual <= 1e-9
        elif margin > band:
            assert out.status is Status.UNSTABLE, out.message  # feasible, K(λ) unstable
        else:
            assert out.status is Status.INFEASIBLE, out.message
