"""Orientation-workspace jobs over REST (process pool): constant, total and max-tilt maps, their
limits (422 naming the field, 413 past the pose budget), plots; job results encoded from numpy
arrays equal those encoded from JSON lists."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service.convert import jsonable
from service.jobs.store import ENCODING, decode_result, encode_result
from tests.testlib import wait_until

ROUTE = "/api/v1/robots/romp/workspace/orientation/jobs"
SLICE = {"kind": "slice", "axis": "z", "value": 1.5175, "shape": [12, 10]}


def _result(client: TestClient, auth: dict, body: dict) -> dict:
    r = client.post(ROUTE, headers=auth, json=body)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["kind"] == "orientation_workspace"
    info = wait_until(
        lambda: (
            (i := client.get(f"/api/v1/jobs/{job['id']}").json())["state"]
            in ("succeeded", "failed", "cancelled")
            and i
        ),
        "the job finished",
    )
    assert info["state"] == "succeeded", info["error"]
    return client.get(f"/api/v1/jobs/{job['id']}/result").json()["result"] | {"_id": job["id"]}


def test_max_tilt_total_and_constant_maps(client: TestClient, auth: dict) -> None:
    tilt = _result(
        client,
        auth,
        {
            "region": SLICE,
            "kind": "max_tilt",
            "half_angle": 0.4,
            "rings": 4,
            "azimuths": 6,
            "plot": True,
        },
    )
    assert tilt["n_orientations"] == 25
    assert tilt["n_poses"] == 120 * 25
    np.testing.assert_allclose(tilt["tilt_angles"], [0.0, 0.1, 0.2, 0.3, 0.4])
    max_tilt = np.array([np.nan if t is None else t for t in tilt["max_tilt"]])
    reached = tilt["tilt_reached_fraction"]
    assert reached == sorted(reached, reverse=True)  # a wider cone is feasible at fewer points
    assert reached[0] == np.isfinite(max_tilt).mean()
    # feasible for the whole cone <=> the deepest ring is the last
    np.testing.assert_array_equal(tilt["feasible"], max_tilt == 0.4)
    assert tilt["feasible_fraction"] == reached[-1]
    png = client.get(f"/api/v1/jobs/{tilt['_id']}/plot.png")
    assert png.content[:4] == b"\x89PNG"

    total = _result(
        client,
        auth,
        {"region": SLICE, "kind": "total", "half_angle": 0.4, "rings": 4, "azimuths": 6},
    )
    assert total["feasible"] == tilt["feasible"]
    assert total["margin"] == tilt["margin"]
    upright = _result(
        client, auth, {"region": SLICE, "kind": "constant", "orientation": [0.0, 0.0, 0.0]}
    )
    assert upright["n_orientations"] == 1
    np.testing.assert_array_equal(upright["feasible"], np.isfinite(max_tilt))


def test_orientation_requests_are_bounded(client: TestClient, auth: dict) -> None:
    r = client.post(ROUTE, headers=auth, json={"rings": 90, "azimuths": 200})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "azimuths"
    r = client.post(ROUTE, headers=auth, json={"half_angle": 2.0})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "half_angle"
    r = client.post(
        ROUTE,
        headers=auth,
        json={"region": {"kind": "points", "points": [[0, 0, 1.5, 0, 0, 0]] * 2}},
    )
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "region.points"
    big = {"region": {"kind": "grid", "shape": [100, 100, 100]}, "rings": 90, "azimuths": 100}
    r = client.post(ROUTE, headers=auth, json=big)
    assert r.status_code == 413
    assert "CDPR_MAX_JOB_POSES" in r.json()["error"]["message"]
    assert client.post(ROUTE, json={}).status_code == 401


def test_arrays_encode_like_their_json_lists() -> None:
    """encode_result(arrays) decodes to what encode_result(jsonable lists) decodes to."""
    rng = np.random.default_rng(3)
    margin = rng.normal(size=40)
    margin[[2, 7, 9]] = [np.inf, -np.inf, np.nan]
    arrays = {
        "points": rng.random((40, 3)),
        "feasible": margin > 0,
        "margin": margin,
        "short": margin[:5],
        "levels": np.arange(40),
    }
    lists = {k: [bool(x) for x in v] if v.dtype == bool else jsonable(v) for k, v in arrays.items()}
    assert decode_result(ENCODING, encode_result(arrays)) == lists


@pytest.mark.slow  # long tier (scripts/test.sh)
def test_cli_max_tilt_map_with_plot(tmp_path, capsys) -> None:
    """``cdpr workspace ROBOT --orientation max_tilt`` runs the job and writes the PNG."""
    import json

    from service.cli.commands import main

    png = tmp_path / "tilt.png"
    assert (
        main(
            [
                "--local",
                "--db",
                str(tmp_path / "cli.sqlite3"),
                "workspace",
                "romp",
                "--slice",
                "z=1.5175",
                "--shape",
                "10",
                "8",
                "--orientation",
                "max_tilt",
                "--half-angle",
                "0.2",
                "--rings",
                "2",
                "--azimuths",
                "4",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["orientation_kind"] == "max_tilt"
    assert out["n_orientations"] == 9
    assert png.read_bytes()[:4] == b"\x89PNG"
