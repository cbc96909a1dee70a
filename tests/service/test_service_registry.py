"""Robot registry through the real app: presets, create, versioned update, delete, errors."""

from __future__ import annotations

import copy

import yaml
from fastapi.testclient import TestClient


def test_presets_always_listed_and_read_only(
    client: TestClient, rowc_definition: dict, auth: dict
) -> None:
    ids = [r["id"] for r in client.get("/api/v1/robots").json()["robots"]]
    assert ids[:2] == ["romp", "rowc"]
    romp = client.get("/api/v1/robots/romp").json()
    assert romp["preset"] is True
    assert romp["cables"] == 8
    assert romp["redundancy"] == 2
    for verb, path in (("put", "/api/v1/robots/romp"), ("delete", "/api/v1/robots/rowc")):
        body = {"definition": rowc_definition} if verb == "put" else None
        r = client.request(verb.upper(), path, json=body, headers=auth)
        assert r.status_code == 403, r.text
        assert r.json()["error"]["code"] == "read_only"
    r = client.post("/api/v1/robots", json={"definition": rowc_definition}, headers=auth)
    assert r.status_code == 403  # id defaults to the name 'rowc': a preset


def test_create_update_conflict_delete(
    client: TestClient, rowc_definition: dict, auth: dict
) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "Cell-A"
    r = client.post("/api/v1/robots", json={"definition": d}, headers=auth)
    assert r.status_code == 201, r.text
    assert r.json()["id"] == "cell-a"
    assert r.json()["version"] == 1
    assert r.headers["etag"] == '"1"'
    assert r.json()["provenance"]["source"] == "upload"
    # duplicate id -> 409
    assert client.post("/api/v1/robots", json={"definition": d}, headers=auth).status_code == 409
    # update with If-Match -> version 2
    d["platform"]["mass"] = 15.0
    r = client.put(
        "/api/v1/robots/cell-a", json={"definition": d}, headers={**auth, "If-Match": '"1"'}
    )
    assert r.status_code == 200
    assert r.json()["version"] == 2
    assert r.json()["definition"]["platform"]["mass"] == 15.0
    # stale expected_version -> 409
    r = client.put(
        "/api/v1/robots/cell-a", json={"definition": d, "expected_version": 1}, headers=auth
    )
    assert r.status_code == 409
    assert r.json()["error"]["field"] == "expected_version"
    # both versions readable
    versions = client.get("/api/v1/robots/cell-a/versions").json()["versions"]
    assert [v["version"] for v in versions] == [1, 2]
    old = client.get("/api/v1/robots/cell-a", params={"version": 1}).json()
    assert old["definition"]["platform"]["mass"] == 14.0
    # delete with a stale If-Match -> 409; then delete -> gone
    r = client.delete("/api/v1/robots/cell-a", headers={**auth, "If-Match": '"1"'})
    assert r.status_code == 409
    assert client.delete("/api/v1/robots/cell-a", headers=auth).status_code == 200
    assert client.get("/api/v1/robots/cell-a").status_code == 404


def test_yaml_upload(client: TestClient, rowc_definition: dict, auth: dict) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "yaml-bot"
    r = client.post(
        "/api/v1/robots", json={"text": yaml.safe_dump(d), "format": "yaml"}, headers=auth
    )
    assert r.status_code == 201, r.text
    assert r.json()["cables"] == 8


def test_bad_definitions_name_the_field(
    client: TestClient, rowc_definition: dict, auth: dict
) -> None:
    d = copy.deepcopy(rowc_definition)
    d["name"] = "broken"
    d["cables"][3]["exit_point"] = [1.0, 2.0]
    r = client.post("/api/v1/robots", json={"definition": d}, headers=auth)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "cables[3].exit_point"
    r = client.post("/api/v1/robots", json={"text": "{not json", "format": "json"}, headers=auth)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "text"
    r = client.post("/api/v1/robots", json={"definition": d, "text": "x"}, headers=auth)
    assert r.status_code == 422
    r = client.post("/api/v1/robots", json={"definition": d, "id": "Bad Id!"}, headers=auth)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "id"


