"""Payload mass / CoM estimation (thesis §2.7, Eq. 2.56–2.57; Tab. 2.1; Fig. 2.12–2.18)."""

from __future__ import annotations

import numpy as np
import pytest

from models.drives import friction_torque, motor_velocities, tension_to_torque
from models.errors import InvalidInputError
from models.kinematics import wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from solvers.estimation import (
    Observability,
    PayloadStatus,
    RecursivePayloadEstimator,
    estimate_payload,
    estimate_payload_series,
    tensions_from_torques,
)

ROMP = preset("romp")
MASSES = (366.0, 488.0, 615.0)  # MP, MP+M1, MP+M2 (§2.7.2)
COM_M2 = np.array([0.09, 0.01, -0.12])  # Fig. 2.12: ~9 cm along x_p, ~1 cm along y_p
FIG_2_16 = np.radians([[15, 0, 0], [0, 15, 0], [0, 0, 15], [10, 10, 10]])  # Fig. 2.16/2.17
CENTRE = np.array([0.0, 0.0, 1.5])


def balancing_tensions(poses, mass, com, model, wrench=None):
    """Tensions with W t = −w (w = w_g unless given), closed form about 1000 N (suspended)."""
    X = np.atleast_2d(poses)
    W = wrench_matrix(ROMP, X, model)
    w = gravity_wrench(ROMP, X, mass, com) if wrench is None else np.atleast_2d(wrench)
    t_ref = np.full(ROMP.m, 1000.0)
    rhs = np.einsum("nij,j->ni", W, t_ref) + w
    t = t_ref - np.einsum("nij,nj->ni", np.linalg.pinv(W), rhs)
    assert np.abs(np.einsum("nij,nj->ni", W, t) + w).max() < 1e-8
    return t


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("mass", MASSES)
def test_exact_recovery_level_platform(model, mass):
    """Noise-free, level platform: mass and x_G, y_G exact; z_G UNOBSERVABLE (kept at prior)."""
    pose = np.array([0.3, -0.4, 1.3, 0.0, 0.0, 0.0])
    t = balancing_tensions(pose, mass, COM_M2, model)[0]
    est = estimate_payload(ROMP, pose, t, model=model)
    assert est.mass == pytest.approx(mass, abs=1e-8)
    assert np.abs(est.com[:2] - COM_M2[:2]).max() < 1e-10
    assert est.observable.tolist() == [True, True, False]
    assert est.com_status[2] is Observability.UNOBSERVABLE
    assert est.status is PayloadStatus.PARTIALLY_OBSERVABLE
    assert est.std_com[2] == np.inf
    assert est.com[2] == pytest.approx(ROMP.platform.com[2])  # the prior
    assert est.residual < 1e-8


@pytest.mark.parametrize("model", ["I", "II"])
@pytest.mark.parametrize("mass", MASSES)
def test_exact_recovery_with_orientations(model, mass):
    """Fig. 2.16 orientations (15° about x, y, z; 10° about all): full CoM incl. z_G exact."""
    poses = np.c_[np.tile(CENTRE, (4, 1)), FIG_2_16]
    t = balancing_tensions(poses, mass, COM_M2, model)
    est = estimate_payload(ROMP, poses, t, model=model)
    assert est.status is PayloadStatus.OK
    assert est.observable.all()
    assert est.mass == pytest.approx(mass, abs=1e-8)
    assert np.abs(est.com - COM_M2).max() < 1e-10
    # one tilted sample alone cannot separate the CoM components (null space R^T z)
    single = estimate_payload(ROMP, poses[1], t[1], model=model)
    assert single.mass == pytest.approx(mass, abs=1e-8)
    assert not single.observable[0]
    assert not single.observable[2]


def test_error_inside_reported_std_most_of_the_time():
    """With tension noise σ_t (known or estimated) the error is within 2 std ~95 % of the time."""
    rng = np.random.default_rng(3)
    n = 300
    poses = np.c_[
        rng.uniform(-0.6, 0.6, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-0.15, 0.15, (n, 3))
    ]
    t = balancing_tensions(poses, 615.0, COM_M2, "II")
    noisy = t + rng.normal(0.0, 8.0, t.shape)
    series = estimate_payload_series(ROMP, poses, noisy, model="II", tension_std=8.0)
    z = np.abs(series.mass - 615.0) / series.std_mass
    assert 0.90 <= np.mean(z < 2.0) <= 0.995
    assert 0.55 <= np.mean(z < 1.0) <= 0.80
    # σ estimated from the residuals over windows of 20 samples
    win = estimate_payload_series(ROMP, poses, noisy, model="II", window=20)
    zw = (np.abs(win.mass - 615.0) / win.std_mass)[20:]
    assert np.mean(zw < 2.0) >= 0.85
    zc = (np.abs(win.com - COM_M2) / win.std_com)[20:]
    assert np.mean(zc < 2.0) >= 0.85
    batch = estimate_payload(ROMP, poses, noisy, model="II")
    assert abs(batch.mass - 615.0) < 3 * batch.std_mass
    assert np.all(np.abs(batch.com - COM_M2) < 3 * batch.std_com)


