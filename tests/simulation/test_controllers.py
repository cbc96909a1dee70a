"""Controllers (Eq. 4.15, 4.19–4.36) on their own."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from simulation.controllers import DEG, PD, SML, SMLParameters, twisting_bounds, twisting_conditions


@given(st.floats(-1, 1), st.floats(-5, 5))
def test_pd_is_eq_4_15_in_degrees(e, ed):
    """τ_c = K_p e_q + K_d e_q̇ with Tab. 4.1 gains per degree."""
    pd = PD.thesis("romp")
    out = pd(np.full(8, e), np.full(8, ed), 0.002)
    assert np.allclose(out, 0.3 * e * DEG + 0.03 * ed * DEG)


def test_sml_linear_and_twisting_limits():
    """α = 1 at zero error (linear law u̇ = K1 σ + K2 σ̇); large errors give α = 0 (twisting,
    u̇ = K1 sign σ + K2 sign σ̇, Eq. 4.31)."""
    p = SMLParameters()
    c = SML(p, m=1, angle_unit="rad")
    c(np.zeros(1), np.zeros(1), 0.002)
    assert c.alpha[0] == pytest.approx(1.0)
    c = SML(p, m=1, angle_unit="rad")
    u = c(np.array([1e4]), np.array([0.0]), 0.002)
    assert c.alpha[0] == 0.0
    assert u[0] == pytest.approx(0.002 * (p.k1 + 0.0))  # σ̇ = 0 on the first call


def test_sml_reaches_the_sliding_phase_on_a_loaded_motor():
    """A motor J q̈ = d − τ with an unknown load d (our sign convention), from u = 0: after the
    reaching transient the error decays as e^(−λ t) (sliding phase ė = −λ e, §4.4.2; the
    thesis' λ = 0.15 gives its ≈ 20 s convergence), while PD keeps the static error d / K_p."""
    J, d, dt = 2.5e-3, 2.0, 0.002
    sml, pd = SML(m=1), PD(0.3, 0.03)
    hist = {}
    for name, ctrl in (("sml", sml), ("pd", pd)):
        q, qd = np.zeros(1), np.zeros(1)
        e = []
        for _ in range(int(40 / dt)):
            tau = ctrl(q, qd, dt)
            for _ in range(4):
                qd = qd + dt / 4 * (d - tau) / J
                q = q + dt / 4 * qd
            e.append(q[0])
        hist[name] = np.array(e)
    assert hist["pd"][-1] == pytest.approx(d / (0.3 * DEG), rel=0.02)
    e20, e38 = hist["sml"][int(20 / dt)], hist["sml"][int(38 / dt)]
    assert e38 / e20 == pytest.approx(np.exp(-0.15 * 18.0), rel=0.3)
    assert np.all(np.isfinite(hist["sml"]))


def test_twisting_conditions_report():
    """Eq. 4.33 with generous bounds hold; Eq. 4.36 fails with the Tab. 4.2 values
    (K1 ε_σ + K2 ε_σ̇ = 176 > K1 − K2 = 2), which we report rather than hide."""
    rep = twisting_conditions(SMLParameters(), a_M=1.0, b_m=10.0, b_M=11.0)
    assert rep.gains_ordered
    assert rep.reaching
    assert rep.twisting
    assert not rep.energy
    assert rep.energy_lhs == pytest.approx(176.0)
    assert not rep.all_hold
    bad = twisting_conditions(SMLParameters(), a_M=100.0, b_m=10.0, b_M=11.0)
    assert not bad.reaching


def test_twisting_bounds_from_a_record():
    J = np.full(8, 2.5e-3)
    rho = np.full(8, 0.0015)
    a_M, b_m, b_M = twisting_bounds(J, rho, 366.0, np.zeros((10, 8)), np.zeros((10, 8)))
    assert a_M == 0.0
    assert 0 < b_m < b_M
    assert b_M == pytest.approx(DEG / 2.5e-3)
