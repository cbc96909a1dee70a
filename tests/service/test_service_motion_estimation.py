"""Trajectories, emergency stops, payload estimation (one-shot and sessions), forward kinematics
and self-calibration through the real app; physics checked on the answers."""

from __future__ import annotations

import numpy as np
from fastapi.testclient import TestClient

from tests.testlib import wait_until

P = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]
LIM = {"max_velocity": 0.1, "max_acceleration": 0.2, "max_jerk": 1.0}


def test_point_to_point_sampled_joint_space(client: TestClient) -> None:
    body = {
        "current": {"pose": P},
        "target": [1.7, 0.35, 0.59, 0, 0, 0],
        "limits": LIM,
        "sampling": {"model": "I", "period": 0.002},
    }
    r = client.post("/api/v1/robots/rowc/trajectories/point-to-point", json=body)
    assert r.status_code == 200, r.text
    j = r.json()
    assert j["status"] == "ok"
    assert j["feasibility"] == "feasible"
    s = j["samples"]
    assert len(s["time"]) == j["n_samples"]
    assert np.allclose(np.diff(s["time"])[:-1], 0.002)
    v = np.array(s["twist"])[:, 0]
    assert v.max() <= 0.1 + 1e-9
    assert np.allclose(s["pose"][-1][:3], [1.7, 0.35, 0.59], atol=1e-9)
    # joint space: motor angles q = R l / r_w (ROWC R = 5, r_w = 0.04)
    assert np.allclose(np.array(s["motor_positions"]), np.array(s["cable_lengths"]) * 5 / 0.04)
    # target outside the frame -> 422 naming the field
    bad = dict(body, target=[50.0, 0, 0, 0, 0, 0])
    r = client.post("/api/v1/robots/rowc/trajectories/point-to-point", json=bad)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "target"


