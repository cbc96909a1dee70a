"""Workspace maps with the clear layer over REST (in-process app): the sync route, its PNG, the
job route and the orientation routes (sync + job) answer per-point ``clear``,
``feasible_and_clear`` and ``worst_clearance`` equal to ``/clearance`` pose by pose; off by
default (answers unchanged); bad fields are 422 naming them; the clearance work counts in the
synchronous size budget (413 naming ``region``)."""

from __future__ import annotations

import copy
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from tests.testlib import wait_until

from .conftest import TOKEN

AUTH = {"Authorization": f"Bearer {TOKEN}"}
API = "/api/v1/robots"
ROBOT = "rowc-ws-cell"
YAW = [0.0, 0.0, 0.05]  # ROWC's crossing lower pairs meet at zero yaw, clear at 0.05 rad
MARGIN = 0.0005
SLICE = {"kind": "slice", "axis": "z", "value": 0.45, "shape": [10, 8], "inset": 0.1}


@pytest.fixture(scope="module")
def cell(client: TestClient) -> str:
    """ROWC with a box and a sphere in its frame (a stored robot)."""
    d = copy.deepcopy(client.get(f"{API}/rowc").json()["definition"])
    d["name"] = ROBOT
    d["obstacles"] = [
        {"name": "block", "shape": "box", "centre": [0.9, 0.2, 0.3], "half_extents": [0.1] * 3},
        {"name": "ball", "shape": "sphere", "centre": [1.9, 0.5, 0.4], "radius": 0.06},
    ]
    r = client.post(API, json={"definition": d}, headers=AUTH)
    assert r.status_code == 201, r.text
    return ROBOT


def _clearance_of(
    client: TestClient, robot: str, points: list[list[float]], o: list[float]
) -> tuple[list[bool], list[float]]:
    poses = [p[:3] + o for p in points]
    j = client.post(
        f"{API}/{robot}/clearance", json={"poses": poses, "margin": MARGIN, "detail": "worst"}
    ).json()
    return [p["status"] == "clear" for p in j["poses"]], [p["worst"] for p in j["poses"]]


def _finished(client: TestClient, job_id: str) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        got: dict[str, Any] = client.get(f"/api/v1/jobs/{job_id}").json()
        return got if got["state"] in ("succeeded", "failed", "cancelled") else None

    info = wait_until(done, "the job finished")
    assert info is not None
    assert info["state"] == "succeeded", info["error"]
    return client.get(f"/api/v1/jobs/{job_id}/result").json()["result"]


def test_sync_map_layers_equal_the_clearance_route(client: TestClient, cell: str) -> None:
    body = {
        "region": SLICE,
        "orientations": [YAW],
        "interference": True,
        "interference_margin": MARGIN,
    }
    r = client.post(f"{API}/{cell}/workspace", json=body)
    assert r.status_code == 200, r.text
    j = r.json()
    clear, worst = _clearance_of(client, cell, j["points"], YAW)
    assert j["clear"] == clear
    assert 0 < sum(clear) < len(clear)
    assert j["feasible_and_clear"] == [f and c for f, c in zip(j["feasible"], clear)]
    assert j["interference_margin"] == MARGIN
    assert j["clear_fraction"] == pytest.approx(np.mean(clear))
    assert j["feasible_and_clear_fraction"] == pytest.approx(np.mean(j["feasible_and_clear"]))
    for got, exact in zip(j["worst_clearance"], worst):
        if exact < MARGIN:
            assert got == pytest.approx(exact, rel=0, abs=1e-9)  # exact below the margin
        else:
            assert MARGIN <= got <= exact + 1e-9  # a lower bound above it
    # off by default: the same map, no layer fields
    plain = client.post(f"{API}/{cell}/workspace", json={"region": SLICE, "orientations": [YAW]})
    p = plain.json()
    assert p["feasible"] == j["feasible"]
    assert p["margin"] == j["margin"]
    for key in ("clear", "feasible_and_clear", "worst_clearance", "clear_fraction"):
        assert p[key] is None, key
    # include_points false: the fractions only
    lean = client.post(f"{API}/{cell}/workspace", json={**body, "include_points": False}).json()
    assert lean["clear"] is None
    assert lean["clear_fraction"] == j["clear_fraction"]


