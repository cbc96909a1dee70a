"""Payload estimation: numpy single-sample fast path, recursive residuals, motor torques with
friction (thesis Tab. 2.2) and inertial compensation with models.dynamics (§2.7)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.drives import friction_torque, motor_velocities, tension_to_torque
from models.dynamics import dynamic_wrench
from models.kinematics import cable_rates, wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from solvers.estimation import (
    PayloadStatus,
    RecursivePayloadEstimator,
    estimate_payload,
    estimate_payload_series,
    tensions_from_torques,
)

ROMP = preset("romp")
COM_M2 = np.array([0.09, 0.01, -0.12])


def tensions_for(poses, wrench_needed, model="I"):
    """Tensions (N, m) with W t = wrench_needed (N, 6), closed form about 1000 N."""
    X = np.atleast_2d(poses)
    W = wrench_matrix(ROMP, X, model)
    w = np.atleast_2d(wrench_needed)
    t_ref = np.full(ROMP.m, 1000.0)
    t = t_ref + np.einsum("nij,nj->ni", np.linalg.pinv(W), w - np.einsum("nij,j->ni", W, t_ref))
    assert np.abs(np.einsum("nij,nj->ni", W, t) - w).max() < 1e-8
    return t


def random_poses(rng, n, tilt=0.15):
    return np.c_[
        rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-tilt, tilt, (n, 3))
    ]


def assert_same_estimate(a, b, rel=1e-9):
    assert a.mass == pytest.approx(b.mass, rel=rel)
    assert np.allclose(a.com, b.com, rtol=rel, atol=1e-12)
    assert a.status is b.status
    assert a.observable.tolist() == b.observable.tolist()
    assert a.std_mass == pytest.approx(b.std_mass, rel=1e-6)
    fa, fb = np.isfinite(a.std_com), np.isfinite(b.std_com)
    assert fa.tolist() == fb.tolist()
    assert np.allclose(a.std_com[fa], b.std_com[fb], rtol=1e-6)
    assert a.sigma == pytest.approx(b.sigma, rel=1e-6, abs=1e-9)
    assert a.residual == pytest.approx(b.residual, rel=1e-6, abs=1e-9)
    assert a.residual_rms == pytest.approx(b.residual_rms, rel=1e-6, abs=1e-9)


# -- 1. the single-sample fast path equals the generic (vectorised) path ----------------------


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    model=st.sampled_from(["I", "II"]),
    tilt=st.sampled_from([0.0, 0.2]),
    known=st.booleans(),
)
def test_single_sample_fast_path_equals_generic_path(seed, model, tilt, known):
    rng = np.random.default_rng(seed)
    X = random_poses(rng, 1, tilt)[0]
    if tilt == 0.0:
        X[3:] = 0.0
    t = tensions_for(X, -gravity_wrench(ROMP, X, 488.0, COM_M2), model)[0]
    t = t + rng.normal(0, 5.0, ROMP.m)
    std = 5.0 if known else None
    fast = estimate_payload(ROMP, X, t, model=model, tension_std=std)
    generic = estimate_payload(
        ROMP, X, t, model=model, tension_std=std, accelerations=np.zeros(6)
    )  # zero motion: generic path
    assert_same_estimate(fast, generic)
    assert np.allclose(
        fast.covariance[np.isfinite(fast.covariance)],
        generic.covariance[np.isfinite(generic.covariance)],
        rtol=1e-6,
        atol=1e-12,
    )


def test_single_sample_fast_path_bounds_equal_generic_path():
    X = np.array([0.1, 0.0, 1.5, 0.0, 0.0, 0.0])
    t = tensions_for(X, -gravity_wrench(ROMP, X, 300.0, [1.2, 0.0, 0.0]))[0]
    fast = estimate_payload(ROMP, X, t)
    generic = estimate_payload(ROMP, X, t, accelerations=np.zeros(6))
    assert fast.status is PayloadStatus.BOUNDS_ACTIVE
    assert_same_estimate(fast, generic, rel=1e-6)


# -- 2. recursive estimator: residuals -----------------------------------------------------------


def test_recursive_estimate_reports_real_residuals():
    """estimate() = the last update()'s result (residual of the latest sample, not NaN); with
    λ = 1 residual_rms equals the batch RMS residual over all samples."""
    rng = np.random.default_rng(4)
    n = 30
    X = random_poses(rng, n)
    t = tensions_for(X, -gravity_wrench(ROMP, X, 615.0, COM_M2), "II")
    t = t + rng.normal(0, 6.0, t.shape)
    rec = RecursivePayloadEstimator(ROMP, forgetting=1.0, model="II")
    for k in range(n):
        last = rec.update(X[k], t[k])
    now = rec.estimate()
    assert np.isfinite(now.residual)
    assert now.residual > 0
    assert now.residual == pytest.approx(last.residual, rel=1e-12)
    assert now.residual_rms == pytest.approx(last.residual_rms, rel=1e-12)
    batch = estimate_payload(ROMP, X, t, model="II")
    assert now.mass == pytest.approx(batch.mass, rel=1e-10)
    assert now.residual_rms == pytest.approx(batch.residual_rms, rel=1e-8)
    # the latest sample's residual, recomputed by hand at the current estimate
    W = wrench_matrix(ROMP, X[-1], "II")
    r = W @ t[-1] + gravity_wrench(ROMP, X[-1], now.mass, now.com)
    assert now.residual == pytest.approx(np.abs(r).max(), rel=1e-8)
    # forgetting: the RMS is over the (weighted) memory, exact from the accumulators
    lam = 0.9
    rec = RecursivePayloadEstimator(ROMP, forgetting=lam, model="II")
    for k in range(n):
        est = rec.update(X[k], t[k])
    wts = lam ** np.arange(n - 1, -1, -1)
    Ws = wrench_matrix(ROMP, X, "II")
    rs = np.einsum("nij,nj->ni", Ws, t) + gravity_wrench(ROMP, X, est.mass, est.com)
    expected = np.sqrt(np.sum(wts * np.sum(rs**2, axis=1)) / wts.sum())
    assert est.residual_rms == pytest.approx(expected, rel=1e-7)
    # generic (moving) path and fast path accumulate the same information
    a = RecursivePayloadEstimator(ROMP, forgetting=0.95, model="I")
    b = RecursivePayloadEstimator(ROMP, forgetting=0.95, model="I")
    for k in range(10):
        ea = a.update(X[k], t[k])
        eb = b.update(X[k], t[k], acceleration=np.zeros(6), twist=np.zeros(6))
    assert_same_estimate(ea, eb)


# -- 3. motor torques with friction (Tab. 2.2) ----------------------------------------------------


def pick_and_place(n_per=60):
    """Translational pick-and-place path (horizontal – down – up – horizontal) with trapezoid-like
    (sinusoidal-blend) velocity: poses, twists, accelerations (N, 6)."""
    waypoints = np.array(
        [[-0.6, -0.4, 1.6], [0.6, 0.4, 1.6], [0.6, 0.4, 1.0], [0.6, 0.4, 1.6], [-0.6, 0.4, 1.6]]
    )
    T = 2.0
    s = np.linspace(0.0, 1.0, n_per, endpoint=False)
    P, V, A = [], [], []
    for p0, p1 in zip(waypoints[:-1], waypoints[1:], strict=True):
        d = p1 - p0
        # s(τ) = τ − sin(2πτ)/(2π): zero velocity and acceleration at both ends
        pos = s - np.sin(2 * np.pi * s) / (2 * np.pi)
        vel = (1 - np.cos(2 * np.pi * s)) / T
        acc = 2 * np.pi * np.sin(2 * np.pi * s) / T**2
        P.append(p0 + pos[:, None] * d)
        V.append(vel[:, None] * d)
        A.append(acc[:, None] * d)
    z = np.zeros((len(waypoints) - 1) * n_per)
    X = np.c_[np.vstack(P), z, z, z]
    twist = np.c_[np.vstack(V), z, z, z]
    accel = np.c_[np.vstack(A), z, z, z]
    return X, twist, accel


@pytest.mark.parametrize("mass", [366.0, 615.0])
def test_torque_based_estimate_with_friction_is_exact(mass):
    """Tensions of the moving platform (W t = dynamic_wrench) → motor torques τ = t r_w/R − τ_f(q̇)
    (Model A) → tensions_from_torques(friction=True) recovers the mass exactly (noise-free);
    friction=False is biased (the raw-torque line of Tab. 2.2)."""
    X, twist, accel = pick_and_place()
    D = dynamic_wrench(ROMP, X, twist, accel, mass=mass, com=COM_M2)
    t = tensions_for(X, D)
    rates = cable_rates(ROMP, X, twist, "I")
    tau = tension_to_torque(ROMP, t) - friction_torque(ROMP, motor_velocities(ROMP, rates))
    t_fc = tensions_from_torques(ROMP, tau, rates, friction=True)
    t_raw = tensions_from_torques(ROMP, tau, friction=False)
    good = estimate_payload_series(ROMP, X, t_fc, accelerations=accel, twists=twist)
    assert np.abs(good.mass - mass).max() < 1e-6
    # per sample, the CoM component along g − p̈ (seen in F_p) is unobservable (kept at the
    # prior); the observable components are exact
    obs = good.observable
    assert obs[:, :2].any()
    assert np.abs((good.com - COM_M2)[obs]).max() < 1e-9
    raw = estimate_payload_series(ROMP, X, t_raw, accelerations=accel, twists=twist)
    err = (raw.mass - mass) / mass
    moving = np.linalg.norm(twist[:, :3], axis=1) > 1e-9
    assert np.abs(err[moving]).max() > 0.05  # several % on the vertical legs
    assert np.abs(err[~moving]).max() < 1e-9  # at rest sign(0) = 0: no Coulomb term
    # without inertial compensation, even friction-free tensions are biased while accelerating
    static = estimate_payload_series(ROMP, X, t_fc)
    assert np.abs(static.mass - mass).max() > 0.01 * mass


# -- 4. inertial compensation with models.dynamics -----------------------------------------------


def random_motion(rng, n, rotate=True):
    X = random_poses(rng, n, 0.2)
    twist = np.c_[rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-0.6, 0.6, (n, 3)) * rotate]
    accel = np.c_[rng.uniform(-2.0, 2.0, (n, 3)), rng.uniform(-1.5, 1.5, (n, 3)) * rotate]
    return X, twist, accel


def test_inertial_compensation_translation_is_exact():
    """Accelerating without rotation: every dynamic term is linear in [m, m s]: exact."""
    rng = np.random.default_rng(11)
    X, twist, accel = random_motion(rng, 12, rotate=False)
    t = tensions_for(X, dynamic_wrench(ROMP, X, twist, accel, mass=615.0, com=COM_M2))
    est = estimate_payload(ROMP, X, t, accelerations=accel, twists=twist)
    assert est.mass == pytest.approx(615.0, abs=1e-7)
    assert np.abs(est.com - COM_M2).max() < 1e-9
    biased = estimate_payload(ROMP, X, t)
    assert abs(biased.mass - 615.0) > 5.0


def test_inertial_compensation_rotation_nominal_and_refined():
    """Rotating and accelerating: exact when the load is the nominal platform (its inertia is
    the known part); for another payload the nominal-inertia approximation leaves a small bias
    that ``inertia_passes`` removes (models.dynamics' mass-scaled inertia)."""
    rng = np.random.default_rng(12)
    X, twist, accel = random_motion(rng, 20)
    p = ROMP.platform
    t_nom = tensions_for(X, dynamic_wrench(ROMP, X, twist, accel))
    est = estimate_payload(ROMP, X, t_nom, accelerations=accel, twists=twist)
    assert est.mass == pytest.approx(p.mass, abs=1e-7)
    assert np.abs(est.com - p.com).max() < 1e-9

    D = dynamic_wrench(ROMP, X, twist, accel, mass=615.0, com=COM_M2)
    t = tensions_for(X, D)
    none = estimate_payload(ROMP, X, t)
    approx = estimate_payload(ROMP, X, t, accelerations=accel, twists=twist)
    refined = estimate_payload(ROMP, X, t, accelerations=accel, twists=twist, inertia_passes=8)
    err_none = abs(none.mass - 615.0)
    err_approx = abs(approx.mass - 615.0)
    assert err_none > 5.0
    assert err_approx < 0.1 * err_none
    assert refined.mass == pytest.approx(615.0, abs=1e-6)
    assert np.abs(refined.com - COM_M2).max() < 1e-8
    # per sample (series) along the trajectory: compensated errors ≪ uncompensated
    s_none = estimate_payload_series(ROMP, X, t)
    s_comp = estimate_payload_series(ROMP, X, t, accelerations=accel, twists=twist)
    assert np.abs(s_comp.mass - 615.0).mean() < 0.2 * np.abs(s_none.mass - 615.0).mean()
    # the recursive estimator with accelerations and twists equals the batch (λ = 1)
    rec = RecursivePayloadEstimator(ROMP, forgetting=1.0)
    for k in range(len(X)):
        last = rec.update(X[k], t[k], acceleration=accel[k], twist=twist[k])
    assert last.mass == pytest.approx(approx.mass, rel=1e-10)


def test_invalid_motion_inputs_are_field_named():
    from models.errors import InvalidInputError

    X = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    t = np.full(8, 1000.0)
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, X, t, twists=np.full(6, np.nan))
    assert err.value.field == "twists"
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, X, t, accelerations=np.zeros(6), inertia_passes=-1)
    assert err.value.field == "inertia_passes"