def test_paths(client: TestClient) -> None:
    r = client.post(
        "/api/v1/robots/rowc/trajectories/path",
        json={"reference": "rowc_line", "sampling": {"model": "I", "decimate": 50}},
    )
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "ok"
    assert r.json()["feasibility"] == "feasible"
    g = "G21 G90\nG0 X1500 Y350 Z590\nG1 X1800 F6000\n"
    r = client.post(
        "/api/v1/robots/rowc/trajectories/path",
        json={"gcode": g, "limits": LIM, "sampling": {"model": "I", "include_samples": False}},
    )
    assert r.status_code == 200, r.text
    assert r.json()["duration"] > 3.0
    r = client.post(
        "/api/v1/robots/rowc/trajectories/path",
        json={
            "segments": [
                {"type": "line", "start": P[:3], "end": [1.6, 0.35, 0.59]},
                {
                    "type": "arc",
                    "start": [1.6, 0.35, 0.59],
                    "via": [1.65, 0.35, 0.64],
                    "end": [1.6, 0.35, 0.69],
                },
            ],
            "limits": LIM,
            "sampling": {"model": "I", "include_samples": False},
        },
    )
    assert r.status_code == 200, r.text
    r = client.post(
        "/api/v1/robots/rowc/trajectories/path",
        json={"waypoints": [P[:3], [1.6, 0.35, 0.59]], "gcode": "G0 X1"},
    )
    assert r.status_code == 422
    r = client.post(
        "/api/v1/robots/rowc/trajectories/path", json={"waypoints": [P[:3], [1.6, 0.35, 0.59]]}
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "limits"


def test_sample_limit(client: TestClient) -> None:
    """A 200 s motion at 0.1 ms would be 2e6 samples > CDPR_MAX_TRAJECTORY_SAMPLES: 413."""
    slow = {"max_velocity": 0.001, "max_acceleration": 0.2, "max_jerk": 1.0}
    body = {
        "current": {"pose": P},
        "target": [1.7, 0.35, 0.59, 0, 0, 0],
        "limits": slow,
        "sampling": {"model": "I", "period": 0.0001},
    }
    r = client.post("/api/v1/robots/rowc/trajectories/point-to-point", json=body)
    assert r.status_code == 413
    assert r.json()["error"]["field"] == "sampling.period"


def test_emergency_stops(client: TestClient) -> None:
    home = client.get("/api/v1/robots/romp").json()["home_pose"]
    state = {"pose": home, "twist": [0.4, 0, 0, 0, 0, 0]}
    r = client.post(
        "/api/v1/robots/romp/emergency-stop",
        json={"state": state, "strategy": "window", "window": 0.5},
    )
    assert r.status_code == 200, r.text
    j = r.json()
    assert abs(j["stop_time"] - 0.5) < 1e-6
    assert abs(j["stop_distance"] - 0.1) < 5e-3  # thesis: ≈100 mm in 500 ms from 0.4 m/s
    assert j["window_met"] is True
    r = client.post(
        "/api/v1/robots/romp/emergency-stop",
        json={"state": state, "strategy": "window", "window": 0.01},
    )
    short = r.json()
    assert short["status"] in ("window_not_met", "infeasible"), short  # never plain feasible
    assert short["window_met"] is False
    assert any("window" in v for v in short["violations"])
    assert short["worst_time"] is not None  # the tension check ran: its worst sample
    r = client.post(
        "/api/v1/robots/romp/emergency-stop",
        json={"state": state, "strategy": "time_optimal", "include_samples": True},
    )
    j2 = r.json()
    assert j2["stop_time"] < 0.5
    assert j2["samples"]["time"][-1] == j2["stop_time"]
    r = client.post(
        "/api/v1/robots/romp/emergency-stop", json={"state": state, "strategy": "immediate"}
    )
    assert r.status_code == 200
    assert r.json()["stop_distance"] < j["stop_distance"]
    r = client.post(
        "/api/v1/robots/rowc/emergency-stop",
        json={"state": {"pose": P, "twist": [0.1, 0, 0, 0, 0, 0]}, "model": "I"},
    )
    hold = r.json()["hold"]
    assert hold["feasible"]
    assert hold["residual"] < 1e-6


def test_optimal_stop_route(client: TestClient) -> None:
    """strategy 'optimal' on the route: feasible, no longer than the best ruckig stop, with the
    optimal-control report; its options are validated on the wire."""
    body = {
        "state": {"pose": P, "twist": [0.2, 0, 0, 0, 0, 0]},
        "model": "I",
        "strategy": "optimal",
        "max_jerk": 100.0,
        "max_acceleration": 100.0,
        "stop_objective": "time",
    }
    r = client.post("/api/v1/robots/rowc/emergency-stop", json=body)
    assert r.status_code == 200, r.text
    j = r.json()
    assert j["strategy"] == "optimal"
    assert j["status"] == "feasible"
    opt = j["optimal"]
    assert opt["solver_status"]
    assert j["stop_time"] <= opt["ruckig_time"] + 1e-12
    assert opt["used"] is (j["stop_time"] < opt["ruckig_time"])
    bad = client.post(
        "/api/v1/robots/rowc/emergency-stop", json=dict(body, stop_objective="energy")
    )
    assert bad.status_code == 422


def test_payload_one_shot_and_torques(client: TestClient) -> None:
    poses = [P, [1.4, 0.35, 0.7, 0, 0, 0], [1.6, 0.3, 0.5, 0, 0, 0]]
    tensions = [
        client.post("/api/v1/robots/rowc/distribute", json={"pose": p}).json()["tensions"]
        for p in poses
    ]
    r = client.post(
        "/api/v1/robots/rowc/estimation/payload", json={"poses": poses, "tensions": tensions}
    )
    assert r.status_code == 200, r.text
    assert abs(r.json()["mass"] - 14.0) < 1e-6
    torques = (np.array(tensions) * 0.04 / 5).tolist()
    r = client.post(
        "/api/v1/robots/rowc/estimation/payload",
        json={"poses": poses, "torques": torques, "friction": False},
    )
    assert abs(r.json()["mass"] - 14.0) < 1e-6
    r = client.post(
        "/api/v1/robots/rowc/estimation/payload", json={"poses": poses, "tensions": tensions[:2]}
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "tensions"


def test_estimation_session_persists(client: TestClient, auth: dict) -> None:
    t = client.post("/api/v1/robots/rowc/distribute", json={"pose": P}).json()["tensions"]
    assert client.post("/api/v1/robots/rowc/estimation/sessions", json={}).status_code == 401
    r = client.post(
        "/api/v1/robots/rowc/estimation/sessions", json={"forgetting": 1.0}, headers=auth
    )
    assert r.status_code == 201
    sid = r.json()["id"]
    r = client.post(
        f"/api/v1/estimation/sessions/{sid}/samples",
        headers=auth,
        json={"samples": [{"pose": P, "tensions": t}] * 4},
    )
    assert r.status_code == 200, r.text
    assert r.json()["samples"] == 4
    assert abs(r.json()["estimate"]["mass"] - 14.0) < 1e-6
    # a restarted server rebuilds the estimator from the stored samples
    state = client.app.state.cdpr  # type: ignore[attr-defined]
    state.sessions.clear()
    assert client.get(f"/api/v1/estimation/sessions/{sid}").status_code == 401  # protected
    r = client.get(f"/api/v1/estimation/sessions/{sid}", headers=auth)
    assert r.json()["samples"] == 4
    assert abs(r.json()["estimate"]["mass"] - 14.0) < 1e-6
    r = client.post(
        f"/api/v1/estimation/sessions/{sid}/samples",
        headers=auth,
        json={"samples": [{"pose": P, "tensions": t[:3]}]},
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "samples[0].tensions"
    assert client.delete(f"/api/v1/estimation/sessions/{sid}", headers=auth).status_code == 200
    assert client.get(f"/api/v1/estimation/sessions/{sid}", headers=auth).status_code == 404


def test_forward_kinematics_inverts_the_igm(client: TestClient) -> None:
    X = [1.52, 0.36, 0.6, 0.01, -0.02, 0.03]
    L = client.post("/api/v1/robots/rowc/geometry", json={"pose": X}).json()["lengths"]
    r = client.post("/api/v1/robots/rowc/forward-kinematics", json={"lengths": L, "guess": P})
    assert r.status_code == 200
    assert r.json()["status"] == "converged"
    assert np.allclose(r.json()["pose"], X, atol=1e-8)
    r = client.post("/api/v1/robots/rowc/forward-kinematics", json={"lengths": L[:3]})
    assert r.status_code == 422
    # a diverged solve: status failed and no pose (null), never the diverged iterate
    r = client.post(
        "/api/v1/robots/rowc/forward-kinematics",
        json={"lengths": [100.0 * v + k for k, v in enumerate(L)]},
    )
    assert r.status_code == 200
    assert r.json()["status"] == "failed"
    assert r.json()["pose"] is None


def test_calibration_job_is_stored(client: TestClient, auth: dict) -> None:
    r = client.post(
        "/api/v1/robots/romp/calibration/jobs",
        headers=auth,
        json={"simulate": {"data_model": "M1"}, "model": "M1"},
    )
    assert r.status_code == 202, r.text
    jid = r.json()["id"]
    info = wait_until(
        lambda: (
            (i := client.get(f"/api/v1/jobs/{jid}").json())["state"]
            in ("succeeded", "failed", "cancelled")
            and i
        ),
        "the job finished",
        poll=0.1,
    )
    assert info["state"] == "succeeded", info
    res = client.get(f"/api/v1/jobs/{jid}/result").json()["result"]
    assert res["status"] in ("converged", "stationary")
    records = client.get("/api/v1/robots/romp/calibrations").json()["calibrations"]
    assert any(rec["job_id"] == jid for rec in records)
    r = client.post("/api/v1/robots/romp/calibration/jobs", headers=auth, json={"model": "M1"})
    assert r.status_code == 422
