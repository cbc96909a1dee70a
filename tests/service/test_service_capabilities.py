"""Every route × every robot kind: served with a correct answer, or 422 ``unsupported``.

The kinds are the columns of :data:`solvers.capabilities.KINDS`: spatial robots at redundancy
0 (6 cables), 1 (7), 2 (ROWC), 3 (9), 4 (10) and 5 (11), built from ROWC's cables; the point
mass camera4 and the planar planar4 presets. For each route the capability table says served
or refused; a refused route answers 422 with code ``unsupported`` and exactly the table's
reason (whatever the body), a served one answers 2xx, and a sample of the answers is checked
against an independent computation: W from first principles (ROWC, planar4), equilibrium and
bounds of the distributed tensions against that W, the feasible set's corners, cable lengths as
|a − p − R b|, and the pose forward kinematics recovers from exact lengths. Never a 500.
"""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from models.rotation import euler_xyz_to_matrix
from solvers.capabilities import (
    CAPABILITIES,
    KINDS,
    capability_table,
    method_refusal,
    stream_method_refusal,
)
from tests.robots_testlib import planar_wrench_matrix

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
API = "/api/v1/robots"
#: kind key -> robot id (spatial robots other than r = 2: ROWC's cables repeated and perturbed)
ROBOT_OF = {
    "spatial_r0": "kind-r0",
    "spatial_r1": "kind-r1",
    "spatial_r2": "rowc",
    "spatial_r3": "kind-r3",
    "spatial_r4": "kind-r4",
    "spatial_r5_plus": "kind-r5",
    "point_mass": "camera4",
    "planar": "planar4",
}
LIMITS = {"max_velocity": 0.5, "max_acceleration": 2.0, "max_jerk": 20.0}


def _extended(base: dict[str, Any], m: int, seed: int, name: str) -> dict[str, Any]:
    """ROWC with m cables: its cables repeated (or cut) and perturbed, no declared crossings."""
    rng = np.random.default_rng(seed)
    d = copy.deepcopy(base)
    d["name"] = name
    cables = [copy.deepcopy(base["cables"][i % len(base["cables"])]) for i in range(m)]
    for c, de, da in zip(
        cables, rng.normal(0.0, 0.2, (m, 3)), rng.normal(0.0, 0.03, (m, 3)), strict=True
    ):
        c["exit_point"] = (np.asarray(c["exit_point"]) + de).tolist()
        c["anchor_point"] = (np.asarray(c["anchor_point"]) + da).tolist()
    d["cables"] = cables
    d["crossing_cables"] = []
    return d


@pytest.fixture(scope="module")
def robots(client: TestClient) -> dict[str, dict[str, Any]]:
    """kind key -> the robot's GET /robots/{id} answer."""
    base = client.get(f"{API}/rowc").json()["definition"]
    for rid, m, seed in (
        ("kind-r0", 6, 0),
        ("kind-r1", 7, 1),
        ("kind-r3", 9, 0),
        ("kind-r4", 10, 0),
        ("kind-r5", 11, 0),
    ):
        r = client.post(
            API, json={"definition": _extended(base, m, seed, rid), "id": rid}, headers=AUTH
        )
        assert r.status_code == 201, r.text
    return {k: client.get(f"{API}/{rid}").json() for k, rid in ROBOT_OF.items()}


