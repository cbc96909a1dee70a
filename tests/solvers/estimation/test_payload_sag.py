"""Payload estimation with sagging cables (solvers/estimation/sag.py, docs/estimation.md).

The data come from the catenary statics (solvers.tension.sag.distribute_sag): anchor tensions
that balance a known payload, the exit tensions of their catenaries as the readings."""

from __future__ import annotations

import numpy as np
import pytest

from models.definition import robot_from_dict
from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset, sagging_definition, sagging_preset
from models.statics import gravity_wrench
from solvers.estimation import RecursivePayloadEstimator, estimate_payload, estimate_payload_series
from solvers.estimation.payload.reduced import estimate_payload_reduced
from solvers.estimation.sag import measured_cables
from solvers.estimation.sag_sim import compare_models, sag_payload_data, straight_twin

ROMP = sagging_preset("romp")
CAMERA4 = sagging_preset("camera4")
COM = np.array([0.09, 0.01, -0.12])
TILTS = np.radians([[0, 0, 0], [15, 0, 0], [0, 15, 0], [0, 0, 15], [10, 10, 10]])
ROMP_POSES = np.c_[np.tile([0.0, 0.0, 1.5], (5, 1)), TILTS]
CAMERA4_POSES = np.array(
    [
        [0, 0, 20, 0, 0, 0],
        [20, 10, 10, 0, 0, 0],
        [-20, 10, 30, 0, 0, 0],
        [10, -20, 5, 0, 0, 0],
        [-30, -15, 20, 0, 0, 0],
    ],
    dtype=float,
)


def balancing_tensions(poses, mass, com, model):
    """Straight tensions with W t = −w_g, closed form about 1000 N (as test_payload.py)."""
    W = wrench_matrix(preset("romp"), poses, model)
    w = gravity_wrench(preset("romp"), poses, mass, com)
    t_ref = np.full(W.shape[-1], 1000.0)
    rhs = np.einsum("nij,j->ni", W, t_ref) + w
    return t_ref - np.einsum("nij,nj->ni", np.linalg.pinv(W), rhs)


@pytest.fixture(scope="module")
def romp_data():
    return sag_payload_data(ROMP, ROMP_POSES, 615.0, COM)


@pytest.fixture(scope="module")
def camera4_data():
    return sag_payload_data(CAMERA4, CAMERA4_POSES, CAMERA4.platform.mass)


@pytest.mark.parametrize("tension_at", ["exit", "anchor"])
@pytest.mark.parametrize("which", ["romp", "camera4"])
def test_measured_cables_balance_the_payload(which, tension_at, romp_data, camera4_data):
    """The catenaries solved from the readings are the statics' ones: anchor tensions to
    1e-9 relative, and their wrench balances the payload's weight to 1e-9 of it."""
    robot, data = (ROMP, romp_data) if which == "romp" else (CAMERA4, camera4_data)
    t = data.exit_tensions if tension_at == "exit" else data.anchor_tensions
    mc = measured_cables(robot, data.poses, t, data.model, tension_at)
    assert np.abs(mc.anchor_tensions / data.anchor_tensions - 1).max() < 1e-9
    assert np.abs(mc.exit_tensions / data.exit_tensions - 1).max() < 1e-9
    w = gravity_wrench(robot, data.poses, data.mass, data.com)
    scale = np.abs(w).max()
    rows = robot.wrench_rows
    assert np.abs(mc.wrench[:, rows] + w[:, rows]).max() <= 1e-9 * scale


@pytest.mark.parametrize("tension_at", ["exit", "anchor"])
@pytest.mark.parametrize("which", ["romp", "camera4"])
def test_wrench_jacobian_matches_finite_differences(which, tension_at, romp_data, camera4_data):
    """∂wrench/∂t (implicit-function theorem on the catenary family) against central
    differences of the whole solve (exit: Newton on τ_B each time)."""
    robot, data = (ROMP, romp_data) if which == "romp" else (CAMERA4, camera4_data)
    t = data.exit_tensions if tension_at == "exit" else data.anchor_tensions
    k = 3
    X, tk = data.poses[k : k + 1], t[k : k + 1]
    J = measured_cables(robot, X, tk, data.model, tension_at).jacobian[0]
    fd = np.empty_like(J)
    for i in range(robot.m):
        h = 1e-4 * tk[0, i]
        tp, tn = tk.copy(), tk.copy()
        tp[0, i] += h
        tn[0, i] -= h
        fp = measured_cables(robot, X, tp, data.model, tension_at).wrench[0]
        fn = measured_cables(robot, X, tn, data.model, tension_at).wrench[0]
        fd[:, i] = (fp - fn) / (2 * h)
    assert np.abs(J - fd).max() <= 1e-7 * np.abs(J).max()
    if tension_at == "exit":  # the exit reading carries the cable's weight: not the tangent
        u = J[:3] / np.linalg.norm(J[:3], axis=0)
        assert np.abs(np.linalg.norm(J[:3], axis=0) - 1).max() > 1e-6
        assert np.all(np.isfinite(u))