def test_unknown_robot_is_404(client: TestClient, auth: dict) -> None:
    for path in ("/api/v1/robots/nope", "/api/v1/robots/nope/versions"):
        r = client.get(path)
        assert r.status_code == 404
        assert r.json()["error"]["code"] == "not_found"
    r = client.post("/api/v1/robots/nope/geometry", json={})
    assert r.status_code == 404
    r = client.put("/api/v1/robots/nope", json={"definition": {"name": "x"}}, headers=auth)
    assert r.status_code in (404, 422)


def test_parsed_robot_cache_is_bounded(tmp_path) -> None:
    """Rewriting a robot many times keeps at most CACHE_SIZE parsed versions in memory."""
    from service import registry as reg
    from service.db import Database

    db = Database(tmp_path / "r.sqlite3")
    r = reg.Registry(db)
    d = dict(r.get("rowc").definition, name="churn")
    r.create(d, "churn", {})
    for _ in range(reg.CACHE_SIZE + 20):
        r.update("churn", d, None, {})
    assert len(r._cache) <= reg.CACHE_SIZE
    assert r.get("churn", 1).version == 1  # evicted versions parse again on demand
    db.close()


def test_stored_versions_per_robot_are_bounded(tmp_path) -> None:
    """Past max_versions the oldest versions go, except one a calibration names."""
    from service import registry as reg
    from service.db import Database

    db = Database(tmp_path / "v.sqlite3")
    r = reg.Registry(db, max_versions=5)
    d = dict(r.get("rowc").definition, name="kept")
    r.create(d, "kept", {})
    r.update("kept", d, None, {})
    with db.transaction() as cur:
        cur.execute("INSERT INTO calibrations VALUES ('c1', 'kept', 2, NULL, 'now', '{}')")
    for _ in range(10):
        r.update("kept", d, None, {})
    assert [v.version for v in r.versions("kept")] == [2, 8, 9, 10, 11, 12]
    assert r.get("kept").version == 12
    db.close()


def test_3dof_presets_and_pairing_warnings(client: TestClient, auth: dict, caplog) -> None:
    """camera4 and planar4 are built in; a planar file whose separately listed platform points
    are read in the wrong order registers, with warnings naming the crossing cables (also
    logged); the planar wrench matrix has the rows fx, fy, mz."""
    robots = {r["id"]: r for r in client.get("/api/v1/robots").json()["robots"]}
    assert robots["camera4"]["motion"] == "point_mass"
    assert robots["planar4"]["motion"] == "planar"
    assert robots["planar4"]["dof"] == 3
    assert robots["planar4"]["warnings"] == []
    d = copy.deepcopy(client.get("/api/v1/robots/planar4").json()["definition"])
    d["name"] = "planar-unpaired"
    for c in d["cables"]:
        del c["platform_point_index"]
    with caplog.at_level("WARNING", logger="cdpr.registry"):
        r = client.post("/api/v1/robots", json={"definition": d}, headers=auth)
    assert r.status_code == 201, r.text
    warnings = r.json()["warnings"]
    assert any("cables[0] and cables[3] cross" in w for w in warnings)
    assert any(getattr(rec, "warnings", None) == warnings for rec in caplog.records)
    r = client.post("/api/v1/robots/planar4/wrench-matrix", json={"pose": [0.1, 0, 0, 0, 0, 0]})
    assert r.status_code == 200, r.text
    assert len(r.json()["matrix"]) == 3
    r = client.post("/api/v1/robots/planar4/wrench-matrix", json={"pose": [0.1, 0, 0.2, 0, 0, 0]})
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "pose"
    d["cables"][1]["platform_point_index"] = 0
    r = client.post("/api/v1/robots", json={"definition": {**d, "name": "bad-index"}}, headers=auth)
    assert r.status_code == 422
    assert r.json()["error"]["field"] == "cables[0].platform_point_index"
