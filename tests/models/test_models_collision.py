"""Collision geometry in the robot definition: diameters, platform shape, obstacles, mesh files
(ASCII / binary STL, OBJ), bounds and field-named errors, round trip."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from models.collision import END_EXCLUSION, MAX_MESH_BYTES, box_vertices, read_mesh_vertices
from models.definition import (
    load_definition,
    load_definition_document,
    robot_from_dict,
    robot_to_dict,
)
from models.errors import DefinitionError
from models.presets import preset

CUBE = box_vertices(np.zeros(3), np.full(3, 0.5))
FACES = [
    (0, 1, 3),
    (0, 3, 2),
    (4, 6, 7),
    (4, 7, 5),
    (0, 4, 5),
    (0, 5, 1),
    (2, 3, 7),
    (2, 7, 6),
    (0, 2, 6),
    (0, 6, 4),
    (1, 5, 7),
    (1, 7, 3),
]


def ascii_stl(v: np.ndarray) -> str:
    out = ["solid cube"]
    for f in FACES:
        out += ["facet normal 0 0 0", " outer loop"]
        out += [f"  vertex {v[k, 0]:.17g} {v[k, 1]:.17g} {v[k, 2]:.17g}" for k in f]
        out += [" endloop", "endfacet"]
    return "\n".join([*out, "endsolid cube"]) + "\n"


def binary_stl(v: np.ndarray) -> bytes:
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *v[list(f)].ravel(), 0) for f in FACES)
    return b"solid but binary".ljust(80, b" ") + struct.pack("<I", len(FACES)) + body


def obj(v: np.ndarray) -> str:
    return "".join(f"v {x} {y} {z}\n" for x, y, z in v) + "f 1 2 3\n"


def rowc_dict(**changes: Any) -> dict[str, Any]:
    d = json.loads(json.dumps(robot_to_dict(preset("rowc"))))
    d.update(changes)
    return d


@pytest.mark.parametrize("kind", ["ascii", "binary", "obj"])
def test_mesh_files_are_read_and_inlined(tmp_path: Path, kind: str) -> None:
    """A cube in each file format gives the same 8 hull vertices, moved by the pose and scaled;
    the loaded definition holds the vertices (the file name kept as ``source``)."""
    name = {"ascii": "cube.stl", "binary": "cube.stl", "obj": "cube.obj"}[kind]
    if kind == "binary":
        (tmp_path / name).write_bytes(binary_stl(CUBE))
    else:
        (tmp_path / name).write_text(ascii_stl(CUBE) if kind == "ascii" else obj(CUBE))
    d = rowc_dict(
        obstacles=[
            {
                "name": "crate",
                "shape": "mesh",
                "file": name,
                "scale": 2.0,
                "pose": [1.0, 0.3, 0.2, 0, 0, 0],
            }
        ]
    )
    (tmp_path / "robot.json").write_text(json.dumps(d))
    robot = load_definition(tmp_path / "robot.json")
    verts = robot.obstacles[0].shape.vertices
    expect = box_vertices(np.array([1.0, 0.3, 0.2]), np.ones(3))
    np.testing.assert_allclose(np.sort(verts, axis=0), np.sort(expect, axis=0), atol=1e-6)
    doc = load_definition_document(tmp_path / "robot.json")
    assert "file" not in doc["obstacles"][0]
    assert doc["obstacles"][0]["source"] == name
    again = robot_from_dict(robot_to_dict(robot))
    np.testing.assert_allclose(again.obstacles[0].shape.vertices, verts)


def test_mesh_file_errors_name_the_field(tmp_path: Path) -> None:
    def load(ob: dict[str, Any]) -> DefinitionError:
        (tmp_path / "robot.json").write_text(json.dumps(rowc_dict(obstacles=[ob])))
        with pytest.raises(DefinitionError) as err:
            load_definition(tmp_path / "robot.json")
        return err.value

    assert load({"shape": "mesh", "file": "missing.stl"}).field == "obstacles[0].file"
    assert load({"shape": "mesh", "file": "../outside.stl"}).field == "obstacles[0].file"
    (tmp_path / "bad.stl").write_text("solid x\n vertex 1 2\nendsolid\n")
    err = load({"shape": "mesh", "file": "bad.stl"})
    assert err.field == "obstacles[0].file"
    assert "line 2" in err.message
    (tmp_path / "x.ply").write_text("ply\n")
    assert load({"shape": "mesh", "file": "x.ply"}).field == "obstacles[0].file"
    with pytest.raises(DefinitionError) as big:
        read_mesh_vertices(b"\0" * (MAX_MESH_BYTES + 1), "big.stl", "obstacles[0].file")
    assert big.value.field == "obstacles[0].file"
    # a file reference sent as data (no folder to read it from) is refused, naming the field
    with pytest.raises(DefinitionError) as sent:
        robot_from_dict(rowc_dict(obstacles=[{"shape": "mesh", "file": "cube.stl"}]))
    assert sent.value.field == "obstacles[0].file"


@pytest.mark.parametrize(
    ("ob", "field"),
    [
        ({"shape": "cone"}, "obstacles[0].shape"),
        ({"shape": "box", "centre": [0, 0, 0]}, "obstacles[0].half_extents"),
        (
            {"shape": "box", "centre": [0, 0, 0], "half_extents": [1, 0, 1]},
            "obstacles[0].half_extents",
        ),
        ({"shape": "sphere", "centre": [0, 0, 0], "radius": -1}, "obstacles[0].radius"),
        (
            {"shape": "cylinder", "centre": [0, 0, 0], "radius": 1, "length": 1, "axis": [0, 0, 0]},
            "obstacles[0].axis",
        ),
        ({"shape": "sphere", "centre": [0, 0, "x"], "radius": 1}, "obstacles[0].centre[2]"),
        (
            {"shape": "sphere", "centre": [0, 0, 0], "radius": 1, "colour": "red"},
            "obstacles[0].colour",
        ),
        ({"shape": "mesh", "vertices": [[0, 0]]}, "obstacles[0].vertices[0]"),
    ],
)
def test_obstacle_errors_name_the_field(ob: dict[str, Any], field: str) -> None:
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(rowc_dict(obstacles=[ob]))
    assert err.value.field == field


def test_diameter_platform_shape_and_defaults() -> None:
    """Diameter default 2 √(S/π); given per cable or for all; platform shape default the hull
    of the anchors (ROWC: its 8 corners), a box, convex parts or none; the end exclusion
    default 0.01 m."""
    robot = preset("rowc")
    np.testing.assert_allclose(robot.cable_diameters, 2 * np.sqrt(8.1e-7 / np.pi))
    assert robot.platform_shape == "hull"
    assert robot.collision_parts[0].vertices.shape == (8, 3)
    assert robot.end_exclusion == END_EXCLUSION
    d = rowc_dict()
    d["cable_material"]["diameter"] = 0.004
    d["platform"]["collision"] = {"shape": "box", "half_extents": [0.3, 0.3, 0.3]}
    d["interference"] = {"end_exclusion": 0.02}
    r = robot_from_dict(d)
    np.testing.assert_allclose(r.cable_diameters, 0.004)
    assert r.platform_shape == "box"
    assert np.abs(r.collision_parts[0].vertices).max() == 0.3
    assert r.end_exclusion == 0.02
    again = robot_from_dict(robot_to_dict(r))
    np.testing.assert_allclose(again.collision_parts[0].vertices, r.collision_parts[0].vertices)
    assert again.end_exclusion == 0.02
    np.testing.assert_allclose(again.cable_diameters, 0.004)
    d["platform"]["collision"] = {
        "shape": "parts",
        "parts": [[[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]]],
    }
    assert robot_from_dict(d).collision_parts[0].vertices.shape == (4, 3)
    d["platform"]["collision"] = {"shape": "none"}
    assert robot_from_dict(d).collision_parts == ()
    d["cable_material"]["diameter"] = [0.004] * 7
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(d)
    assert err.value.field == "cable_material.diameter"
    # removing a cable keeps the platform's shape and slices the diameters
    r8 = robot_from_dict(rowc_dict())
    assert r8.without_cable(2).collision_parts[0].vertices.shape == (8, 3)
