"""The stream's AsyncAPI document is valid AsyncAPI 3.0 and the frames the service sends match it.

The document is checked by the AsyncAPI project's own parser (``@asyncapi/parser``, Node, in
tools/asyncapi: installed with ``npm ci`` when missing; the test is skipped only when Node or
npm is absent). Real frames — at least 1,000 per status, in both encodings — are validated by
ajv against the payload schema of the message they are sent as (``replyJson``,
``errorReplyMsgpack``, …; reply schemas are closed, so an undocumented field fails too).

Where the frames come from: :meth:`service.stream.endpoint.StreamSession.handle`, the function the
websocket endpoint answers every frame with (a sample is also sent over a real websocket to
show the two agree). ``feasible``, ``infeasible``, ``out_of_bounds``, ``singular`` and
``degenerate`` (a wrench on the feasibility boundary, found by bisection) come from real
physics; ``unstable``, ``solver_error`` and ``internal_error`` from a distribution that
answers, or fails, that way (the solver's outcome is injected; the framing is the service's);
``malformed`` and ``invalid_input`` from broken messages.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest
from fastapi.testclient import TestClient

import service.stream.endpoint as stream_module
from api_schemas.asyncapi import CLOSE_CODES, stream_asyncapi
from api_schemas.stream import (
    ACTIONS,
    CLOSE_POLICY,
    CLOSE_UNKNOWN_ROBOT,
    ERROR_STATUSES,
    REPLY_STATUSES,
    STREAM_METHODS,
)
from service.stream.endpoint import StreamSession
from solvers.tension import DistributionContext, Method, Status, distribute

from .conftest import ROWC_POSE, TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
TOOL = Path(__file__).resolve().parents[2] / "tools" / "asyncapi"
PER_STATUS = 1000
ENCODINGS = ("json", "msgpack")
SUFFIX = {"json": "Json", "msgpack": "Msgpack"}
Frame = dict[str, Any]


# -- the validator -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def validator(tmp_path_factory: pytest.TempPathFactory) -> Callable[..., dict[str, Any]]:
    """``validate(document, frames=None)`` -> the report of tools/asyncapi/validate.mjs (its
    exit code under ``returncode``)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("Node.js and npm are needed for the AsyncAPI parser (tools/asyncapi)")
    if not (TOOL / "node_modules" / "@asyncapi" / "parser").is_dir():
        subprocess.run(
            [npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"],
            cwd=TOOL,
            check=True,
            capture_output=True,
            timeout=900,
        )
    tmp = tmp_path_factory.mktemp("asyncapi")

    def validate(document: dict[str, Any], frames: list[Frame] | None = None) -> dict[str, Any]:
        doc_path, frames_path = tmp / "document.json", tmp / "frames.json"
        doc_path.write_text(json.dumps(document))
        args = [node, "validate.mjs", str(doc_path)]
        if frames is not None:
            frames_path.write_text(json.dumps(frames))
            args.append(str(frames_path))
        done = subprocess.run(
            args, cwd=TOOL, capture_output=True, text=True, timeout=600, check=False
        )
        assert done.stdout, done.stderr
        report: dict[str, Any] = json.loads(done.stdout)
        report["returncode"] = done.returncode
        return report

    return validate


def test_the_served_document_is_valid_asyncapi(client: TestClient, validator: Any) -> None:
    doc = client.get("/api/v1/asyncapi.json").json()
    report = validator(doc)
    assert report["errors"] == [], report["errors"]
    assert report["returncode"] == 0
    assert set(report["messages"]) == {
        f"{name}{s}" for name in ("state", "reply", "errorReply") for s in SUFFIX.values()
    }


def test_the_parser_catches_a_broken_document(validator: Any) -> None:
    """The check can fail: a client-side action and a reply to a missing channel are errors."""
    doc = stream_asyncapi("test")
    doc["operations"]["receiveState"]["action"] = "reply"
    doc["operations"]["receiveState"]["reply"]["channel"] = {"$ref": "#/channels/nowhere"}
    report = validator(doc)
    assert report["returncode"] == 1
    assert report["errors"]


def test_document_is_written_from_the_service_side() -> None:
    """The service receives the state and replies on the same channel, paired by seq, in both
    content types; the closed sets are the ones the code uses."""
    doc = stream_asyncapi("test")
    (op,) = doc["operations"].values()
    assert op["action"] == "receive"
    assert op["messages"] == [
        {"$ref": "#/channels/controlStream/messages/stateJson"},
        {"$ref": "#/channels/controlStream/messages/stateMsgpack"},
    ]
    assert {m["$ref"].rsplit("/", 1)[1] for m in op["reply"]["messages"]} == {
        "replyJson",
        "replyMsgpack",
        "errorReplyJson",
        "errorReplyMsgpack",
    }
    messages = doc["components"]["messages"]
    assert {m["contentType"] for m in messages.values()} == {
        "application/json",
        "application/msgpack",
    }
    assert doc["components"]["correlationIds"]["seq"]["location"] == "$message.payload#/seq"
    assert all(
        m["correlationId"] == {"$ref": "#/components/correlationIds/seq"} for m in messages.values()
    )
    server = doc["servers"]["service"]
    assert server["host"] == "{host}:{port}"
    assert set(server["variables"]) == {"host", "port"}
    schemas = doc["components"]["schemas"]
    assert schemas["StreamReply"]["properties"]["status"]["enum"] == list(REPLY_STATUSES)
    assert schemas["StreamReply"]["properties"]["action"]["enum"] == list(ACTIONS)
    assert schemas["StreamErrorReply"]["properties"]["status"]["enum"] == list(ERROR_STATUSES)
    method = schemas["StreamMessage"]["properties"]["method"]["anyOf"][0]
    assert method["enum"] == list(STREAM_METHODS)
    assert schemas["CloseCode"]["enum"] == list(CLOSE_CODES)
    # the closed sets are the code's: the solver's statuses, the session's stream methods
    # every solver status but smooth_slack's wrench_error (not a stream method), and the
    # interference check's status (?check_interference=true)
    assert set(REPLY_STATUSES) == {s.value for s in Status} - {"wrench_error"} | {
        stream_module.INTERFERENCE
    }
    assert set(STREAM_METHODS) == set(stream_module._METHODS)
    assert set(STREAM_METHODS) <= {m.value for m in Method}


def test_refusals_close_with_documented_codes(client: TestClient) -> None:
    for url, code in (
        ("/api/v1/robots/no-such-robot/stream", CLOSE_UNKNOWN_ROBOT),
        ("/api/v1/robots/rowc/stream?nu=2", CLOSE_POLICY),
    ):
        with client.websocket_connect(url, headers=dict(AUTH)) as ws:
            message = ws.receive()
        assert message["type"] == "websocket.close"
        assert message["code"] == code
        assert code in CLOSE_CODES


# -- real frames ---------------------------------------------------------------------------
class Frames:
    """Collects the frames sessions send, labelled by the message they are sent as."""

    def __init__(self, state: Any) -> None:
        self.state = state
        self.frames: list[Frame] = []
        self.sessions: dict[tuple[str, str, str], StreamSession] = {}
        self.seq = 0
        self.counts: Counter[str] = Counter()

    def session(self, robot_id: str, encoding: str, method: str = "barycenter") -> StreamSession:
        key = (robot_id, encoding, method)
        if key not in self.sessions:
            check = method.endswith("+check")  # a session with ?check_interference=true
            self.sessions[key] = StreamSession(
                self.state,
                robot_id,
                encoding,
                method.removesuffix("+check"),
                0.5,
                "I",
                interference=(check, 0.0),
            )
        return self.sessions[key]

    def send(
        self,
        robot_id: str,
        encoding: str,
        message: Any,
        method: str = "barycenter",
        raw: bytes | str | None = None,
    ) -> Frame:
        """Answer ``message`` (or the ``raw`` frame) and keep the reply."""
        s = self.session(robot_id, encoding, method)
        if raw is None:
            raw = msgpack.packb(message) if encoding == "msgpack" else json.dumps(message)
        out = s.handle(raw)
        reply: Frame = msgpack.unpackb(out, raw=False) if encoding == "msgpack" else json.loads(out)
        name = "errorReply" if "error" in reply else "reply"
        self.frames.append({"message": name + SUFFIX[encoding], "payload": reply})
        self._count(reply)
        return reply

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def statuses(self) -> Counter[str]:
        return self.counts

    def _count(self, reply: Frame) -> None:
        self.counts[reply["status"]] += 1


def _random_state(
    rng: np.random.Generator, home: np.ndarray, scale: float
) -> tuple[list[float], list[float]]:
    pose = home.copy()
    pose[:3] += rng.normal(0.0, 0.05, 3)
    return pose.tolist(), (rng.normal(0.0, 1.0, 6) * scale).tolist()


#: status -> the states that mostly produce it: (robot, method, wrench scale [N, N·m])
PHYSICS: dict[str, list[tuple[str, str, float]]] = {
    "feasible": [("rowc", m, 3.0) for m in sorted(set(STREAM_METHODS) - {"pseudo_inverse"})]
    + [("romp", m, 100.0) for m in sorted(STREAM_METHODS)],
    "infeasible": [("rowc", m, 3000.0) for m in sorted(STREAM_METHODS)]
    + [("romp", "barycenter", 1e5)],
    # the minimum-norm tensions of ROWC leave [t_min, t_max] though a feasible set exists
    "out_of_bounds": [("rowc", "pseudo_inverse", 3.0), ("rowc", "pseudo_inverse", 30.0)],
}


def _physics(f: Frames, rng: np.random.Generator) -> None:
    """feasible, infeasible and out_of_bounds from random states near the home poses (the
    pseudo-inverse gives out_of_bounds where its answer leaves the bounds)."""
    for status, plans in PHYSICS.items():
        start = f.statuses()[status]
        for k in range(5 * PER_STATUS):
            if f.statuses()[status] - start >= PER_STATUS:
                break
            robot_id, method, scale = plans[k % len(plans)]
            home = np.asarray(f.session(robot_id, "json", method).robot.home_pose)
            pose, wrench = _random_state(rng, home, scale)
            f.send(
                robot_id,
                ENCODINGS[k % 2],
                {"seq": f.next_seq(), "pose": pose, "external_wrench": wrench},
                method,
            )


def _singular(f: Frames, rng: np.random.Generator) -> None:
    """A pose where an anchor sits on its exit point (a cable of zero length)."""
    robot = f.session("rowc", "json").robot
    for k in range(PER_STATUS + 10):
        i = k % robot.m
        pose = [*(robot.exit_points[i] - robot.anchor_points[i]).tolist(), 0.0, 0.0, 0.0]
        f.send(
            "rowc",
            ENCODINGS[k % 2],
            {"seq": f.next_seq(), "pose": pose, "external_wrench": rng.normal(0, 3, 6).tolist()},
            ("barycenter", "closed_form", "sotda_corners")[k % 3],
        )


def _boundary_scale(robot: Any, pose: np.ndarray, direction: np.ndarray) -> float | None:
    """The largest s with a non-empty feasible set for the wrench s·direction (bisection)."""
    ctx = DistributionContext(robot)

    def empty(s: float) -> bool:
        ctx.previous = None
        return (
            distribute(robot, pose, external_wrench=s * direction, context=ctx).status
            is Status.INFEASIBLE
        )

    lo, hi = 0.0, 1.0
    while not empty(hi):
        hi *= 2.0
        if hi > 1e5:
            return None
    if empty(lo):
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if empty(mid) else (mid, hi)
    return lo


def _degenerate(f: Frames, rng: np.random.Generator) -> None:
    """Wrenches on the feasibility boundary: the feasible polygon shrinks to a point or a
    segment (no interior); every polygon method answers degenerate there."""
    robot = f.session("rowc", "json").robot
    home = np.asarray(robot.home_pose, dtype=float)
    found = 0
    while f.statuses()["degenerate"] < PER_STATUS and found < 200:
        d = rng.normal(0.0, 1.0, 6)
        d /= np.linalg.norm(d)
        s = _boundary_scale(robot, home, d)
        if s is None:
            continue
        found += 1
        for k in range(50):
            f.send(
                "rowc",
                ENCODINGS[k % 2],
                {"seq": f.next_seq(), "pose": home.tolist(), "external_wrench": (s * d).tolist()},
                ("barycenter", "sotda_corners", "intermediate")[k % 3],
            )


@pytest.fixture
def injected(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Make the stream's distribution answer ``outcome['status']`` or raise
    ``outcome['raise']`` (messages with a ``nu`` take that path)."""
    outcome: dict[str, Any] = {}
    real = distribute  # the function service.stream.endpoint calls (imported from solvers.tension)

    def fake(*args: Any, **kwargs: Any) -> Any:
        if "raise" in outcome:
            raise outcome["raise"]
        d = real(*args, **kwargs)
        if "status" not in outcome:  # no outcome set (e.g. the warm-up of a new session)
            return d
        return dataclasses.replace(d, status=outcome["status"], action="emergency_stop")

    monkeypatch.setattr(stream_module, "distribute", fake)
    monkeypatch.setattr(stream_module.log, "disabled", True)  # a thousand injected tracebacks
    return outcome


def _injected(f: Frames, outcome: dict[str, Any], rng: np.random.Generator) -> None:
    """unstable (the solver found no elastically stable choice), solver_error (a numerical
    library failed), internal_error (a bug): each framed by the service."""
    home = np.asarray(f.session("rowc", "json").robot.home_pose, dtype=float)
    for key, value in (
        ("status", Status.UNSTABLE),
        ("raise", np.linalg.LinAlgError("SVD")),
        ("raise", KeyError("bug")),
    ):
        outcome.clear()
        outcome[key] = value
        for k in range(PER_STATUS + 10):
            pose, wrench = _random_state(rng, home, 3.0)
            f.send(
                "rowc",
                ENCODINGS[k % 2],
                {"seq": f.next_seq(), "pose": pose, "external_wrench": wrench, "nu": 0.25},
                "sotda_corners",
            )
    outcome.clear()


def _interference(f: Frames, rng: np.random.Generator) -> None:
    """Sessions that check interference: ROWC near home with no turn about z interferes (its
    crossing lower cables meet), turned by 0.05 rad it is clear (a feasible reply with the
    clearance fields)."""
    home = np.asarray(f.session("rowc", "json").robot.home_pose, dtype=float)
    for k in range(PER_STATUS + PER_STATUS // 8 + 10):
        pose = home.copy()
        pose[:3] += rng.normal(0.0, 0.01, 3)
        pose[5] = 0.0 if k % 10 else 0.05
        f.send(
            "rowc",
            ENCODINGS[k % 2],
            {"seq": f.next_seq(), "pose": pose.tolist()},
            ("barycenter", "sotda_corners")[k % 2] + "+check",
        )


def _broken(f: Frames, rng: np.random.Generator) -> None:
    """malformed frames and invalid messages (each error reply names its code as status)."""
    home = list(ROWC_POSE)
    invalid: list[Callable[[int], Any]] = [
        lambda i: {"seq": i},  # no pose
        lambda i: {"seq": -i, "pose": home},
        lambda i: {"seq": i, "pose": home[:5]},
        lambda i: {"seq": i, "pose": home, "method": "qp_min_norm"},  # not a stream method
        lambda i: {"seq": i, "pose": home, "nu": 1.5},
        lambda i: {"seq": i, "pose": [*home[:3], 9.0, 0.0, 0.0]},  # angle beyond 2π
        lambda i: {"seq": i, "pose": home, "twist": [0.0] * 5},
        lambda i: [i, home],
    ]
    for k in range(PER_STATUS + 10):
        enc = ENCODINGS[k % 2]
        f.send("rowc", enc, None, raw=b"\xc1\xff" if enc == "msgpack" else "{not json " + str(k))
        f.send("rowc", enc, invalid[k % len(invalid)](f.next_seq()))
    del rng


def test_real_frames_of_every_status_match_the_document(
    client: TestClient, validator: Any, injected: dict[str, Any]
) -> None:
    """Property: every reply frame the service sends, of every status and in both encodings,
    is valid against the payload schema of its message (ajv on the parsed document)."""
    rng = np.random.default_rng(20261222)
    f = Frames(client.app.state.cdpr)  # type: ignore[attr-defined]
    _physics(f, rng)
    _singular(f, rng)
    _degenerate(f, rng)
    _injected(f, injected, rng)
    _interference(f, rng)
    _broken(f, rng)
    counts = f.statuses()
    for status in (*REPLY_STATUSES, *ERROR_STATUSES):
        assert counts[status] >= PER_STATUS, (status, counts)
    assert set(counts) <= {*REPLY_STATUSES, *ERROR_STATUSES}, counts
    assert {fr["payload"]["action"] for fr in f.frames} == set(ACTIONS)
    by_message = Counter(fr["message"] for fr in f.frames)
    assert all(
        by_message[f"{name}{s}"] > PER_STATUS
        for name in ("reply", "errorReply")
        for s in SUFFIX.values()
    ), by_message
    report = validator(client.get("/api/v1/asyncapi.json").json(), f.frames)
    assert report["errors"] == []
    assert report["failures"] == [], report["failures"][:3]
    assert report["checked"] == dict(by_message)
    assert report["returncode"] == 0


def test_an_undocumented_field_fails_validation(client: TestClient, validator: Any) -> None:
    """The frame check can fail: a reply with an extra field or a status outside the enum."""
    with client.websocket_connect("/api/v1/robots/rowc/stream", headers=dict(AUTH)) as ws:
        ws.send_json({"seq": 1, "pose": ROWC_POSE})
        reply = ws.receive_json()
    frames = [
        {"message": "replyJson", "payload": reply},
        {"message": "replyJson", "payload": {**reply, "tension_hint": [1.0]}},
        {"message": "replyJson", "payload": {**reply, "status": "clipped"}},
    ]
    report = validator(client.get("/api/v1/asyncapi.json").json(), frames)
    assert report["returncode"] == 1
    assert sorted(fail["index"] for fail in report["failures"]) == [1, 2]


def test_wire_frames_are_the_sessions_frames(client: TestClient, validator: Any) -> None:
    """Frames over a real websocket (both encodings) validate too, and have the fields the
    session's frames have."""
    frames: list[Frame] = []
    for enc, sub in (("json", "cdpr.v1.json"), ("msgpack", "cdpr.v1.msgpack")):
        with client.websocket_connect(
            "/api/v1/robots/rowc/stream", headers=dict(AUTH), subprotocols=[sub]
        ) as ws:
            for i, msg in enumerate(
                [
                    {"seq": 1, "pose": ROWC_POSE},
                    {"seq": 2, "pose": ROWC_POSE, "external_wrench": [0, 5000, 0, 0, 0, 0]},
                    {"seq": 3},
                ]
            ):
                if enc == "json":
                    ws.send_text(json.dumps(msg))
                    reply = json.loads(ws.receive_text())
                else:
                    ws.send_bytes(msgpack.packb(msg))
                    got = ws.receive()
                    assert "bytes" in got, got
                    reply = msgpack.unpackb(got["bytes"], raw=False)
                assert reply["seq"] == i + 1
                name = "errorReply" if "error" in reply else "reply"
                frames.append({"message": name + SUFFIX[enc], "payload": reply})
    assert [fr["payload"]["status"] for fr in frames] == [
        "feasible",
        "infeasible",
        "invalid_input",
    ] * 2
    report = validator(client.get("/api/v1/asyncapi.json").json(), frames)
    assert report["failures"] == []
    assert report["returncode"] == 0