def test_model_one_underestimates_like_the_thesis():
    """Data from model II (swivel pulleys), estimator with model I: a few % low (thesis: 4.4 %
    low with model I vs ~1 % with model II, Tab. 2.1); model II on model-II data is exact."""
    ys = np.linspace(-1.4, 1.4, 120)
    poses = np.c_[
        np.zeros(120), ys, 1.2 + 0.3 * np.sin(np.linspace(0, np.pi, 120)), np.zeros((120, 3))
    ]
    for mass in MASSES:
        t = balancing_tensions(poses, mass, COM_M2, "II")
        err_1 = (estimate_payload_series(ROMP, poses, t, model="I").mass.mean() - mass) / mass
        err_2 = (estimate_payload_series(ROMP, poses, t, model="II").mass.mean() - mass) / mass
        assert -0.07 < err_1 < -0.03
        assert abs(err_2) < 1e-9


def test_bounds_keep_mass_positive_and_com_in_box():
    pose = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    t = balancing_tensions(pose, 300.0, [1.2, 0.0, 0.0], "I")[0]  # CoM outside the 0.75 m box
    free = estimate_payload(ROMP, pose, t, bounds=False)
    assert free.com[0] == pytest.approx(1.2, abs=1e-9)
    bounded = estimate_payload(ROMP, pose, t)
    assert bounded.status is PayloadStatus.BOUNDS_ACTIVE
    assert abs(bounded.com[0]) <= ROMP.platform.box[0] + 1e-6
    # an upward "gravity": the unconstrained mass is negative, the bounded one sits at min_mass
    t_up = balancing_tensions(pose, -50.0, [0, 0, 0], "I")[0]
    neg = estimate_payload(ROMP, pose, t_up, min_mass=1.0)
    assert neg.status is PayloadStatus.BOUNDS_ACTIVE
    assert neg.mass == pytest.approx(1.0, abs=1e-6)


def test_recursive_estimator_equals_batch_and_tracks_a_drop():
    """λ = 1 reproduces the batch estimate; λ < 1 follows a payload drop (Fig. 2.18)."""
    rng = np.random.default_rng(0)
    n = 60
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-0.1, 0.1, (n, 3))
    ]
    t = balancing_tensions(poses, 615.0, COM_M2, "II") + rng.normal(0, 3.0, (n, ROMP.m))
    rec = RecursivePayloadEstimator(ROMP, forgetting=1.0, model="II")
    assert rec.estimate().status is PayloadStatus.NO_DATA
    for k in range(n):
        est = rec.update(poses[k], t[k])
    batch = estimate_payload(ROMP, poses, t, model="II")
    assert est.mass == pytest.approx(batch.mass, rel=1e-10)
    assert np.allclose(est.com, batch.com, atol=1e-10)
    assert est.std_mass == pytest.approx(batch.std_mass, rel=1e-6)
    # drop of M2: 615 kg -> 366 kg
    rec = RecursivePayloadEstimator(ROMP, forgetting=0.9, model="II")
    t_after = balancing_tensions(poses, 366.0, [0, 0, 0], "II")
    for k in range(n):
        rec.update(poses[k], balancing_tensions(poses[k], 615.0, COM_M2, "II")[0])
    for k in range(n):
        est = rec.update(poses[k], t_after[k])
    assert est.mass == pytest.approx(366.0, abs=0.5)
    assert rec.samples == pytest.approx((1 - 0.9 ** (2 * n)) / (1 - 0.9))
    rec.reset()
    assert rec.samples == 0.0


def test_tensions_from_torques_round_trip():
    """t → motor torque (t r_w/R − τ_f(q̇)) → t, with friction Model A (App. B)."""
    rng = np.random.default_rng(2)
    t = rng.uniform(200, 2000, (5, ROMP.m))
    rates = rng.uniform(-0.3, 0.3, (5, ROMP.m))
    tau = tension_to_torque(ROMP, t) - friction_torque(ROMP, motor_velocities(ROMP, rates))
    assert np.allclose(tensions_from_torques(ROMP, tau, rates), t)
    raw = tensions_from_torques(ROMP, tau, friction=False)
    assert np.abs(raw - t).max() > 1.0
    with pytest.raises(InvalidInputError):
        tensions_from_torques(ROMP, tau)