def _near(home: list[float], n: int, kind: str, seed: int = 0) -> list[list[float]]:
    """n poses around home (±3 cm, ±0.03 rad in the robot's own coordinates)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        p = np.asarray(home, float).copy()
        if kind == "planar":
            p[[0, 1, 5]] += rng.uniform(-0.03, 0.03, 3)
        elif kind == "point_mass":
            p[:3] += rng.uniform(-0.03, 0.03, 3)
        else:
            p += rng.uniform(-0.03, 0.03, 6)
        out.append(p.tolist())
    return out


def _calibration_poses(det: dict[str, Any], kind: str) -> tuple[list[list[float]], bool]:
    m, known = det["cables"], kind == "point_mass"
    d = 3 if known else 6
    need = int(np.ceil((4 * m - 6) / (m - d) - 1e-12)) if m > d else 2
    if kind == "planar":  # in-plane parameters: n ≥ (3m − 3)/(m − 3)
        need = int(np.ceil((3 * m - 3) / (m - 3) - 1e-12))
    return _near(det["home_pose"], need + 2, kind, seed=3), known


def _bodies(det: dict[str, Any], kind: str) -> dict[str, tuple[str, Any]]:
    """route (below /robots/{id}) -> (capability key, a valid body for this robot)."""
    home, m = det["home_pose"], det["cables"]
    target = list(home)
    target[0] += 0.02
    poses, known = _calibration_poses(det, kind)
    x, y, z = home[:3]
    gcode = f"G21 G90\nG1 X{1e3 * x + 20:.3f} Y{1e3 * y:.3f} Z{1e3 * z:.3f} F6000"
    region = {"region": {"kind": "grid", "shape": [2, 2, 2]}}
    return {
        "distribute": ("distribute", {"pose": home, "method": "qp_min_norm"}),
        "stiffness": ("distribute", {"pose": home, "method": "qp_min_norm"}),
        "polygon": ("polygon", {"pose": home}),
        "geometry": ("kinematics", {"pose": home}),
        "wrench-matrix": ("kinematics", {"pose": home}),
        "cable-lengths": ("kinematics", {"poses": [home]}),
        "forward-kinematics": ("forward_kinematics", {"lengths": [1.0] * m}),
        "workspace": ("workspace", region),
        "workspace/plot": ("workspace", region),
        "workspace/jobs": ("workspace", region),
        "workspace/orientation": ("orientation_workspace", {**region, "rings": 1, "azimuths": 2}),
        "workspace/orientation/jobs": (
            "orientation_workspace",
            {**region, "rings": 1, "azimuths": 2},
        ),
        "trajectories/point-to-point": (
            "trajectory",
            {
                "current": {"pose": home},
                "target": target,
                "limits": LIMITS,
                "sampling": {"include_samples": False},
            },
        ),
        "trajectories/point-to-point/jobs": (
            "trajectory",
            {"current": {"pose": home}, "target": target, "limits": LIMITS},
        ),
        "trajectories/path": (
            "trajectory",
            {
                "gcode": gcode,
                "start": home[:3],
                "limits": LIMITS,
                "sampling": {"include_samples": False},
            },
        ),
        "trajectories/path/jobs": (
            "trajectory",
            {"gcode": gcode, "start": home[:3], "limits": LIMITS},
        ),
        "emergency-stop": ("trajectory", {"state": {"pose": home, "twist": [0.05, 0, 0, 0, 0, 0]}}),
        "estimation/payload": ("payload_estimation", {"poses": [home], "tensions": [[50.0] * m]}),
        "estimation/sessions": ("payload_sessions", {}),
        "calibration/expected-accuracy": (
            "calibration",
            {"poses": poses, "known_orientations": known},
        ),
        "calibration/design": (
            "calibration_design",
            {"candidates": poses, "n_poses": len(poses) - 2, "known_orientations": known},
        ),
        "calibration/jobs": ("calibration", {"simulate": {}, "known_orientations": known}),
    }


ROUTES = list(_bodies({"home_pose": [0.0] * 6, "cables": 8}, "spatial_r2"))


def test_every_capability_has_a_route_here() -> None:
    """The walk covers every capability the table holds (stream and simulator: below)."""
    walked = {
        cap for cap, _ in _bodies({"home_pose": [0.0] * 6, "cables": 8}, "spatial_r2").values()
    }
    assert walked | {"stream", "simulation"} == set(CAPABILITIES)


@pytest.mark.parametrize("kind", [k.key for k in KINDS])
@pytest.mark.parametrize("route", ROUTES)
def test_route_serves_or_refuses(
    client: TestClient, robots: dict[str, dict[str, Any]], kind: str, route: str
) -> None:
    """Property: the answer is the table's: 2xx when served, else 422 ``unsupported`` with the
    table's reason on ``robot_id``; never a 500."""
    det = robots[kind]
    cap, body = _bodies(det, kind)[route]
    k = next(k for k in KINDS if k.key == kind)
    assert (k.motion, k.redundancy) == (
        det["motion"],
        max(det["redundancy"], 0),
    ) or kind == "spatial_r5_plus"
    reason = CAPABILITIES[cap].refusal(det["motion"], det["redundancy"])
    r = client.post(f"{API}/{det['id']}/{route}", json=body, headers=AUTH)
    assert r.status_code != 500, r.text
    if reason is not None:
        assert r.status_code == 422, r.text
        err = r.json()["error"]
        assert (err["code"], err["field"], err["message"]) == ("unsupported", "robot_id", reason)
        return
    assert r.status_code in (200, 201, 202), r.text
    if r.status_code == 202:  # a job: accepted; cancelled at once (the walk checks the gate)
        client.delete(f"/api/v1/jobs/{r.json()['id']}", headers=AUTH)
        return
    if r.headers["content-type"].startswith("application/json"):
        _check(client, det, kind, route, r.json())


