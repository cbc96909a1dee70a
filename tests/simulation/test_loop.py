"""Tension sources: in-process vs. the service's stream (fake, in-process ASGI, real socket)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from models.presets import preset
from simulation.loop import StreamSource
from simulation.scenarios import rowc_jet
from simulation.sources import InProcessSource, TensionQuery, TensionSource
from solvers.tension import distribute


class FakeStream:
    """What the service does with a stream message, without the network."""

    def __init__(self, robot: Any, model: str = "I") -> None:
        self.robot, self.model, self.states = robot, model, []

    def step(self, state: dict[str, Any]) -> dict[str, Any]:
        self.states.append(state)
        d = distribute(
            self.robot,
            state["pose"],
            external_wrench=state["external_wrench"],
            twist=state.get("twist"),
            acceleration=state.get("acceleration"),
            method=state["method"],
            nu=state["nu"],
            model=self.model,
        )
        return {
            "seq": len(self.states),
            "tensions": d.tensions.tolist(),
            "motor_torques": d.motor_torques.tolist(),
            "status": d.status.value,
            "feasible": d.feasible,
            "action": d.action,
            "compute_us": 12.0,
        }


@pytest.mark.parametrize(("robot_name", "model"), [("rowc", "I"), ("romp", "II")])
def test_stream_source_matches_in_process(robot_name, model):
    """Mass and controller force folded into the wire's external wrench give the same
    tensions as the in-process call."""
    robot = preset(robot_name)
    pose = robot.home_pose
    q = TensionQuery(
        pose,
        twist=np.r_[0.05, 0, 0, 0, 0, 0],
        acceleration=np.r_[0, 0.1, 0, 0, 0, 0],
        controller_force=np.r_[1.0, -2.0, 3.0, 0.1, 0, 0],
        mass=robot.platform.mass * 1.1,
        method="barycenter",
    )
    local = InProcessSource(robot, model=model).request(q)
    remote_src = StreamSource(FakeStream(robot, model), robot, model=model)
    remote = remote_src.request(q)
    assert isinstance(remote_src, TensionSource)
    assert np.allclose(local.tensions, remote.tensions, atol=1e-7)
    assert remote.feasible
    assert remote.action == "none"
    assert remote.compute_time == pytest.approx(12e-6)


def test_in_process_service_stream_drives_the_loop(tmp_path):
    """The closed loop through the real app (ASGI, in-process websocket) equals the in-process
    solver loop."""
    from fastapi.testclient import TestClient

    from cdpr_client import Client, InProcessTransport
    from service.app import create_app
    from service.settings import Settings

    app = create_app(
        Settings(db_path=tmp_path / "db.sqlite3", token="t0k", log_json=False, log_level="warning")
    )
    robot = preset("rowc")
    url = "/api/v1/robots/rowc/stream?encoding=msgpack"
    with (
        TestClient(app) as tc,
        Client("http://testserver", token="t0k", transport=tc._transport) as client,
        tc.websocket_connect(url, headers={"Authorization": "Bearer t0k"}) as ws,
    ):
        s = client.stream(
            "rowc", encoding="msgpack", deadline=None, transport=InProcessTransport(ws)
        )
        src = StreamSource(s, robot, model="I")
        remote = rowc_jet("barycenter", line=True, duration=0.3, source=src)
    local = rowc_jet(
        "barycenter", line=True, duration=0.3, source=InProcessSource(robot, model="I")
    )
    assert remote.feasible.all()
    assert np.abs(remote.pose - local.pose).max() < 1e-6
    assert np.abs(remote.tensions - local.tensions).max() < 1e-3


def test_late_reply_holds_previous_tensions():
    """A StreamTimeout after a good reply holds the previous tensions (status "late")."""
    from cdpr_client import StreamTimeout

    robot = preset("rowc")

    class Flaky(FakeStream):
        def step(self, state):
            if len(self.states) >= 1:
                self.states.append(state)
                raise StreamTimeout(len(self.states), 0.002)
            return super().step(state)

    src = StreamSource(Flaky(robot), robot)
    first = src.request(TensionQuery(robot.home_pose, method="barycenter"))
    late = src.request(TensionQuery(robot.home_pose, method="barycenter"))
    assert late.status == "late"
    assert np.array_equal(late.tensions, first.tensions)
    assert src.timeouts == 1


def test_demo_in_process():
    from simulation.scenarios import demo

    report = demo("rowc_jet", duration=1.0)
    assert report["source"] == "in-process"
    assert report["BM"]["dy_mm"] > report["SO-0.9"]["dy_mm"] > 0