def test_any_orientation_needs_one_feasible_and_clear(client: TestClient, cell: str) -> None:
    """Zero yaw (crossing pairs meet) or 0.05 rad: with 'any' a point is clear through the
    second orientation; with 'all' nowhere."""
    base = {
        "region": {"kind": "grid", "shape": [4, 3, 3], "inset": 0.15},
        "orientations": [[0.0, 0.0, 0.0], YAW],
        "interference": True,
        "interference_margin": MARGIN,
    }
    alls = client.post(f"{API}/{cell}/workspace", json=base).json()
    anys = client.post(f"{API}/{cell}/workspace", json={**base, "orientation_mode": "any"}).json()
    clear, _ = _clearance_of(client, cell, anys["points"], YAW)
    assert alls["clear_fraction"] == 0.0
    assert anys["clear"] == clear
    at_yaw = client.post(
        f"{API}/{cell}/workspace", json={**base, "orientations": [YAW], "orientation_mode": "all"}
    ).json()
    assert anys["feasible_and_clear"] == at_yaw["feasible_and_clear"]


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"interference": True, "interference_margin": 11.0}, "interference_margin"),
        ({"interference": True, "interference_margin": "wide"}, "interference_margin"),
        ({"interference": "maybe"}, "interference"),
    ],
)
@pytest.mark.parametrize("route", ["workspace", "workspace/plot", "workspace/orientation"])
def test_bad_fields_name_them(
    client: TestClient, body: dict[str, Any], field: str, route: str
) -> None:
    r = client.post(f"{API}/rowc/{route}", json={"region": SLICE, **body})
    assert r.status_code == 422
    assert field in (r.json()["error"]["field"] or "")


