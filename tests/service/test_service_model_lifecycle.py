"""The model follows the robot: a calibration applied becomes the next robot version,
a payload estimate becomes the current payload, a running stream switches at a message boundary,
and every answer names the model that computed it.

End to end on ROMP: the calibration experiment is simulated on a *perturbed* ROMP (exit points
moved by up to 10 mm, the six frame-defining coordinates kept), calibrated through the service,
applied; the new version's cable lengths must match the perturbed robot's. Then a 488 kg platform
(ROMP with plates) is estimated from simulated tensions, set as the payload, and an open stream
must switch to the 488 kg distribution with no reply lost or reordered."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.kinematics import cable_lengths
from models.payload import payload, with_payload
from models.presets import preset
from solvers.estimation.calibration import DEFAULT_FIXED, parse_fixed
from solvers.estimation.calibration_sim import simulate_calibration_data
from solvers.tension import distribute
from tests.testlib import wait_until

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
ROBOT = "romp-cell"
HOME = [0.0, -0.12, 1.5175, 0.0, 0.0, 0.0]


def _wait(client: TestClient, job_id: str) -> dict[str, Any]:
    return wait_until(
        lambda: (
            (i := client.get(f"/api/v1/jobs/{job_id}").json())["state"]
            in ("succeeded", "failed", "cancelled")
            and i
        ),
        f"job {job_id} finished",
        poll=0.1,
    )


def _calibrate(
    client: TestClient,
    data: Any,
    known_orientations: bool,
    encoder_noise: float | None = None,
    robot: str = ROBOT,
) -> dict[str, Any]:
    body: dict[str, Any] = {
        "data": {
            "delta_lengths": data.delta_lengths.tolist(),
            "pose_guesses": data.pose_guesses.tolist(),
            "initial_lengths_guess": data.initial_lengths_guess.tolist(),
            "exit_points_guess": data.exit_points_guess.tolist(),
        },
        "model": "M1",
        "known_orientations": known_orientations,
    }
    if encoder_noise is not None:
        body["data"]["encoder_noise"] = encoder_noise
    r = client.post(f"/api/v1/robots/{robot}/calibration/jobs", json=body, headers=AUTH)
    assert r.status_code == 202, r.text
    info = _wait(client, r.json()["id"])
    assert info["state"] == "succeeded", info
    cals = client.get(f"/api/v1/robots/{robot}/calibrations").json()["calibrations"]
    return [c for c in cals if c["job_id"] == r.json()["id"]][0]  # type: ignore[no-any-return]


@pytest.fixture(scope="module")
def perturbed() -> Any:
    base = preset("romp")
    A = np.array(base.exit_points, dtype=float)
    delta = np.random.default_rng(1).uniform(-0.01, 0.01, A.shape)
    delta.ravel()[list(parse_fixed(DEFAULT_FIXED, base.m))] = 0.0  # they define the frame
    return replace(base, exit_points=A + delta), delta


def test_calibration_applied_becomes_the_next_version(client: TestClient, perturbed: Any) -> None:
    true_robot, delta = perturbed
    definition = copy.deepcopy(client.get("/api/v1/robots/romp").json()["definition"])
    definition["name"] = ROBOT
    assert (
        client.post("/api/v1/robots", json={"definition": definition}, headers=AUTH).status_code
        == 201
    )
    sim = simulate_calibration_data("M1", robot=true_robot, seed=3)
    good = _calibrate(client, sim.data, known_orientations=True)
    assert good["result"]["status"] == "converged"
    url = f"/api/v1/robots/{ROBOT}/calibrations/{good['id']}/apply"
    r = client.post(url, json={"reason": "commissioning 2026-12"}, headers=AUTH)
    assert r.status_code == 200, r.text
    new = r.json()["robot"]
    assert new["version"] == 2
    assert new["provenance"]["source"] == "calibration"
    assert new["provenance"]["calibration_id"] == good["id"]
    assert new["provenance"]["identifiability"] == "ok"
    assert new["provenance"]["reason"] == "commissioning 2026-12"
    # the diff names every moved exit-point coordinate, in mm
    changes = {c["field"]: c for c in r.json()["changes"]}
    for i, j in zip(*np.nonzero(np.abs(delta) > 1e-9)):
        c = changes[f"cables[{i}].exit_point[{j}]"]
        assert c["delta_mm"] == pytest.approx(1e3 * delta[i, j], abs=1e-6)
    diff = client.get(f"/api/v1/robots/{ROBOT}/versions/1/diff/2").json()
    assert {c["field"] for c in diff["changes"]} == set(changes)
    # the new version computes the perturbed robot's cable lengths (to calibration accuracy)
    test_poses = [[0.3, -0.5, 1.2, 0.05, -0.03, 0.1], [-0.6, 1.1, 1.8, 0.0, 0.08, -0.05], HOME]
    r = client.post(
        f"/api/v1/robots/{ROBOT}/cable-lengths", json={"poses": test_poses, "model": "I"}
    )
    assert r.status_code == 200
    assert r.headers["X-CDPR-Model"] == f"{ROBOT}@2+p0"
    lengths = np.array(r.json()["lengths"])
    assert np.abs(lengths - cable_lengths(true_robot, np.array(test_poses), "I")).max() < 1e-9
    # refused: the same calibration again (it ran on version 1, the robot is at 2) ...
    r = client.post(url, json={}, headers=AUTH)
    assert r.status_code == 409
    assert r.json()["error"]["field"] == "allow_version_change"
    # no single flag skips every check: the old one is an unknown field
    assert client.post(url, json={"force": True}, headers=AUTH).status_code == 422
    # lifting another check does not lift this one
    r = client.post(
        url, json={"allow_poorly_determined": True, "allow_not_converged": True}, headers=AUTH
    )
    assert r.status_code == 409
    # ... and a calibration whose exit points are poorly determined (orientations unknown)
    poor = _calibrate(client, sim.data, known_orientations=False)
    assert any(p.startswith("A") for p in poor["result"]["poorly_determined"])
    url = f"/api/v1/robots/{ROBOT}/calibrations/{poor['id']}/apply"
    r = client.post(url, json={}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "allow_poorly_determined"
    assert "poorly determined" in r.json()["error"]["message"]
    r = client.post(url, json={"allow_version_change": True}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "allow_poorly_determined"
    r = client.post(url, json={"allow_poorly_determined": True, "reason": "test"}, headers=AUTH)
    assert r.status_code == 200
    assert r.json()["robot"]["version"] == 3
    assert r.json()["robot"]["provenance"]["overrides"] == ["allow_poorly_determined"]
    # rollback to the good calibration: a new version equal to version 2
    r = client.post(
        f"/api/v1/robots/{ROBOT}/rollback", json={"to_version": 2, "reason": "x"}, headers=AUTH
    )
    assert r.status_code == 200
    assert r.json()["version"] == 4
    assert r.json()["provenance"]["rollback_to"] == 2
    assert client.get(f"/api/v1/robots/{ROBOT}/versions/2/diff/4").json()["changes"] == []
    versions = client.get(f"/api/v1/robots/{ROBOT}/versions").json()["versions"]
    assert [v["version"] for v in versions] == [1, 2, 3, 4]  # immutable history
    # scopes: applying needs a token
    assert client.post(f"/api/v1/robots/{ROBOT}/rollback", json={"to_version": 1}).status_code in (
        401,
        403,
    )


@pytest.mark.parametrize("noise", [1e-6, 1e-5, 2.5e-4])
def test_noisy_calibration_applies_without_override(
    client: TestClient, perturbed: Any, noise: float
) -> None:
    """Encoder noise of 1 µm, 10 µm and 0.25 mm, stated in the request: the calibration
    converges at its noise floor and applies with no override; the new version's lengths are
    as accurate as the noise allows. Stating a tenth of the noise makes it 'stationary', which
    only allow_not_converged lifts."""
    true_robot, _ = perturbed
    name = f"romp-noise-{round(noise * 1e7)}"
    definition = copy.deepcopy(client.get("/api/v1/robots/romp").json()["definition"])
    definition["name"] = name
    assert (
        client.post("/api/v1/robots", json={"definition": definition}, headers=AUTH).status_code
        == 201
    )
    sim = simulate_calibration_data("M1", robot=true_robot, seed=3, encoder_noise=noise)
    cal = _calibrate(client, sim.data, True, encoder_noise=noise, robot=name)
    res = cal["result"]
    assert res["status"] == "converged"
    assert res["encoder_noise"] == noise
    assert res["residual_std"] <= res["noise_limit"] < 1.3 * noise
    r = client.post(f"/api/v1/robots/{name}/calibrations/{cal['id']}/apply", json={}, headers=AUTH)
    assert r.status_code == 200, r.text
    assert r.json()["robot"]["provenance"]["overrides"] == []
    A = np.array([c["exit_point"] for c in r.json()["robot"]["definition"]["cables"]])
    assert np.abs(A - true_robot.exit_points).max() < 60 * noise
    under = _calibrate(client, sim.data, True, encoder_noise=noise / 10, robot=name)
    assert under["result"]["status"] == "stationary"
    url = f"/api/v1/robots/{name}/calibrations/{under['id']}/apply"
    r = client.post(url, json={"allow_version_change": True}, headers=AUTH)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "allow_not_converged"


def _simulated_tensions(robot: Any, poses: list[list[float]]) -> list[list[float]]:
    """Barycenter tensions with the robot's own geometric model (the service's default)."""
    return [
        distribute(robot, p, method="barycenter", model=robot.own_model).tensions.tolist()
        for p in poses
    ]


def test_payload_estimate_switches_a_running_stream(client: TestClient) -> None:
    if client.get(f"/api/v1/robots/{ROBOT}").status_code == 404:  # run alone
        definition = copy.deepcopy(client.get("/api/v1/robots/romp").json()["definition"])
        definition["name"] = ROBOT
        client.post("/api/v1/robots", json={"definition": definition}, headers=AUTH)
    nominal = client.get(f"/api/v1/robots/{ROBOT}/model").json()
    assert nominal["payload"] is None
    assert nominal["total_mass"] == pytest.approx(366.0)
    rv = nominal["robot_version"]
    # the plates: a 488 kg platform, measured at tilted poses (the CoM is observable)
    base = client.get(f"/api/v1/robots/{ROBOT}").json()
    from models.definition import robot_from_dict

    robot = robot_from_dict(base["definition"])
    heavy = with_payload(robot, payload(122.0))
    poses = [[0.2 * k - 0.4, 0.1 * k - 0.5, 1.4, 0.08 * (-1) ** k, 0.06, 0.0] for k in range(6)]
    est = client.post(
        f"/api/v1/robots/{ROBOT}/estimation/payload",
        json={"poses": poses, "tensions": _simulated_tensions(heavy, poses)},
    )
    assert est.status_code == 200, est.text
    m_hat = est.json()["mass"]
    assert m_hat == pytest.approx(488.0, rel=1e-9)
    com_hat = [c if c is not None else 0.0 for c in est.json()["com"]]
    pose = [0.1, -0.2, 1.5, 0.0, 0.0, 0.0]
    with client.websocket_connect(f"/api/v1/robots/{ROBOT}/stream", headers=AUTH) as ws:
        replies = []
        for seq in range(1, 6):
            ws.send_json({"seq": seq, "pose": pose})
            replies.append(ws.receive_json())
        r = client.put(
            f"/api/v1/robots/{ROBOT}/payload",
            headers=AUTH,
            json={"estimate": {"mass": m_hat, "com": com_hat}, "reason": "plates mounted"},
        )
        assert r.status_code == 200, r.text
        assert r.json()["version"] == 1
        assert r.json()["mass"] == pytest.approx(122.0, abs=1e-6)
        assert r.json()["provenance"]["source"] == "estimate"
        for seq in range(6, 11):
            ws.send_json({"seq": seq, "pose": pose})
            replies.append(ws.receive_json())
    assert [r["seq"] for r in replies] == list(range(1, 11))  # none lost, none reordered
    tags = [r["model"] for r in replies]
    assert tags == [f"{ROBOT}@{rv}+p0"] * 5 + [f"{ROBOT}@{rv}+p1"] * 5
    assert [r.get("model_changed", False) for r in replies] == [False] * 5 + [True] + [False] * 4
    light = distribute(robot, pose, method="barycenter", model=robot.own_model).tensions
    loaded = distribute(heavy, pose, method="barycenter", model=heavy.own_model).tensions
    for r in replies[:5]:
        assert np.allclose(r["tensions"], light, atol=1e-6)
    for r in replies[5:]:
        assert np.allclose(r["tensions"], loaded, atol=1e-3)
    # REST computes with it too, and says so
    d = client.post(f"/api/v1/robots/{ROBOT}/distribute", json={"pose": pose})
    assert d.headers["X-CDPR-Model"] == f"{ROBOT}@{rv}+p1"
    assert np.allclose(d.json()["tensions"], loaded, atol=1e-3)
    # a stream pinned to the old model keeps it; a pin to a version that does not exist is refused
    url = f"/api/v1/robots/{ROBOT}/stream?robot_version={rv}&payload_version=0"
    with client.websocket_connect(url, headers=AUTH) as ws:
        ws.send_json({"seq": 1, "pose": pose})
        pinned = ws.receive_json()
    assert pinned["model"] == f"{ROBOT}@{rv}+p0"
    assert np.allclose(pinned["tensions"], light, atol=1e-6)
    from starlette.websockets import WebSocketDisconnect

    with (
        pytest.raises(WebSocketDisconnect) as gone,
        client.websocket_connect(
            f"/api/v1/robots/{ROBOT}/stream?payload_version=99", headers=AUTH
        ) as ws,
    ):
        ws.receive_json()
    assert gone.value.code == 4404
    # a payload the robot cannot hold anywhere is refused with the reason
    r = client.put(
        f"/api/v1/robots/{ROBOT}/payload", headers=AUTH, json={"mass": 5e5, "reason": "typo"}
    )
    assert r.status_code == 422
    assert "cannot hold" in r.json()["error"]["message"]
    # rollback and history
    r = client.post(
        f"/api/v1/robots/{ROBOT}/payload/rollback",
        headers=AUTH,
        json={"to_version": 1, "reason": "again"},
    )
    assert r.status_code == 200
    assert r.json()["version"] == 2
    hist = client.get(f"/api/v1/robots/{ROBOT}/payload/versions").json()["versions"]
    assert [h["version"] for h in hist] == [1, 2]
    assert hist[0]["provenance"]["reason"] == "plates mounted"
    assert hist[0]["provenance"]["actor"]


def test_cli_payload_and_model(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    """``cdpr payload set/show/versions/rollback`` and ``cdpr model`` against a real server."""
    from cdpr_devtools import LiveServer
    from service.cli.commands import main

    def run(*argv: str) -> Any:
        assert main([*base, *argv]) == 0
        return json.loads(capsys.readouterr().out)

    with LiveServer(tmp_path / "cli.sqlite3", token="cli-model-token") as srv:
        base = ["--url", srv.url, "--token", "cli-model-token"]
        shown = run("model", "rowc")
        assert shown["payload_version"] == 0
        assert shown["total_mass"] == pytest.approx(14.0)
        assert (
            run(
                "payload",
                "rowc",
                "set",
                "--mass",
                "2.5",
                "--com",
                "0",
                "0",
                "0.01",
                "--reason",
                "tool",
            )["version"]
            == 1
        )
        assert run(
            "payload", "rowc", "set", "--estimate-mass", "15", "--estimate-com", "0", "0", "0"
        )["mass"] == pytest.approx(1.0)
        assert run("payload", "rowc", "rollback", "1")["version"] == 3
        shown = run("model", "rowc")
        assert shown["payload_version"] == 3
        assert shown["total_mass"] == pytest.approx(16.5)
        assert shown["tag"].endswith("+p3")
        assert [v["version"] for v in run("payload", "rowc", "versions")["versions"]] == [1, 2, 3]
        # a payload the robot cannot hold: one clear line on stderr, a non-zero exit code
        assert main([*base, "payload", "rowc", "set", "--mass", "900000"]) != 0
        assert "cannot hold" in capsys.readouterr().err


def test_a_deleted_robot_takes_its_payloads_along(
    client: TestClient, rowc_definition: dict[str, Any]
) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "payload-gone"
    assert client.post("/api/v1/robots", json={"definition": d}, headers=AUTH).status_code == 201
    r = client.put("/api/v1/robots/payload-gone/payload", json={"mass": 1.0}, headers=AUTH)
    assert r.status_code == 200
    assert client.delete("/api/v1/robots/payload-gone", headers=AUTH).status_code == 200
    assert client.post("/api/v1/robots", json={"definition": d}, headers=AUTH).status_code == 201
    model = client.get("/api/v1/robots/payload-gone/model").json()
    assert model["payload"] is None
    assert model["total_mass"] == pytest.approx(14.0)
