"""The one reply rule on every surface, and answers that depend on the request alone.

The rule (design §9, docs/service.md "What a gateway may apply"): when ``action`` is not
``none`` no field a client could send to drives holds a number — ``tensions`` and
``motor_torques`` are null (JSON) / nil (msgpack), in-process ``command_tensions`` is None and
a batch's ``command_tensions`` row is NaN; an applicable answer (feasible / degenerate) has its
tensions inside [t_min, t_max] exactly (no tolerance in these checks).

Driven through Python (``distribute``, ``distribute_batch``), REST ``/distribute``, raw
problems (``/tension/solve``) and the stream (JSON and msgpack), for every method and every
robot kind: the presets romp, rowc, camera4 (point mass) and planar4, a 12-cable robot
(redundancy 6) and a ROWC with 400 m dead lengths (elastically unstable choices); cases
feasible, degenerate (every cable fixed at a feasible answer), infeasible, singular (anchor 1
on exit point 1) and unstable. The expected verdicts are asserted too, so a case that stops
exercising its branch fails.

Determinism: the same requests replayed in shuffled orders (QP, LP and polygon methods;
REST, where a thread's solver objects are reused) give the same answers bit for bit.
"""

from __future__ import annotations

import json
import math
import random
from collections.abc import Iterator
from typing import Any

import msgpack
import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from models.robot import Robot
from service.app import create_app
from service.settings import STREAM_METHODS
from solvers.tension import DistributionContext, distribute, distribute_batch
from tests.service.conftest import TOKEN, make_settings

API = "/api/v1"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
METHODS = [
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_grid",
    "sotda_corners",
    "sotda_exact",
    "intermediate",
    "qp_min_norm",
    "qp_reference",
    "qp_stiffness",
    "lp_feasibility",
]
ROBOTS = ["romp", "rowc", "camera4", "planar4", "c12", "soft"]
#: far beyond what any robot here holds; fx, fy survive a planar robot's rows
HUGE = [3e5, 2e5, -3e5, 0.0, 0.0, 0.0]
APPLICABLE = ("feasible", "degenerate")


def _twelve_cables(rowc: dict[str, Any]) -> dict[str, Any]:
    """ROWC with 4 more cables (exit points moved 5 cm, anchors mirrored): m = 12, r = 6."""
    extra = []
    for c in rowc["cables"][:4]:
        a = [x + 0.05 for x in c["exit_point"]]
        b = [-c["anchor_point"][0], c["anchor_point"][1], c["anchor_point"][2]]
        extra.append({**c, "exit_point": a, "anchor_point": b})
    return {**rowc, "name": "c12", "cables": [*rowc["cables"], *extra]}


def _soft(rowc: dict[str, Any]) -> dict[str, Any]:
    """ROWC with 400 m of dead length per cable and t in [100, 400] N: K is indefinite at
    every polygon corner (tests/solvers/tension/test_safety_contract.py), so the stiffness
    methods answer unstable."""
    cables = [{**c, "dead_length": 400.0} for c in rowc["cables"]]
    return {
        **rowc,
        "name": "soft",
        "cables": cables,
        "tension_limits": {"min": 100.0, "max": 400.0},
    }


