"""Closed-loop behaviour of the architectures on short horizons (thesis §4.5–4.7, §5.3–5.4)."""

from __future__ import annotations

import numpy as np
import pytest

from simulation.architectures import Architecture
from simulation.controllers import PD, SML
from simulation.loop import run
from simulation.scenarios import (
    ROMP_A,
    emergency_stop,
    hand_push,
    hold_reference,
    initial_motor_positions,
    romp_robot,
    rowc_jet,
)
from simulation.simulator import Simulator
from simulation.statistics import jet_summary

X_A = np.r_[ROMP_A, 0, 0, 0]


def _hold(name: str, mass: float, ff_mass: float, duration: float = 2.0, controller=None):
    robot = romp_robot()
    ctrl_robot = robot.with_platform(robot.platform.with_mass(366.0))
    arch = Architecture(name, ctrl_robot, controller or PD.thesis("romp"), feedforward_mass=ff_mass)
    sim = Simulator(
        robot, pose=X_A, mass=mass, motor_positions=initial_motor_positions(ctrl_robot, X_A)
    )
    rec = run(sim, arch, hold_reference(X_A, duration))
    tail = slice(-250, None)
    err = np.degrees(np.abs(rec.error[tail])).mean(axis=0)  # steady |e_q| per motor [deg]
    z = (rec.pose[tail, 2] - X_A[2]).mean()
    return err, z, rec


def test_pc1_pd_static_error_grows_with_payload():
    """PC1-PD: e_q = τ/K_p, so the static joint error grows with the load (Fig. 4.15)."""
    errs = [_hold("PC1", m, 366.0)[0].mean() for m in (266.0, 366.0, 615.0)]
    assert errs[0] < errs[1] < errs[2]
    assert errs[2] > 1.8 * errs[0]
    assert 2.0 < errs[2] < 20.0  # degrees, the thesis' range (11° max for MPM2)


def test_pc2_removes_static_error_when_mass_known():
    """PC2 with the true mass in the feedforward (PC2+) leaves ≪ the PC1 error; with the
    platform mass only (MPM2 carried) part of the error remains (Fig. 4.18)."""
    pc1 = _hold("PC1", 615.0, 366.0)[0].mean()
    pc2_wrong = _hold("PC2", 615.0, 366.0)[0].mean()
    pc2_known = _hold("PC2+", 615.0, 615.0)[0].mean()
    assert pc2_known < 0.1 * pc1
    assert pc2_known < pc2_wrong < pc1


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_pce_makes_height_independent_of_payload():
    """PC2+ sags with the load (elasticity, ≈ 10–20 mm between 366 and 615 kg); PCE keeps the
    height within 4 mm (Fig. 4.34)."""
    z_pc2 = [_hold("PC2+", m, m, 4.0)[1] for m in (366.0, 615.0)]
    z_pce = [_hold("PCE", m, m, 4.0)[1] for m in (366.0, 615.0)]
    assert z_pc2[0] - z_pc2[1] > 0.008
    assert abs(z_pce[0] - z_pce[1]) < 0.004
    assert max(abs(z) for z in z_pce) < 0.004


def test_sml_holds_without_feedforward_mass():
    """PC2+-SML at rest keeps the joint errors small (sliding phase around σ = 0)."""
    err, _, rec = _hold("PC2+", 366.0, 366.0, 2.0, controller=SML(m=8))
    assert err.max() < 2.0
    assert np.all(np.isfinite(rec.alpha[-1]))
    assert np.nanmin(rec.alpha) >= 0.0
    assert np.nanmax(rec.alpha) <= 1.0


def test_so_beats_bm_under_the_jet_and_improves_with_nu():
    """ROWC TC2-PD holding p_0 under the 30 N jet: the y displacement decreases from BM (ν = 0)
    through IS(0.5) to IS(0.9) and SO (§4.6–4.7, Fig. 4.42)."""
    dy = {}
    for label, method, nu in (
        ("BM", "barycenter", 0.0),
        ("IS05", "intermediate", 0.5),
        ("IS09", "intermediate", 0.9),
        ("SO", "sotda_corners", 0.0),
    ):
        s = jet_summary(rowc_jet(method, nu, line=False, duration=1.5, jet_start=0.2), settle=0.5)
        assert s["all_feasible"]
        dy[label] = s["dy_mm"]
    assert dy["BM"] > 0
    assert dy["BM"] > dy["IS05"] > dy["IS09"] >= dy["SO"] - 1e-3


def test_immediate_stop_peaks_higher_and_travels_less_than_soft_stop():
    """§5.3 (MPNC, 0.4 m/s): brakes → short travel, large tension peak; 500 ms constant-jerk
    deceleration → ≈ 100 mm, small peak."""
    _, imm = emergency_stop("immediate")
    _, soft = emergency_stop("soft")
    assert imm["peak_tension_increase"] > 2 * soft["peak_tension_increase"]
    assert imm["travel"] < 0.3 * soft["travel"]
    assert soft["travel"] == pytest.approx(0.1, abs=0.01)
    assert soft["peak_tension_increase"] < 0.3


def test_tc2_keeps_tensions_in_bounds_until_polygon_empties():
    """§5.4: a growing push along −y; the TDA tensions stay in [t_min, t_max] until no
    distribution exists, then the emergency stop is raised and the brakes engage."""
    rec = hand_push(duration=8.0, rate=25.0)
    robot_lo, robot_hi = 10.0, 150.0
    assert np.isfinite(rec.stop_time)
    k = int(round(rec.stop_time / 0.002))
    dist = rec.distribution[:k]
    assert np.all(dist >= robot_lo - 1e-6)
    assert np.all(dist <= robot_hi + 1e-6)
    assert not rec.feasible[k]
    true = rec.tensions[100:k]
    assert true.min() > robot_lo - 5.0
    assert true.max() < robot_hi + 5.0
    # after the stop the controller outputs nothing and the motors are locked
    assert np.all(rec.torque[k + 1 :] == 0.0)


def test_pc3_estimates_the_mass_and_removes_the_static_error():
    """PC3: the real-time estimate (force sensors, W at X_d, model II) finds ≈ 615 kg although
    the feedforward was configured with 366 kg, and the joint error drops like PC2+ (§4.5.3)."""
    err_pc2, _, _ = _hold("PC2", 615.0, 366.0)
    err_pc3, _, rec = _hold("PC3", 615.0, 366.0)
    assert rec.mass_estimate[-1] == pytest.approx(615.0, rel=0.02)
    assert err_pc3.mean() < 0.1 * err_pc2.mean()