def _independent_W(det: dict[str, Any], kind: str, pose: list[float]) -> np.ndarray:
    """W (dof, m) from the definition's points, independent of models/ (planar: testlib's)."""
    d = det["definition"]
    if kind == "planar":
        robot = _PlanarPoints(d)
        return planar_wrench_matrix(robot, [pose[0], pose[1], pose[5]])
    A = np.array([c["exit_point"] for c in d["cables"]], float)
    B = np.array([c.get("anchor_point", [0.0, 0.0, 0.0]) for c in d["cables"]], float)
    R = euler_xyz_to_matrix(np.asarray(pose[3:], float))
    rb = B @ R.T
    v = A - np.asarray(pose[:3]) - rb
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    W = np.vstack([u.T, np.cross(rb, u).T])
    return W[:3] if kind == "point_mass" else W


class _PlanarPoints:
    """Exit and anchor points of a planar definition (platform points paired by index)."""

    def __init__(self, d: dict[str, Any]) -> None:
        points = d.get("platform_points")
        self.exit_points = np.array([c["exit_point"] for c in d["cables"]], float)
        self.anchor_points = np.array(
            [
                points[c["platform_point_index"]] if points else c["anchor_point"]
                for c in d["cables"]
            ],
            float,
        )


def _check(
    client: TestClient, det: dict[str, Any], kind: str, route: str, a: dict[str, Any]
) -> None:
    """Independent checks of the answers that carry numbers a sample can be checked on."""
    home, m = det["home_pose"], det["cables"]
    has_pulleys = any(c.get("pulley_radius", 0) for c in det["definition"]["cables"])
    if route == "wrench-matrix" and not has_pulleys:
        np.testing.assert_allclose(
            np.array(a["matrix"]), _independent_W(det, kind, home), atol=1e-9
        )
    elif route == "distribute" and a["status"] == "feasible":
        t, w = np.array(a["tensions"]), np.array(a["wrench"])
        W = np.array(
            client.post(f"{API}/{det['id']}/wrench-matrix", json={"pose": home}).json()["matrix"]
        )
        assert np.abs(W @ t + w).max() <= 1e-6 * (1 + np.abs(t).max())
        lim = det["definition"]["tension_limits"]
        assert (t >= np.asarray(lim["min"]) - 1e-9).all()
        assert (t <= np.asarray(lim["max"]) + 1e-9).all()
    elif route == "polygon" and a["status"] == "feasible":
        T = np.array(a["corner_tensions"])
        W = np.array(
            client.post(f"{API}/{det['id']}/wrench-matrix", json={"pose": home}).json()["matrix"]
        )
        assert T.shape[1] == m
        assert np.abs(T @ W.T + np.array(a["wrench"])[: W.shape[0]]).max() <= 1e-6 * (
            1 + np.abs(T).max()
        )
    elif route == "cable-lengths" and not has_pulleys:
        d = det["definition"]
        pts = _PlanarPoints(d) if kind == "planar" else None
        A = np.array([c["exit_point"] for c in d["cables"]], float)
        B = (
            pts.anchor_points
            if pts is not None
            else np.array([c.get("anchor_point", [0.0, 0.0, 0.0]) for c in d["cables"]], float)
        )
        R = euler_xyz_to_matrix(np.asarray(home[3:], float))
        expected = np.linalg.norm(A - np.asarray(home[:3]) - B @ R.T, axis=1)
        np.testing.assert_allclose(a["lengths"][0], expected, atol=1e-9)
    elif route == "emergency-stop":
        assert a["status"] in ("feasible", "infeasible", "singular", "out_of_bounds")


@pytest.mark.parametrize("kind", [k.key for k in KINDS])
def test_forward_kinematics_recovers_the_pose(
    client: TestClient, robots: dict[str, dict[str, Any]], kind: str
) -> None:
    """FK from the exact lengths of a pose near home gives that pose back (1e-7), for every
    kind (the robot's own coordinates; a planar robot stays on its plane)."""
    det = robots[kind]
    rid = det["id"]
    pose = _near(det["home_pose"], 1, kind, seed=5)[0]
    lengths = client.post(f"{API}/{rid}/cable-lengths", json={"poses": [pose]}).json()
    r = client.post(f"{API}/{rid}/forward-kinematics", json={"lengths": lengths["lengths"][0]})
    assert r.status_code == 200, r.text
    fk = r.json()
    assert fk["status"] == "converged", fk
    np.testing.assert_allclose(fk["pose"], pose, atol=1e-7)