def test_series_matches_single_and_batch_windows():
    rng = np.random.default_rng(5)
    n = 40
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-0.1, 0.1, (n, 3))
    ]
    t = balancing_tensions(poses, 366.0, COM_M2, "I") + rng.normal(0, 4.0, (n, ROMP.m))
    per = estimate_payload_series(ROMP, poses, t, window=1)
    for k in (0, 7, 39):
        single = estimate_payload(ROMP, poses[k], t[k])
        assert per.mass[k] == pytest.approx(single.mass, rel=1e-10)
        assert per.std_mass[k] == pytest.approx(single.std_mass, rel=1e-6)
    win = estimate_payload_series(ROMP, poses, t, window=10)
    last = estimate_payload(ROMP, poses[-10:], t[-10:])
    assert win.mass[-1] == pytest.approx(last.mass, rel=1e-10)
    assert np.allclose(win.com[-1], last.com, atol=1e-9)
    assert win.std_mass[-1] == pytest.approx(last.std_mass, rel=1e-6)


def test_invalid_inputs_are_field_named():
    pose = ROMP.home_pose
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, pose, np.ones(7))
    assert err.value.field == "tensions"
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, pose, np.ones(8), model="III")
    assert err.value.field == "model"
    with pytest.raises(InvalidInputError) as err:
        RecursivePayloadEstimator(ROMP, forgetting=1.5)
    assert err.value.field == "forgetting"
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, pose, np.full(8, np.nan))
    assert err.value.field == "tensions"


def test_recursive_fast_path_residual_matches_generic_path():
    """update() reports the sample's equilibrium mismatch under the current estimate, with or
    without the CasADi fast path (acceleration=None vs zeros)."""
    rng = np.random.default_rng(9)
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(1.0, 2.0, 5), rng.uniform(-0.1, 0.1, (5, 3))
    ]
    t = balancing_tensions(poses, 488.0, COM_M2, "II") + rng.normal(0, 3.0, (5, ROMP.m))
    fast = RecursivePayloadEstimator(ROMP, forgetting=0.95, model="II")
    slow = RecursivePayloadEstimator(ROMP, forgetting=0.95, model="II")
    for k in range(5):
        a = fast.update(poses[k], t[k])
        b = slow.update(poses[k], t[k], acceleration=np.zeros(6))
        assert a.mass == pytest.approx(b.mass, rel=1e-10)
        assert a.residual == pytest.approx(b.residual, rel=1e-8)


def test_relative_noise_std_matches_a_monte_carlo_spread():
    """Regression (14.5): at 1 % tension noise (σ ∝ t, 5 poses) the absolute noise model's std
    is ≈ 10 % below the Monte Carlo spread; the relative model's (known scale or from the
    residuals) is within 5 % of the spread of 200 seeded runs. The spread of 200 runs has a
    sampling error of ≈ 5 % itself: over seeds 2–7 the relative model is −0.7 … −6 % (mean
    −3 %) and the absolute one −4 … −13 % (mean −9 %); a 10 000-run check gives −1.1 %
    (relative) and −7.8 % (absolute). Seed 5 is a typical draw."""
    rng = np.random.default_rng(5)
    n = 5
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-0.15, 0.15, (n, 3))
    ]
    t = balancing_tensions(poses, 615.0, COM_M2, "II")
    cases = {
        "known": {"tension_std": 0.01, "tension_noise": "relative"},
        "resid": {"tension_noise": "relative"},
        "absolute": {},
    }
    mass: dict[str, list[float]] = {k: [] for k in cases}
    std: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(200):
        noisy = t + rng.normal(0.0, 1.0, t.shape) * 0.01 * t
        for key, kw in cases.items():
            est = estimate_payload(ROMP, poses, noisy, model="II", bounds=False, **kw)
            mass[key].append(est.mass)
            std[key].append(est.std_mass)
    ratio = {k: float(np.sqrt(np.mean(np.square(std[k]))) / np.std(mass[k], ddof=1)) for k in cases}
    assert ratio["known"] == pytest.approx(1.0, abs=0.05)
    assert ratio["resid"] == pytest.approx(1.0, abs=0.05)
    assert ratio["absolute"] < 0.95  # the optimistic std of the issue
    with pytest.raises(InvalidInputError) as err:
        estimate_payload(ROMP, poses, t, tension_noise="proportional")
    assert err.value.field == "tension_noise"


@pytest.mark.parametrize("noise", ["absolute", "relative"])
def test_negative_inertia_passes_are_refused_on_every_path(noise):
    """inertia_passes < 0 is bad input whichever path the sample takes (single static sample,
    batch, either noise model), not only on the generic path."""
    pose = ROMP.home_pose
    t = balancing_tensions(pose, 488.0, COM_M2, "I")[0]
    for poses, tensions in ((pose, t), (np.stack([pose, pose]), np.stack([t, t]))):
        with pytest.raises(InvalidInputError) as err:
            estimate_payload(ROMP, poses, tensions, inertia_passes=-1, tension_noise=noise)
        assert err.value.field == "inertia_passes"


