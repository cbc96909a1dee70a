"""Time-optimal, tension-feasible path following (``plan_path(..., timing="time_optimal")``)
on ROMP's pick-and-place path: feasible under an independent dense check and faster than the
fastest uniformly scaled feasible ruckig plan."""

from __future__ import annotations

import numpy as np
import pytest

from models.errors import InvalidInputError
from models.presets import preset
from solvers.trajectory import FeasibilityStatus, Limits, plan_path, reference_path, sample
from solvers.trajectory.checks import profile_extrema

ROMP = preset("romp")
ANGULAR = {"max_angular_velocity": 0.1, "max_angular_acceleration": 1.0, "max_angular_jerk": 10.0}


def _ruckig(path, lam):
    traj = plan_path(ROMP, path, Limits.uniform(0.5, 0.3 * lam, 1.0 * lam, **ANGULAR))
    return traj, sample(ROMP, traj, model="II", mass=366.0)


def test_time_optimal_path_beats_uniformly_scaled_ruckig() -> None:
    """One way, 366 kg, model II, 0.5 m/s per axis: ruckig with acceleration and jerk × 126
    is feasible (6.94 s) and × 130 is not; the time-optimal traversal takes 6.65 s (4.3 %
    faster), stays within 0.5 m/s and 10 m/s² per axis (exactly at the nodes, to 1e-4 between
    them) and is feasible at 10 001 instants."""
    path = reference_path("romp_pick_and_place_one_way")
    ok_traj, ok = _ruckig(path, 126.0)
    _, too_fast = _ruckig(path, 130.0)
    assert ok.feasibility is FeasibilityStatus.FEASIBLE
    assert too_fast.feasibility is FeasibilityStatus.INFEASIBLE
    traj = plan_path(
        ROMP,
        path,
        Limits.uniform(0.5, 10.0, 100.0, **ANGULAR),
        timing="time_optimal",
        model="II",
        mass=366.0,
    )
    assert traj.ok
    assert traj.duration < 0.97 * ok_traj.duration
    s = sample(
        ROMP,
        traj,
        times=np.linspace(0.0, traj.duration, 10001),
        model="II",
        mass=366.0,
        check_step=None,
    )
    assert s.feasibility is FeasibilityStatus.FEASIBLE
    assert np.abs(s.twist[:, :3]).max() <= 0.5 * (1 + 1e-4)  # limits hold at the nodes
    assert np.abs(s.acceleration[:, :3]).max() <= 10.0 * (1 + 1e-4)
    np.testing.assert_allclose(s.pose[-1], path.end, atol=1e-9)
    assert profile_extrema(traj.profile, traj.duration).position_max[0] == pytest.approx(
        path.length
    )


def test_unknown_timing_fails_loudly() -> None:
    with pytest.raises(InvalidInputError) as err:
        plan_path(
            ROMP, reference_path("rowc_line"), Limits.uniform(0.1, 0.2, 1.0), timing="fastest"
        )
    assert err.value.field == "timing"