def test_clearance_work_counts_in_the_sync_budget(
    client: TestClient, cell: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """80 points × 54 pairs = 4320 clearances: past a limit of 4000 the sync routes answer 413
    naming ``region`` and the job route; the same map without interference is served."""
    import service.routes.workspace as routes

    monkeypatch.setattr(routes, "MAX_SYNC_CLEARANCE_VALUES", 4000)
    body = {"region": SLICE, "interference": True}
    for route in ("workspace", "workspace/plot"):
        r = client.post(f"{API}/{cell}/{route}", json=body)
        assert r.status_code == 413, route
        err = r.json()["error"]
        assert err["field"] == "region"
        assert "54 clearance pairs" in err["message"]
        assert "/workspace/jobs" in err["message"]
    o = client.post(f"{API}/{cell}/workspace/orientation", json={**body, "kind": "constant"}).json()
    assert o["error"]["field"] == "region"
    assert "/workspace/orientation/jobs" in o["error"]["message"]
    assert client.post(f"{API}/{cell}/workspace", json={"region": SLICE}).status_code == 200


def test_job_equals_the_sync_map(client: TestClient, cell: str) -> None:
    body = {
        "region": SLICE,
        "orientations": [YAW],
        "interference": True,
        "interference_margin": MARGIN,
    }
    sync = client.post(f"{API}/{cell}/workspace", json=body).json()
    job = client.post(f"{API}/{cell}/workspace/jobs", json=body, headers=AUTH)
    assert job.status_code == 202, job.text
    got = _finished(client, job.json()["id"])
    for key in (
        "feasible",
        "margin",
        "clear",
        "feasible_and_clear",
        "worst_clearance",
        "clear_fraction",
        "feasible_and_clear_fraction",
        "interference_margin",
    ):
        assert got[key] == sync[key], key


def test_orientation_maps_sync_and_job(client: TestClient, cell: str) -> None:
    """A max-tilt cone at yaw 0.05: clear = clear at every orientation of the set,
    ``max_clear_tilt`` ≤ ``max_tilt``; the job equals the sync answer."""
    body = {
        "region": SLICE,
        "kind": "max_tilt",
        "half_angle": 0.1,
        "rings": 2,
        "azimuths": 4,
        "yaws": [0.05],
        "interference": True,
        "interference_margin": MARGIN,
    }
    r = client.post(f"{API}/{cell}/workspace/orientation", json=body)
    assert r.status_code == 200, r.text
    sync = r.json()
    upright, _ = _clearance_of(client, cell, sync["points"], YAW)
    # clear at every orientation ⇒ clear upright
    assert all(u for u, c in zip(upright, sync["clear"]) if c)
    assert any(m is not None for m in sync["max_clear_tilt"])  # the upright ring clears
    for mt, mct in zip(sync["max_tilt"], sync["max_clear_tilt"]):
        assert mct is None or (mt is not None and mct <= mt)
    job = client.post(f"{API}/{cell}/workspace/orientation/jobs", json=body, headers=AUTH)
    assert job.status_code == 202, job.text
    got = _finished(client, job.json()["id"])
    for key in ("clear", "feasible_and_clear", "worst_clearance", "max_clear_tilt", "max_tilt"):
        assert got[key] == sync[key], key
    plain = client.post(
        f"{API}/{cell}/workspace/orientation", json={**body, "interference": False}
    ).json()
    assert plain["max_clear_tilt"] is None
    assert plain["max_tilt"] == sync["max_tilt"]


def _png_width(png: bytes) -> int:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return int(struct.unpack(">I", png[16:20])[0])


@pytest.mark.slow  # long tier (scripts/test.sh): PNG plots
def test_png_route_draws_the_three_layers(client: TestClient, cell: str) -> None:
    body = {"region": SLICE, "orientations": [YAW], "interference": True}
    r = client.post(f"{API}/{cell}/workspace/plot", json=body)
    assert r.status_code == 200, r.text
    plain = client.post(f"{API}/{cell}/workspace/plot", json={"region": SLICE})
    assert _png_width(r.content) == 1430  # three panels, 13 in at 110 dpi
    assert _png_width(plain.content) < 1430
    grid = client.post(
        f"{API}/{cell}/workspace/plot",
        json={"region": {"kind": "grid", "shape": [4, 4, 3]}, "interference": True},
    )
    assert grid.status_code == 200, grid.text
    assert _png_width(grid.content) > 0  # a grid: its layers of the feasible ∧ clear points
    orient = client.post(
        f"{API}/{cell}/workspace/orientation",
        json={
            "region": SLICE,
            "kind": "total",
            "half_angle": 0.05,
            "rings": 1,
            "azimuths": 4,
            "yaws": [0.05],
            "interference": True,
            "plot": True,
        },
    )
    assert orient.status_code == 200, orient.text
    import base64

    assert _png_width(base64.b64decode(orient.json()["plot_png_base64"])) == 1430


def test_cli_interference_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``cdpr workspace ROBOT --slice … --interference --margin M`` (in-process): the fractions
    of the layers; an orientation map with ``--margin`` alone (it implies the layer)."""
    import json

    from service.cli import main

    base = ["--local", "--db", str(tmp_path / "cli.sqlite3")]
    png = tmp_path / "clear.png"
    args = ["workspace", "rowc", "--slice", "z=0.45", "--shape", "8", "6"]
    assert main([*base, *args, "--interference", "--margin", "0.001", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["interference_margin"] == 0.001
    assert out["clear_fraction"] == 0.0  # ROWC's crossing pairs meet at zero orientation
    assert out["feasible_and_clear_fraction"] == 0.0
    assert _png_width(png.read_bytes()) == 1430
    assert main([*base, *args, "--orientation", "constant", "--euler", *map(str, YAW)]) == 0
    assert "clear_fraction" not in json.loads(capsys.readouterr().out)
    assert (
        main(
            [*base, *args, "--orientation", "constant", "--euler", *map(str, YAW), "--margin", "0"]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["clear_fraction"] > 0.0