def test_relative_noise_inertia_passes_remove_the_inertia_approximation():
    """With the relative noise model and a motion, inertia_passes re-evaluates the rotational
    inertia at the estimate like the absolute model does: noise-free tensions of a payload that
    follows models.dynamics' convention give its mass back exactly."""
    from models.dynamics import dynamic_wrench

    rng = np.random.default_rng(3)
    X = np.c_[
        rng.uniform(-0.3, 0.3, (6, 2)), rng.uniform(1.2, 1.8, 6), rng.uniform(-0.2, 0.2, (6, 3))
    ]
    acc = rng.uniform(-1.0, 1.0, (6, 6))
    wrench = -dynamic_wrench(ROMP, X, None, acc, mass=488.0, com=COM_M2, coriolis=False)
    t = balancing_tensions(X, 488.0, COM_M2, "I", wrench=wrench)
    kwargs = {"accelerations": acc, "tension_noise": "relative", "bounds": False}
    nominal = estimate_payload(ROMP, X, t, **kwargs)
    passes = estimate_payload(ROMP, X, t, inertia_passes=5, **kwargs)
    assert abs(passes.mass - 488.0) < abs(nominal.mass - 488.0)
    assert passes.mass == pytest.approx(488.0, rel=1e-6)


def _antithetic_bias(poses, t, rho, pairs, rng, **kw):
    """(bias [kg], its std error, the std error of a plain mean of 2·pairs runs) of the mass
    under relative noise ρ: antithetic pairs (e, −e) cancel every term linear in the noise, so
    the pair means measure the bias far more precisely than a plain Monte Carlo mean."""
    m = np.empty((pairs, 2))
    for k in range(pairs):
        e = rng.normal(0.0, 1.0, t.shape) * rho * t
        m[k] = [
            estimate_payload(ROMP, poses, t + s * e, model="II", bounds=False, **kw).mass
            for s in (1.0, -1.0)
        ]
    pair = m.mean(axis=1)
    return (
        float(pair.mean() - 615.0),
        float(pair.std(ddof=1) / np.sqrt(pairs)),
        float(m.std(ddof=1) / np.sqrt(m.size)),
    )


@pytest.mark.parametrize("rho", [0.01, 0.05])
def test_relative_noise_estimate_is_unbiased(rho):
    """The relative-noise estimator weights with the tensions its estimate predicts (iterated):
    on the reference case (615 kg, 5 poses, model II) its mass bias is below half a Monte Carlo
    standard error, scale known or estimated. Weighting with the measured tensions was biased
    low by −0.08 kg at 1 % (−1.2 standard errors of 120 runs) and −2.0 kg at 5 % (−6)."""
    rng = np.random.default_rng(5)
    n = 5
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(1.0, 2.0, n), rng.uniform(-0.15, 0.15, (n, 3))
    ]
    t = balancing_tensions(poses, 615.0, COM_M2, "II")
    table = {}
    for key, kw in (("known", {"tension_std": rho}), ("resid", {})):
        bias, se_bias, se = _antithetic_bias(
            poses, t, rho, 60, np.random.default_rng(11), tension_noise="relative", **kw
        )
        table[key] = (bias, se_bias, se)
        assert abs(bias) <= 0.5 * se
        assert se_bias < 0.1 * se  # the bias is resolved, not lost in the spread
    print(
        f"relative noise {rho:.0%}: "
        + ", ".join(
            f"{k} bias {b:+.4f} ± {sb:.4f} kg ({b / s:+.2f} SE)" for k, (b, sb, s) in table.items()
        )
    )


def test_relative_noise_series_is_unbiased():
    """The windowed series re-weights the same way: over a 5-sample window of the reference
    case, the mass of the last window is unbiased at 5 % noise (antithetic pairs)."""
    rng = np.random.default_rng(5)
    poses = np.c_[
        rng.uniform(-0.5, 0.5, (5, 2)), rng.uniform(1.0, 2.0, 5), rng.uniform(-0.15, 0.15, (5, 3))
    ]
    t = balancing_tensions(poses, 615.0, COM_M2, "II")
    r2 = np.random.default_rng(12)
    m = np.empty((40, 2))
    for k in range(40):
        e = r2.normal(0.0, 1.0, t.shape) * 0.05 * t
        for j, s in enumerate((1.0, -1.0)):
            series = estimate_payload_series(
                ROMP,
                poses,
                t + s * e,
                window=5,
                model="II",
                bounds=False,
                tension_std=0.05,
                tension_noise="relative",
            )
            m[k, j] = series.mass[-1]
    bias = float(m.mean(axis=1).mean() - 615.0)
    assert abs(bias) <= 0.5 * float(m.std(ddof=1) / np.sqrt(m.size))