@pytest.mark.parametrize("kind", [k.key for k in KINDS])
def test_robot_detail_names_what_it_can_be_asked(
    robots: dict[str, dict[str, Any]], kind: str
) -> None:
    """GET /robots/{id}: one entry per capability, served as the table says, with its reason;
    the distribution methods a robot refuses are named in that row."""
    det = robots[kind]
    caps = {c["capability"]: c for c in det["capabilities"]}
    assert list(caps) == list(CAPABILITIES)
    for key, cap in CAPABILITIES.items():
        reason = cap.refusal(det["motion"], det["redundancy"])
        assert caps[key]["served"] is (reason is None)
        if reason is not None:
            assert caps[key]["reason"] == reason
    refused = [
        m
        for m in ("barycenter", "sotda_corners")
        if method_refusal(m, det["motion"], det["redundancy"])
    ]
    for m in refused:
        assert m in caps["distribute"]["reason"]


@pytest.mark.parametrize("kind", [k.key for k in KINDS])
def test_stream_serves_or_refuses_at_open(
    client: TestClient, robots: dict[str, dict[str, Any]], kind: str
) -> None:
    """The stream with the default method (barycenter): a reply that matches /distribute (the
    kernel at spatial r = 2, the full path elsewhere), or a close at open (1008) naming the
    table's reason and, past the full path's bound (spatial r = 4), the measured cost."""
    from starlette.websockets import WebSocketDisconnect

    det = robots[kind]
    rid, home = det["id"], det["home_pose"]
    reason = CAPABILITIES["stream"].refusal(
        det["motion"], det["redundancy"]
    ) or stream_method_refusal("barycenter", det["motion"], det["redundancy"])
    with client.websocket_connect(f"{API}/{rid}/stream", headers=AUTH) as ws:
        if reason is not None:
            with pytest.raises(WebSocketDisconnect) as exc:
                ws.receive_text()
            assert exc.value.code == 1008
            assert reason[:60] in exc.value.reason
            if "vertex candidates" in reason:
                assert exc.value.reason.endswith(" ms")
            return
        ws.send_text(json.dumps({"seq": 1, "pose": home}))
        reply = json.loads(ws.receive_text())
    rest = client.post(f"{API}/{rid}/distribute", json={"pose": home}).json()
    assert reply["seq"] == 1
    assert reply["status"] == rest["status"]
    if rest["tensions"] is not None:
        np.testing.assert_allclose(reply["tensions"], rest["tensions"], atol=1e-6)


def test_the_docs_hold_the_generated_table() -> None:
    """docs/capabilities.md holds exactly :func:`capability_table` (regenerate with
    ``python -m solvers.capabilities --write docs/capabilities.md``)."""
    from pathlib import Path

    from solvers.capabilities import TABLE_END, TABLE_START

    text = (Path(__file__).resolve().parents[2] / "docs" / "capabilities.md").read_text(
        encoding="utf-8"
    )
    start = text.index("\n", text.index(TABLE_START)) + 1
    assert text[start : text.index(TABLE_END)].rstrip("\n") == capability_table()


def test_planar_payload_over_the_wire(client: TestClient) -> None:
    """A vertical planar robot (gravity in its plane) carrying a known load: POST
    estimation/payload gives the mass and in-plane CoM to 1e-9 from exact tensions at several
    θ, s_z null and unobservable, and names J about P unobservable without θ̈."""
    from models.definition import robot_from_dict
    from models.dynamics import dynamic_wrench
    from models.kinematics import wrench_matrix
    from tests.robots_testlib import planar_definition

    d = planar_definition(name="vertical4", gravity=[0.0, -9.81, 0.0])
    d["platform"] = {**d["platform"], "mass": 3.0, "com": [0.02, -0.01, 0.0]}
    r = client.post(API, json={"definition": d, "id": "vertical4"}, headers=AUTH)
    assert r.status_code == 201, r.text
    robot = robot_from_dict(d)
    X = np.zeros((5, 6))
    X[:, 0], X[:, 5] = np.linspace(-0.2, 0.2, 5), np.linspace(-0.3, 0.3, 5)
    t = np.array(
        [
            np.linalg.lstsq(wrench_matrix(robot, x), b, rcond=None)[0] + 0.0
            for x, b in zip(X, dynamic_wrench(robot, X), strict=True)
        ]
    )
    r = client.post(
        f"{API}/vertical4/estimation/payload",
        json={"poses": X.tolist(), "tensions": t.tolist(), "bounds": False},
    )
    assert r.status_code == 200, r.text
    e = r.json()
    assert e["mass"] == pytest.approx(3.0, rel=1e-9)
    assert e["com"][:2] == pytest.approx([0.02, -0.01], abs=1e-9)
    assert e["com"][2] is None
    assert e["com_status"] == ["observable", "observable", "unobservable"]
    assert e["parameter_observable"] == [True, True, True, False]
    assert e["status"] == "partially_observable"