def test_vanishing_linear_mass_equals_the_straight_estimator():
    """Linear mass 1e-13 kg/m: data from the straight statics, the catenary estimator equals
    the straight one (mass, CoM, std, covariance) to 1e-9 relative."""
    light = robot_from_dict(sagging_definition("romp", 1e-13))
    straight = preset("romp")
    rng = np.random.default_rng(1)

    for model in ("I", "II"):
        t = balancing_tensions(ROMP_POSES, 615.0, COM, model)
        t = t + 8.0 * rng.standard_normal(t.shape)
        for std in (8.0, None):
            a = estimate_payload(straight, ROMP_POSES, t, model=model, tension_std=std)
            b = estimate_payload(light, ROMP_POSES, t, model=model, tension_std=std)
            assert b.mass == pytest.approx(a.mass, rel=1e-9)
            assert np.abs(b.com - a.com).max() < 1e-9
            assert b.std_mass == pytest.approx(a.std_mass, rel=1e-9)
            assert np.abs(b.covariance - a.covariance).max() <= 1e-9 * np.abs(a.covariance).max()
            assert b.sigma == pytest.approx(a.sigma, rel=1e-9)


def test_noise_free_sag_data_catenary_exact_straight_biased(romp_data, camera4_data):
    """Noise-free readings: the catenary model recovers the payload (1e-6 kg, 1e-8 m), the
    straight one is biased (ROMP ≈ +1 kg of 615, camera4 ≈ +11.6 kg of 20)."""
    e = estimate_payload(ROMP, romp_data.poses, romp_data.exit_tensions, model=romp_data.model)
    assert e.mass == pytest.approx(615.0, abs=1e-6)
    assert np.abs(e.com - COM).max() < 1e-8
    s = estimate_payload(
        straight_twin(ROMP), romp_data.poses, romp_data.exit_tensions, model=romp_data.model
    )
    assert 0.5 < s.mass - 615.0 < 2.0
    c = estimate_payload_reduced(CAMERA4, camera4_data.poses, camera4_data.exit_tensions)
    assert c.mass == pytest.approx(CAMERA4.platform.mass, abs=1e-8)
    # the readings come from the sagging statics, settled to its own tolerance (1e-9 of the
    # wrench): the fit's residual is at that level, not at rounding
    assert c.residual < 1e-7
    cs = estimate_payload_reduced(
        straight_twin(CAMERA4), camera4_data.poses, camera4_data.exit_tensions
    )
    assert 8.0 < cs.mass - CAMERA4.platform.mass < 15.0
    # given the anchor tensions, tension_at="anchor" is as exact
    a = estimate_payload(
        ROMP, romp_data.poses, romp_data.anchor_tensions, model=romp_data.model, tension_at="anchor"
    )
    assert a.mass == pytest.approx(615.0, abs=1e-6)


@pytest.mark.parametrize("which", ["romp", "camera4"])
def test_statistics_stay_meaningful_with_sag(which, romp_data, camera4_data):
    """σ_t known, 200 draws: the catenary estimate's mass error is at the noise level (bias
    within 4 standard errors), its reported std matches the spread within 15 %, and the
    residual scale σ̂²/σ² is ≈ 1 (χ²); the straight model's χ² shows the mismatch on camera4."""
    robot, data, sigma = (ROMP, romp_data, 8.0) if which == "romp" else (CAMERA4, camera4_data, 0.5)
    draws = 200
    res = compare_models(robot, data, sigma, draws, seed=5)
    cat = res["catenary"]
    spread = np.sqrt(max(cat.mass_rms**2 - cat.mass_bias**2, 0.0))
    assert abs(cat.mass_bias) < 4 * cat.std_mass / np.sqrt(draws)
    assert cat.std_mass == pytest.approx(spread, rel=0.15)
    assert cat.chi2 == pytest.approx(1.0, abs=0.2)
    if which == "camera4":
        assert res["straight"].chi2 > 100
        assert res["straight"].mass_bias > 100 * cat.std_mass


def test_recursive_and_series_follow_the_batch(romp_data):
    """λ = 1 recursive estimator = batch estimate (1e-9); a window over all samples too."""
    X, t = romp_data.poses, romp_data.exit_tensions
    batch = estimate_payload(ROMP, X, t, model="II", tension_std=8.0)
    rec = RecursivePayloadEstimator(ROMP, forgetting=1.0, model="II", tension_std=8.0)
    for k in range(X.shape[0]):
        e = rec.update(X[k], t[k])
    assert e.mass == pytest.approx(batch.mass, rel=1e-9)
    assert np.abs(e.com - batch.com).max() < 1e-9
    assert e.std_mass == pytest.approx(batch.std_mass, rel=1e-9)
    series = estimate_payload_series(ROMP, X, t, window=X.shape[0], model="II", tension_std=8.0)
    assert series.mass[-1] == pytest.approx(batch.mass, rel=1e-9)


def test_relative_noise_with_sag(romp_data):
    """The relative noise model re-weights with the Jacobian: exact on noise-free data."""
    e = estimate_payload(
        ROMP,
        romp_data.poses,
        romp_data.exit_tensions,
        model="II",
        tension_noise="relative",
        tension_std=0.01,
    )
    assert e.mass == pytest.approx(615.0, abs=1e-6)


def test_bad_inputs_name_their_field(romp_data):
    X, t = romp_data.poses, romp_data.exit_tensions
    with pytest.raises(InvalidInputError) as ex:
        estimate_payload(ROMP, X, t, tension_at="middle")
    assert ex.value.field == "tension_at"
    with pytest.raises(InvalidInputError) as ex:
        estimate_payload(ROMP, X, -t)
    assert ex.value.field == "tensions"
    # camera4: a far cable's exit reading below the weight it must hold: no catenary
    low = CAMERA4_POSES[:1]
    with pytest.raises(InvalidInputError) as ex:
        estimate_payload_reduced(CAMERA4, low, np.full((1, 4), 20.0))
    assert ex.value.field == "tensions"