def test_recursive_bounds_and_pickle():
    """A recursive estimate outside the box takes the bounded QP; the estimator pickles (its
    compiled buffers are rebuilt) and continues identically."""
    import pickle

    X = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    t = tensions_for(X, -gravity_wrench(ROMP, X, 300.0, [1.2, 0.0, 0.0]))[0]
    rec = RecursivePayloadEstimator(ROMP, forgetting=0.9)
    est = rec.update(X, t)
    assert est.status is PayloadStatus.BOUNDS_ACTIVE
    assert abs(est.com[0]) <= ROMP.platform.box[0] + 1e-6
    rng = np.random.default_rng(8)
    Xs = random_poses(rng, 6)
    ts = tensions_for(Xs, -gravity_wrench(ROMP, Xs, 488.0, COM_M2))
    a = RecursivePayloadEstimator(ROMP, forgetting=0.95)
    for k in range(3):
        a.update(Xs[k], ts[k])
    b = pickle.loads(pickle.dumps(a))
    for k in range(3, 6):
        ea, eb = a.update(Xs[k], ts[k]), b.update(Xs[k], ts[k])
        assert_same_estimate(ea, eb, rel=1e-12)
    assert ea.mass == pytest.approx(488.0, abs=1e-6)


def test_numpy_fallback_equals_compiled_path(monkeypatch):
    """When the compiled evaluation is not finite (model-II singular geometry) the numpy path
    (models.fastpath W, same algebra) takes over with the same results."""
    from solvers.estimation.payload import compiled as compiled_path

    rng = np.random.default_rng(21)
    X = random_poses(rng, 8)
    t = tensions_for(X, -gravity_wrench(ROMP, X, 488.0, COM_M2), "II") + rng.normal(0, 4, (8, 8))
    compiled = [estimate_payload(ROMP, X[k], t[k], model="II") for k in range(8)]
    rec_c = RecursivePayloadEstimator(ROMP, forgetting=0.9, model="II")
    rec_c_out = [rec_c.update(X[k], t[k]) for k in range(8)]
    monkeypatch.setattr(compiled_path.StaticBuffer, "__call__", lambda self, X, t: False)
    rec_n = RecursivePayloadEstimator(ROMP, forgetting=0.9, model="II")
    for k in range(8):
        assert_same_estimate(estimate_payload(ROMP, X[k], t[k], model="II"), compiled[k])
        assert_same_estimate(rec_n.update(X[k], t[k]), rec_c_out[k])