def test_planar_calibration_job_recovers_the_geometry(client: TestClient) -> None:
    """POST calibration/jobs with ``simulate`` on planar4: the in-plane model on its own
    geometry, noise-free: exit points, l_0 and poses to 1e-9; the answer names what a planar
    robot cannot identify. Expected accuracy: finite in-plane std, z null."""
    from tests.testlib import wait_until

    r = client.post(f"{API}/planar4/calibration/jobs", json={"simulate": {}}, headers=AUTH)
    assert r.status_code == 202, r.text
    job = r.json()["id"]
    wait_until(
        lambda: (
            client.get(f"/api/v1/jobs/{job}").json()["state"]
            in ("succeeded", "failed", "cancelled")
        ),
        "the planar calibration job",
    )
    out = client.get(f"/api/v1/jobs/{job}/result").json()
    res = out.get("result", out)
    assert res["status"] == "converged", res
    assert max(res["errors"].values()) < 1e-9
    assert "A1z" in res["not_identifiable"]
    rng = np.random.default_rng(2)
    X = np.zeros((16, 6))
    X[:, 0], X[:, 1] = rng.uniform(-0.3, 0.3, 16), rng.uniform(-0.2, 0.2, 16)
    X[:, 5] = rng.uniform(-0.25, 0.25, 16)
    r = client.post(
        f"{API}/planar4/calibration/expected-accuracy",
        json={"poses": X.tolist(), "encoder_noise": 1e-4},
    )
    assert r.status_code == 200, r.text
    acc = r.json()
    assert acc["rank"] == acc["n_parameters"]
    assert all(row[2] is None for row in acc["exit_point_std"])
    from models.presets import preset
    from solvers.estimation.calibration_planar import planar_expected_accuracy

    direct = planar_expected_accuracy(preset("planar4"), X, 1e-4)
    assert acc["max_exit_point_std"] == pytest.approx(direct.max_exit_point_std, rel=1e-12)
    assert 0 < acc["max_exit_point_std"] < np.inf
    assert "pose φy" in acc["not_identifiable"]


def test_orientation_map_synchronous_matches_the_job(client: TestClient) -> None:
    """POST workspace/orientation answers what the job answers (same fields, same numbers);
    past the synchronous size limit (points × orientations) it is 413 naming the job route."""
    from tests.testlib import wait_until

    body = {
        "region": {"kind": "grid", "shape": [3, 3, 2]},
        "kind": "max_tilt",
        "half_angle": 0.2,
        "rings": 2,
        "azimuths": 4,
        "include_points": True,
    }
    r = client.post(f"{API}/rowc/workspace/orientation", json=body, headers=AUTH)
    assert r.status_code == 200, r.text
    sync = r.json()
    job = client.post(f"{API}/rowc/workspace/orientation/jobs", json=body, headers=AUTH).json()
    wait_until(
        lambda: (
            client.get(f"/api/v1/jobs/{job['id']}").json()["state"]
            in ("succeeded", "failed", "cancelled")
        ),
        "the orientation job",
    )
    res = client.get(f"/api/v1/jobs/{job['id']}/result").json()
    res = res.get("result", res)
    for key in (
        "n_points",
        "n_orientations",
        "n_poses",
        "tilt_angles",
        "tilt_reached_fraction",
        "feasible_fraction",
    ):
        assert sync[key] == res[key], key
    assert sync["feasible"] == res["feasible"]
    np.testing.assert_allclose(
        np.array(sync["max_tilt"], dtype=float),
        np.array(res["max_tilt"], dtype=float),
        equal_nan=True,
    )
    big = {**body, "region": {"kind": "grid", "shape": [40, 40, 20]}, "include_points": False}
    r = client.post(f"{API}/rowc/workspace/orientation", json=big, headers=AUTH)
    assert r.status_code == 413, r.text
    assert "workspace/orientation/jobs" in r.json()["error"]["message"]
