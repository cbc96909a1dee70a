"""Path planning over REST with either timing: ruckig's jerk-limited scaling and the
time-optimal traversal with the tensions feasible at every node (no faster than physics
allows, never slower than the ruckig plan within the same velocity and acceleration limits)."""

from __future__ import annotations

from fastapi.testclient import TestClient

BODY = {
    "waypoints": [[1.2, 0.35, 0.59], [1.8, 0.35, 0.59]],
    "limits": {"max_velocity": 0.5, "max_acceleration": 2.0, "max_jerk": 20.0},
    "sampling": {"model": "I"},
}
URL = "/api/v1/robots/rowc/trajectories/path"


def test_time_optimal_timing_is_served_and_not_slower(client: TestClient) -> None:
    ruckig = client.post(URL, json=BODY).json()
    fast = client.post(URL, json={**BODY, "timing": "time_optimal"})
    assert fast.status_code == 200, fast.text
    best = fast.json()
    assert (ruckig["status"], best["status"]) == ("ok", "ok")
    assert best["feasibility"] == "feasible"
    # the same v and a limits without the jerk limit: at least as fast
    assert best["duration"] <= ruckig["duration"] + 1e-9


def test_an_unknown_timing_names_its_field(client: TestClient) -> None:
    r = client.post(URL, json={**BODY, "timing": "fastest"})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "timing"
