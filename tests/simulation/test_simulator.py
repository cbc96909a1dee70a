"""Plant physics: equilibrium, damping, integration step, consistency with models/."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from models.dynamics import coriolis_wrench, spatial_inertia
from models.kinematics import cable_geometry, wrench_matrix
from models.presets import preset
from models.statics import gravity_wrench
from simulation.scenarios import ROMP_A, initial_motor_positions, romp_robot
from simulation.simulator import PlantParameters, SensorNoise, Simulator, highest_frequency


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_rest_under_computed_tensions_stays_at_rest(name):
    """Wound for its computed tensions and held by ρ t, the platform does not move (1 s)."""
    robot = preset(name)
    sim = Simulator(robot)
    X0 = sim.pose
    W = wrench_matrix(robot, X0, sim.model)
    assert np.abs(W @ sim.tensions + gravity_wrench(robot, X0)).max() < 1e-6
    for _ in range(500):
        sim.step(sim.hold_torques)
    assert np.abs(sim.pose - X0).max() < 1e-9
    assert np.abs(sim.twist).max() < 1e-9


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_free_oscillation_decays(name):
    """A velocity kick on the braked-motor plant rings down, it never grows."""
    sim = Simulator(preset(name))
    z0 = sim.p[2]
    sim.brake()
    sim.vw[2] = 0.02
    amp = []
    for _ in range(4):  # 4 windows of 0.5 s
        zs = []
        for _ in range(250):
            sim.step(np.zeros(sim.robot.m))
            zs.append(sim.p[2] - z0)
        amp.append(np.ptp(zs))
    assert all(b < a for a, b in zip(amp, amp[1:]))
    assert amp[-1] < 0.3 * amp[0]


def test_undamped_oscillation_does_not_grow():
    """Without structural damping and friction the symplectic step keeps the amplitude bounded."""
    robot = preset("romp")
    sim = Simulator(robot, params=PlantParameters(cable_damping=0.0))
    sim.brake()
    z0 = sim.p[2]
    sim.vw[2] = 0.01
    zs = []
    for _ in range(1000):
        sim.step(np.zeros(robot.m))
        zs.append(sim.p[2] - z0)
    zs = np.abs(np.array(zs))
    assert zs[-250:].max() < 1.05 * zs[:250].max()


def test_step_is_well_below_stability_limit():
    """ω_max · dt ≪ 2 for both robots with the default 0.5 ms step (stiff cables, §2.4)."""
    dt = PlantParameters().step
    for name in ("romp", "rowc"):
        assert highest_frequency(preset(name)) * dt < 0.3
    assert highest_frequency(romp_robot(), mass=266.0) * dt < 0.3


def test_halving_the_step_changes_little():
    """Convergence: 0.5 ms vs 0.25 ms sub-steps give the same ring-down within 2 %."""
    out = []
    for dt in (5e-4, 2.5e-4):
        sim = Simulator(preset("romp"), params=PlantParameters(step=dt))
        sim.vw[1] = 0.02
        zs = []
        for _ in range(200):
            sim.step(sim.hold_torques)
            zs.append(sim.p.copy())
        out.append(np.array(zs))
    ref = np.abs(out[1] - out[1][0]).max()
    assert np.abs(out[0] - out[1]).max() < 0.02 * ref


def test_pulley_tangent_points_match_models_kinematics():
    robot = preset("romp")
    sim = Simulator(robot)
    rng = np.random.default_rng(3)
    for _ in range(5):
        X = robot.home_pose + np.r_[rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.1, 0.1, 3)]
        geom = cable_geometry(robot, X, "II")
        exits, wrap = sim._pulley_exits(np.asarray(X[:3]) + robot.anchor_points @ geom.rotation.T)
        assert np.allclose(exits, geom.exit_points, atol=1e-12)
        assert np.allclose(wrap, geom.wrap_lengths, atol=1e-12)


@given(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.3, 0.3))
def test_platform_dynamics_match_models_dynamics(a, b, c):
    """𝕀_p⁻¹, C v and w_g used by the plant equal models.dynamics / models.statics."""
    robot = preset("romp")
    com = np.array([0.05, -0.02, 0.1])
    sim = Simulator(robot, pose=robot.home_pose + np.r_[0, 0, 0, a, b, c], mass=488.0, com=com)
    sim.vw[3:] = [0.3, -0.2, 0.1]
    sim._refresh()
    X = sim.pose
    M = spatial_inertia(robot, X, mass=488.0, com=com)
    assert np.allclose(sim._fast.Minv @ M, np.eye(6), atol=1e-9)
    assert np.allclose(sim._fast.bias, coriolis_wrench(robot, X, sim.twist, mass=488.0, com=com))
    assert np.allclose(sim._fast.gravity, gravity_wrench(robot, X, mass=488.0, com=com))


def test_settle_gives_elastic_sag_growing_with_mass():
    """Motors at q_d(A): the platform hangs below A, more with more payload (≈ 10 mm / 250 kg)."""
    robot = romp_robot()
    X = np.r_[ROMP_A, 0, 0, 0]
    q0 = initial_motor_positions(robot, X)
    sags = []
    for m in (366.0, 615.0):
        sim = Simulator(robot, pose=X, mass=m, motor_positions=q0)
        assert np.abs(sim.static_residual()).max() < 1e-3
        sags.append(sim.pose[2] - X[2])
    assert sags[1] < sags[0] < 0
    assert 0.005 < sags[0] - sags[1] < 0.03


def test_payload_drop_rings_down_within_two_seconds():
    """Fig. 2.18: dropping M2 (615 → 366 kg) under PC2-PD excites oscillations damped in < 2 s."""
    from simulation.architectures import Architecture
    from simulation.controllers import PD
    from simulation.loop import run
    from simulation.scenarios import hold_reference

    robot = romp_robot()
    X = np.r_[ROMP_A, 0, 0, 0]
    sim = Simulator(robot, pose=X, mass=615.0, motor_positions=initial_motor_positions(robot, X))
    arch = Architecture("PC2", robot, PD.thesis("romp"), feedforward_mass=366.0)
    rec = run(sim, arch, hold_reference(X, 2.6), events=[(0.5, lambda s: s.set_payload(366.0))])
    z = rec.pose[:, 2]
    first = np.ptp(z[250:350])
    last = np.ptp(z[-100:])
    assert first > 0.005  # a real jolt (≈ 2 cm)
    assert last < 0.1 * first


def test_brake_freezes_motors_and_noise_is_seeded():
    robot = preset("rowc")
    a = Simulator(robot, noise=SensorNoise(position=1e-3, tension=1.0, seed=7))
    b = Simulator(robot, noise=SensorNoise(position=1e-3, tension=1.0, seed=7))
    assert np.array_equal(a.measure().q, b.measure().q)
    assert not np.array_equal(a.measure().tensions, a.robot.pretension)
    a.brake()
    q0 = a.q.copy()
    for _ in range(10):
        a.step(np.ones(robot.m))
    assert np.array_equal(a.q, q0)
