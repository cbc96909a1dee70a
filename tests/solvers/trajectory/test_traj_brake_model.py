"""Immediate stop with drive-train compliance, brake engagement, dead lengths and sensor
bandwidth (thesis §5.3.2: 266 kg at 0.4 m/s, ≈7 mm, tension peaks up to +66 %)."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.kinematics import cable_lengths
from models.presets import preset
from solvers.trajectory import (
    STOP_MODELS,
    MotionState,
    StopModel,
    plan_emergency_stop,
    simulate_elastic,
    stop_model,
)
from solvers.trajectory.estop import _brake_command, initial_tensions

ROMP_266 = preset("romp").with_platform(preset("romp").platform.with_mass(266.0))
STATE = MotionState(np.array([0.0, 0.0, 1.0, 0, 0, 0]), np.array([0.0, -0.4, 0, 0, 0, 0]))

# the sensitivity table of docs/trajectory.md (examples/03_trajectories.py prints it):
# (drive stiffness k_d [N/m], brake engagement time [s], dead length [m])
TABLE = [(kd, tb, 0.0) for kd in (float("inf"), 4e5, 1e5, 5e4) for tb in (0.0, 0.02)] + [
    (float("inf"), 0.0, 3.0),
    (1e5, 0.0, 3.0),
]


def _immediate(**kw):  # type: ignore[no-untyped-def]
    return plan_emergency_stop(ROMP_266, STATE, "immediate", elastic_duration=0.35, **kw).elastic


def _soft(**kw):  # type: ignore[no-untyped-def]
    return plan_emergency_stop(
        ROMP_266,
        STATE,
        "window",
        10.0,
        10.0,
        0.5,
        feasibility=False,
        elastic=True,
        elastic_duration=0.6,
        **kw,
    ).elastic


def test_neutral_defaults_are_the_previous_model() -> None:
    assert stop_model("neutral") == StopModel(
        name="neutral", description=STOP_MODELS["neutral"].description
    )
    e = _immediate()
    assert e.peak_increase == pytest.approx(1.605, abs=0.01)
    assert e.stop_distance == pytest.approx(0.0071, abs=3e-4)
    assert e.sensor_peak_increase == e.peak_increase  # ideal sensor
    lengths = cable_lengths(ROMP_266, STATE.pose, "I")
    np.testing.assert_allclose(
        e.line_stiffness, ROMP_266.stiffness_coefficients / lengths, rtol=2e-3
    )  # E S / l0, l0 = l / (1 + t0 / E S)


def test_series_drive_compliance() -> None:
    t0 = initial_tensions(ROMP_266, STATE, "I", None)
    rigid = simulate_elastic(ROMP_266, STATE.pose, np.zeros(6), t0, duration=0.01)
    kd = 2e5
    soft = simulate_elastic(
        ROMP_266, STATE.pose, np.zeros(6), t0, duration=0.01, drive_stiffness=kd
    )
    np.testing.assert_allclose(
        1 / soft.line_stiffness, 1 / rigid.line_stiffness + 1 / kd, rtol=1e-3
    )  # l0 shrinks slightly by the drive deflection
    assert soft.first_mode_frequency < rigid.first_mode_frequency
    # still in equilibrium at rest
    np.testing.assert_allclose(soft.tensions[-1], t0, rtol=1e-7)
    dead = simulate_elastic(ROMP_266, STATE.pose, np.zeros(6), t0, duration=0.01, dead_lengths=3.0)
    assert np.all(dead.line_stiffness < rigid.line_stiffness)
    np.testing.assert_allclose(dead.tensions[-1], t0, rtol=1e-7)


@pytest.mark.parametrize(("profile", "fraction"), [("torque_ramp", 2 / 3), ("constant", 1 / 2)])
def test_brake_profiles_winch_travel(profile: str, fraction: float) -> None:
    cmd = _brake_command(ROMP_266, STATE, 0.05, profile)
    assert cmd is not None
    rate0 = cmd(0.0)[1]
    d_end, r_end = cmd(0.05)
    np.testing.assert_allclose(d_end, rate0 * 0.05 * fraction, atol=1e-15)
    np.testing.assert_allclose(r_end, 0.0, atol=1e-15)
    np.testing.assert_allclose(cmd(1.0)[0], d_end, atol=1e-15)
    # continuity of the winch position at the engagement end
    np.testing.assert_allclose(cmd(0.05 - 1e-7)[0], d_end, atol=1e-7)


def test_thesis_fit_reproduces_measured_figures() -> None:
    """Named fit: travel 5–10 mm and the measured (sensor) tension peak within ±20 % of
    +66 %. The true cable peak is larger (documented)."""
    fit = stop_model("romp_thesis_fit")
    assert fit.drive_stiffness < float("inf")
    assert fit.sensor_time_constant > 0
    assert "fitted" in fit.description
    e = plan_emergency_stop(ROMP_266, STATE, "immediate", stop_model="romp_thesis_fit").elastic
    assert e is not None
    assert 0.005 <= e.stop_distance <= 0.010
    assert 0.66 * 0.8 <= e.sensor_peak_increase <= 0.66 * 1.2
    assert e.peak_increase > e.sensor_peak_increase
    # explicit keywords override the set's fields
    e2 = plan_emergency_stop(
        ROMP_266,
        STATE,
        "immediate",
        stop_model="romp_thesis_fit",
        sensor_time_constant=0.0,
        elastic_duration=0.3,
    ).elastic
    assert e2 is not None
    assert e2.sensor_peak_increase == e2.peak_increase


@pytest.mark.parametrize(("kd", "dead"), sorted({(kd, dead) for kd, _, dead in TABLE}))
def test_immediate_is_harsher_and_shorter_than_500ms_for_all_table_sets(
    kd: float, dead: float
) -> None:
    soft = _soft(drive_stiffness=kd, dead_lengths=dead)
    assert soft is not None
    for kd_, tb, dead_ in TABLE:
        if (kd_, dead_) != (kd, dead):
            continue
        hard = _immediate(drive_stiffness=kd, brake_time=tb, dead_lengths=dead)
        assert hard.peak_increase > soft.peak_increase
        assert hard.stop_distance < soft.stop_distance


def test_ordering_holds_for_the_named_sets() -> None:
    for name in STOP_MODELS:
        soft, hard = _soft(stop_model=name), _immediate(stop_model=name)
        assert hard.peak_increase > soft.peak_increase
        assert hard.sensor_peak_increase > soft.sensor_peak_increase
        assert hard.stop_distance < soft.stop_distance


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"drive_stiffness": 0.0}, "drive_stiffness"),
        ({"drive_stiffness": float("nan")}, "drive_stiffness"),
        ({"dead_lengths": -1.0}, "dead_lengths"),
        ({"brake_time": -0.1}, "brake_time"),
        ({"brake_profile": "magic"}, "brake_profile"),
        ({"stop_model": "nope"}, "stop_model"),
        ({"sensor_time_constant": -1.0}, "sensor_time_constant"),
        ({"damping_ratio": float("inf")}, "damping_ratio"),
    ],
)
def test_invalid_brake_model_parameters(kwargs, field) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError) as err:
        plan_emergency_stop(ROMP_266, STATE, "immediate", elastic_duration=0.01, **kwargs)
    assert err.value.field == field