@pytest.fixture(scope="module")
def tc(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    app = create_app(make_settings(tmp_path_factory.mktemp("reply")))
    with TestClient(app) as c:
        rowc = c.get(f"{API}/robots/rowc").json()["definition"]
        for definition in (_twelve_cables(rowc), _soft(rowc)):
            r = c.post(f"{API}/robots", json={"definition": definition}, headers=AUTH)
            assert r.status_code == 201, r.text
        yield c


def _robot(tc: TestClient, rid: str) -> Robot:
    """The model the service computes with (same object as its routes use)."""
    robot: Robot = tc.app.state.cdpr.models.active(rid).robot  # type: ignore[attr-defined]
    return robot


def _cases(robot: Robot) -> dict[str, dict[str, Any]]:
    """Request fields per case (pose, external_wrench, t_min, t_max)."""
    home = np.asarray(robot.home_pose, dtype=float)
    ref = distribute(robot, home, method="lp_feasibility")
    assert ref.command_tensions is not None, "the home pose must be holdable"
    fixed = ref.command_tensions.tolist()
    on_exit = np.zeros(6)
    on_exit[:3] = robot.exit_points[0] - robot.anchor_points[0]
    return {
        "feasible": {"pose": home.tolist()},
        "degenerate": {"pose": home.tolist(), "t_min": fixed, "t_max": fixed},
        "infeasible": {"pose": home.tolist(), "external_wrench": HUGE},
        "singular": {"pose": on_exit.tolist()},
    }


def _bounds(robot: Robot, case: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.broadcast_to(np.asarray(case.get("t_min", robot.t_min), dtype=float), (robot.m,))
    hi = np.broadcast_to(np.asarray(case.get("t_max", robot.t_max), dtype=float), (robot.m,))
    return lo, hi


def check_wire(reply: dict[str, Any], lo: np.ndarray, hi: np.ndarray, torques: bool = True) -> None:
    """The reply rule on one wire answer (REST, raw problem, stream)."""
    m = lo.size
    if reply["action"] == "none":
        assert reply["status"] in APPLICABLE, reply
        assert reply["feasible"] is True, reply
        t = reply["tensions"]
        assert len(t) == m
        assert all(a <= x <= b for a, x, b in zip(lo.tolist(), t, hi.tolist())), (t, lo, hi)
        assert reply.get("diagnostic_tensions") is None
        if torques:
            assert len(reply["motor_torques"]) == m
    else:
        assert reply["action"] == "emergency_stop"
        assert reply["status"] not in APPLICABLE, reply
        assert reply["feasible"] is False
        assert reply["tensions"] is None, reply
        assert reply["motor_torques"] is None, reply
        diag = reply.get("diagnostic_tensions")
        if diag is not None:
            assert len(diag) == m
            assert all(math.isfinite(x) for x in diag)
            assert reply["status"] in ("infeasible", "out_of_bounds", "unstable")


def check_python(d: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """The reply rule on an in-process Distribution."""
    if d.action == "none":
        assert d.status.value in APPLICABLE
        t = d.command_tensions
        assert t is not None
        assert d.command_motor_torques is not None
        assert bool(np.all(t >= lo)), (t, lo)
        assert bool(np.all(t <= hi)), (t, hi)
        assert d.diagnostic_tensions is None
        assert min(d.margin_min, d.margin_max) >= 0.0
    else:
        assert d.status.value not in APPLICABLE
        assert d.command_tensions is None
        assert d.command_motor_torques is None


def _rest(tc: TestClient, rid: str, body: dict[str, Any]) -> dict[str, Any] | None:
    r = tc.post(f"{API}/robots/{rid}/distribute", json=body)
    if r.status_code == 422:  # a method that does not apply to this robot
        assert r.json()["error"]["field"] == "method", r.text
        return None
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def _stiffness_model(d: int, m: int) -> dict[str, Any]:
    probe = [0.0] * d
    probe[min(1, d - 1)] = 1.0
    return {"probe": probe, "cable_stiffness": [2e4] * m}


@pytest.mark.parametrize("rid", ROBOTS)
def test_rest_python_batch_and_raw_problems_keep_the_reply_rule(tc: TestClient, rid: str) -> None:
    """Every method × case: REST == Python (command numbers bit for bit), both under the
    rule; the batch and the raw problem (the robot's W at the pose) under the rule too."""
    robot = _robot(tc, rid)
    cases = _cases(robot)
    seen: dict[str, set[str]] = {name: set() for name in cases}
    unstable = set()
    for name, case in cases.items():
        lo, hi = _bounds(robot, case)
        for method in METHODS:
            # model I as in the Python call (REST's default is the robot's own model)
            body = {**case, "method": method, "nu": 0.5, "model": "I"}
            rest = _rest(tc, rid, body)
            if rest is None:
                continue
            check_wire(rest, lo, hi)
            seen[name].add(rest["action"])
            if rest["status"] == "unstable":
                unstable.add(method)
            kw = {k: v for k, v in case.items() if k != "pose"}
            d = distribute(robot, case["pose"], method=method, nu=0.5, **kw)
            check_python(d, lo, hi)
            assert rest["status"] == d.status.value, (name, method)
            command = d.command_tensions
            assert rest["tensions"] == (None if command is None else command.tolist())
            diag = d.diagnostic_tensions
            assert rest["diagnostic_tensions"] == (None if diag is None else diag.tolist())
            # batch (two copies of the pose): the rule per row
            b = distribute_batch(robot, [case["pose"]] * 2, method=method, nu=0.5, **kw)
            for row, status in zip(b.command_tensions, b.status, strict=True):
                if status.value in APPLICABLE:
                    assert bool(np.all(row >= lo))
                    assert bool(np.all(row <= hi))
                else:
                    assert bool(np.all(np.isnan(row)))
            # the raw problem of this pose: the robot's W and the wrench it balanced
            if name == "singular":
                continue
            W = tc.post(f"{API}/robots/{rid}/wrench-matrix", json={"pose": case["pose"]}).json()[
                "matrix"
            ]
            W = [W[i] for i in robot.wrench_rows] if len(W) != len(rest["wrench"]) else W
            raw = {
                "W": W,
                "wrench": rest["wrench"],
                "t_min": lo.tolist(),
                "t_max": hi.tolist(),
                "method": method,
                "nu": 0.5,
                "stiffness": _stiffness_model(len(W), robot.m),
            }
            r = tc.post(f"{API}/tension/solve", json=raw)
            if r.status_code == 422:
                assert r.json()["error"]["field"] in ("method", "stiffness"), r.text
                continue
            assert r.status_code == 200, r.text
            check_wire(r.json(), lo, hi, torques=False)
    assert seen["infeasible"] == {"emergency_stop"}, seen
    assert seen["singular"] == {"emergency_stop"}, seen
    assert "none" in seen["feasible"], seen
    assert "none" in seen["degenerate"], seen
    if rid == "soft":
        assert "sotda_corners" in unstable, unstable


def _stream_url(rid: str, method: str, encoding: str) -> str:
    return f"{API}/robots/{rid}/stream?method={method}&nu=0.5&encoding={encoding}"


def _exchange(ws: Any, encoding: str, msg: dict[str, Any]) -> dict[str, Any]:
    if encoding == "msgpack":
        ws.send_bytes(msgpack.packb(msg, use_bin_type=True))
        out: dict[str, Any] = msgpack.unpackb(ws.receive_bytes(), raw=False)
    else:
        ws.send_text(json.dumps(msg))
        out = json.loads(ws.receive_text())
    return out


def _assert_refused(tc: TestClient, url: str, encoding: str) -> None:
    """The stream is closed at open with 1008 naming the method. One message is sent first:
    an accepted stream answers it (an error reply), and the test fails instead of waiting."""
    closed: WebSocketDisconnect | None = None
    with tc.websocket_connect(url, headers=AUTH) as ws:
        try:
            reply: Any = _exchange(ws, encoding, {"seq": 1, "pose": [0.0] * 6})
        except WebSocketDisconnect as exc:
            closed, reply = exc, None
    assert closed is not None, f"accepted a stream it cannot serve: {reply}"
    assert closed.code == 1008
    assert "method" in closed.reason


@pytest.mark.parametrize("encoding", ["json", "msgpack"])
@pytest.mark.parametrize("rid", ROBOTS)
def test_stream_keeps_the_reply_rule_and_refuses_at_open(
    tc: TestClient, rid: str, encoding: str
) -> None:
    """Every stream method × case (the stream has the robot's bounds: no degenerate case):
    the rule holds (null / nil tensions for a stop), the numbers equal the REST answer's, and
    a method that cannot serve the robot is refused at open with 1008 and the reason."""
    robot = _robot(tc, rid)
    cases = {k: v for k, v in _cases(robot).items() if k != "degenerate"}
    lo, hi = _bounds(robot, {})
    served = 0
    for method in sorted(STREAM_METHODS):
        rest = {
            name: _rest(tc, rid, {**case, "method": method, "nu": 0.5})
            for name, case in cases.items()
        }
        url = _stream_url(rid, method, encoding)
        if rest["feasible"] is None:  # REST says 422: the stream must refuse at open
            _assert_refused(tc, url, encoding)
            continue
        served += 1
        with tc.websocket_connect(url, headers=AUTH) as ws:
            for seq, (name, case) in enumerate(cases.items(), start=1):
                reply = _exchange(ws, encoding, {"seq": seq, **case})
                assert reply["seq"] == seq
                check_wire(reply, lo, hi)
                want = rest[name]
                assert want is not None
                assert reply["status"] == want["status"], (method, name)
                assert reply["tensions"] == want["tensions"], (method, name)
                assert reply["motor_torques"] == want["motor_torques"], (method, name)
                assert reply["diagnostic_tensions"] == want["diagnostic_tensions"]
                if name in ("infeasible", "singular"):
                    assert reply["action"] == "emergency_stop"
    assert served >= (1 if rid == "c12" else len(STREAM_METHODS))


def test_the_reported_stops_carry_no_command() -> None:
    """ROWC at x = 100 m (far outside) and on an exit point: a stop, and not one number a
    gateway could apply; the feasible SOTDA answer's tensions are t_min exactly, never
    9.999999999999998."""
    from models.presets import preset

    rowc = preset("rowc")
    for method in METHODS:
        d = distribute(rowc, [100, 0.35, 0.59, 0, 0, 0], method=method, nu=0.5)
        assert d.action == "emergency_stop"
        assert d.command_tensions is None
    d = distribute(rowc, [1.5, 0.35, 0.59, 0, 0, 0], method="sotda_corners")
    assert d.status.value == "feasible"
    assert d.tensions.min() == 10.0  # on the bound, exactly
    assert d.margin_min == 0.0


# -- determinism ------------------------------------------------------------------------------
REPLAY = (
    [
        ("rowc", [100, 0.35, 0.59, 0, 0, 0], m)
        for m in ("qp_min_norm", "qp_reference", "qp_stiffness", "lp_feasibility")
    ]
    + [
        ("rowc", [1.2, 0.3, 0.5, 0, 0, 0.05], m)
        for m in ("qp_min_norm", "qp_stiffness", "sotda_exact", "closed_form_improved")
    ]
    + [("romp", None, m) for m in ("qp_min_norm", "qp_reference", "barycenter", "sotda_grid")]
    + [
        ("c12", None, "qp_min_norm"),
        ("c12", None, "qp_stiffness"),
        ("c12", None, "lp_feasibility"),
        ("camera4", None, "qp_min_norm"),
        ("planar4", None, "qp_reference"),
    ]
)


def _replay_body(pose: list[float] | None, method: str) -> dict[str, Any]:
    body: dict[str, Any] = {"method": method, "nu": 0.5}
    if pose is not None:
        body["pose"] = pose
    return body


def _fingerprint(answer: dict[str, Any]) -> str:
    keep = {
        k: answer[k]
        for k in (
            "status",
            "action",
            "tensions",
            "motor_torques",
            "diagnostic_tensions",
            "residual",
            "margin_min",
            "margin_max",
        )
    }
    keep["iterations"] = answer["details"].get("qp_iterations")
    return json.dumps(keep, sort_keys=True)


def test_the_same_request_gives_the_same_answer_whatever_came_before(tc: TestClient) -> None:
    """Each request alone (its first call on a fresh in-process context), then all of them
    replayed three times in shuffled orders over REST (one worker thread's reused solver
    objects) and in-process on one shared context: every answer bit for bit the same."""
    alone: list[str] = []
    for rid, pose, method in REPLAY:
        robot = _robot(tc, rid)
        d = distribute(
            robot,
            robot.home_pose if pose is None else pose,
            method=method,
            nu=0.5,
            context=DistributionContext(robot),
        )
        alone.append(
            json.dumps([d.status.value, d.tensions.tolist(), d.details.get("qp_iterations")])
        )
    first = [
        _fingerprint(_rest_ok(tc, rid, _replay_body(pose, method))) for rid, pose, method in REPLAY
    ]
    rng = random.Random(27)
    shared = {rid: DistributionContext(_robot(tc, rid)) for rid, _, _ in REPLAY}
    for _ in range(3):
        order = list(range(len(REPLAY))) * 2
        rng.shuffle(order)
        for i in order:
            rid, pose, method = REPLAY[i]
            got = _fingerprint(_rest_ok(tc, rid, _replay_body(pose, method)))
            assert got == first[i], REPLAY[i]
            robot = _robot(tc, rid)
            ctx = shared[rid]
            ctx.reset()  # a REST-like call: no continuity, the solver objects reused
            d = distribute(
                robot, robot.home_pose if pose is None else pose, method=method, nu=0.5, context=ctx
            )
            assert (
                json.dumps([d.status.value, d.tensions.tolist(), d.details.get("qp_iterations")])
                == alone[i]
            ), REPLAY[i]


def _rest_ok(tc: TestClient, rid: str, body: dict[str, Any]) -> dict[str, Any]:
    out = _rest(tc, rid, body)
    assert out is not None
    return out


def test_the_client_typed_results_follow_the_wire_rule(tc: TestClient) -> None:
    """cdpr_client over the app: a stop's DistributionResponse / SolveResponse / StreamReply
    (JSON and msgpack) hold None tensions and the diagnostic; a stop plan whose window cannot
    be met is not feasible and names why."""
    from cdpr_client import Client, InProcessTransport

    pose = [100.0, 0.35, 0.59, 0.0, 0.0, 0.0]
    with Client("http://testserver", token=TOKEN, transport=tc._transport) as client:
        d = client.distribute("rowc", pose=pose, method="barycenter")
        assert (d.status, d.action, d.tensions, d.motor_torques) == (
            "infeasible",
            "emergency_stop",
            None,
            None,
        )
        assert d.diagnostic_tensions is not None
        ok = client.distribute("rowc", method="sotda_corners")
        assert ok.tensions is not None
        assert min(ok.tensions) >= 10.0
        for encoding in ("json", "msgpack"):
            with (
                tc.websocket_connect(
                    f"{API}/robots/rowc/stream?encoding={encoding}", headers=AUTH
                ) as session,
                client.stream(
                    "rowc",
                    encoding=encoding,  # type: ignore[arg-type]
                    deadline=None,
                    transport=InProcessTransport(session),
                ) as s,
            ):
                reply = s.step({"pose": pose})
                assert (reply.action, reply.tensions, reply.motor_torques) == (
                    "emergency_stop",
                    None,
                    None,
                )
                assert s.step({"pose": ROWC_HOME}).tensions is not None
        romp = client.get_robot("romp")
        plan = client.emergency_stop(
            "romp",
            state={"pose": romp.home_pose, "twist": [0.4, 0, 0, 0, 0, 0]},
            strategy="window",
            window=0.01,
        )
        assert plan.status in ("window_not_met", "infeasible")
        assert plan.window_met is False
        assert any("window" in v for v in plan.violations)


ROWC_HOME = [1.5, 0.35, 0.59, 0.0, 0.0, 0.0]


@pytest.mark.parametrize("rid", ["rowc", "romp", "soft"])
def test_stiffness_of_a_stop_carries_no_tensions(tc: TestClient, rid: str) -> None:
    """/stiffness on distributed tensions: K and the tensions only when the distribution is
    applicable; a stop's candidate is the distribution's status, null tensions, a stop."""
    robot = _robot(tc, rid)
    for name, case in _cases(robot).items():
        method = "sotda_corners" if rid == "soft" else "barycenter"
        r = tc.post(f"{API}/robots/{rid}/stiffness", json={**case, "method": method})
        assert r.status_code == 200, r.text
        body = r.json()
        d = _rest_ok(tc, rid, {**case, "method": method})
        if d["action"] == "none":
            assert (body["status"], body["action"]) == ("ok", "none"), (name, body)
            assert body["tensions"] == d["tensions"]
        else:
            assert body["action"] == "emergency_stop", (name, body)
            assert body["tensions"] is None
            assert body["K"] is None
            assert body["status"] in (d["status"], "solver_error"), (name, body)
