"""Trajectory tension checks with sagging cables (solvers.trajectory.sampling.sag_tensions):
every sample's tensions are the sagging statics of its cable wrench, the feedforward is from
the exit tensions the winches hold, and the sample count is bounded."""

from __future__ import annotations

import numpy as np
import pytest

from models.drives import tension_to_torque
from models.errors import InvalidInputError
from models.presets import preset, sagging_preset
from models.robot import Robot
from solvers import trajectory as tr
from solvers.tension.sag import distribute_sag
from solvers.trajectory import sampling


def _move(robot_name: str, offset: list[float]) -> tuple[Robot, tr.Trajectory]:
    robot = sagging_preset(robot_name)
    X0 = robot.home_pose
    state = tr.MotionState(pose=X0, twist=np.zeros(6), acceleration=np.zeros(6))
    traj = tr.plan_point_to_point(robot, state, X0 + np.array(offset), tr.Limits.of(2.0, 1.0, 5.0))
    assert traj.ok
    return robot, traj


def test_samples_are_the_sagging_statics_of_their_wrench() -> None:
    """camera4 moving 5 m: at every sample the anchor tensions are distribute_sag's for the
    sample's cable wrench (w = −b, dynamics included) to 1e-9 N, the feedforward (no
    friction) is the exit tensions' torque; the margins are over both cable ends."""
    robot, traj = _move("camera4", [5.0, 3.0, 2.0, 0, 0, 0])
    s = tr.sample(robot, traj, 0.5, "I", friction=False)
    assert s.feasibility is tr.FeasibilityStatus.FEASIBLE
    for k in range(s.n):
        d = distribute_sag(robot, s.pose[k], wrench=-s.cable_wrench[k], model="I")
        assert d.cables is not None
        np.testing.assert_allclose(s.tensions[k], d.distribution.tensions, rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            s.feedforward_torques[k],
            tension_to_torque(robot, d.cables.catenary.tension_exit),
            rtol=1e-12,
        )
        ends = np.concatenate([d.cables.catenary.tension_anchor, d.cables.catenary.tension_exit])
        lo, hi = np.tile(robot.t_min, 2), np.tile(robot.t_max, 2)
        assert s.margins[k] == pytest.approx(min((ends - lo).min(), (hi - ends).min()))
    # the accelerating samples pull harder than the static ones: the dynamics are in b
    assert not np.allclose(s.tensions[1], s.tensions[0])


def test_a_straight_robot_keeps_its_vectorised_check() -> None:
    """The hook only takes catenary robots: the straight preset's sampled tensions differ."""
    robot, traj = _move("camera4", [5.0, 3.0, 2.0, 0, 0, 0])
    straight = tr.sample(preset("camera4"), traj, 0.5, "I")
    sag = tr.sample(robot, traj, 0.5, "I")
    assert np.all(sag.tensions > straight.tensions)  # the cables' own weight


def test_sample_count_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    robot, traj = _move("camera4", [5.0, 3.0, 2.0, 0, 0, 0])
    monkeypatch.setattr(sampling, "MAX_SAG_SAMPLES", 5)
    with pytest.raises(InvalidInputError) as err:
        tr.sample(robot, traj, 0.5, "I")
    assert err.value.field == "period"
    assert "catenary" in err.value.message
