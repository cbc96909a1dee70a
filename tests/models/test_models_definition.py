"""Robot-definition files: presets, round trips, and rejection with the offending field named."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import yaml

from models.definition import load_definition, parse_definition, robot_from_dict, robot_to_dict
from models.errors import DefinitionError
from models.presets import PRESET_NAMES, preset, preset_path
from models.robot import PER_CABLE_FIELDS


def _same_robot(a, b):
    for name in PER_CABLE_FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.name, a.version, a.kind, a.dof) == (b.name, b.version, b.kind, b.dof)
    assert a.platform.mass == b.platform.mass
    np.testing.assert_array_equal(a.platform.com, b.platform.com)
    np.testing.assert_array_equal(a.platform.inertia, b.platform.inertia)
    np.testing.assert_array_equal(a.platform.box, b.platform.box)
    assert a.reference_poses.keys() == b.reference_poses.keys()
    for k in a.reference_poses:
        np.testing.assert_array_equal(a.reference_poses[k], b.reference_poses[k])
    np.testing.assert_array_equal(a.frame_box, b.frame_box)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_round_trip_json_and_yaml(name, tmp_path):
    robot = preset(name)
    data = robot_to_dict(robot)
    _same_robot(robot, parse_definition(json.dumps(data), "json"))
    _same_robot(robot, parse_definition(yaml.safe_dump(data), "yaml"))
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    _same_robot(robot, load_definition(path))
    _same_robot(robot, load_definition(preset_path(name)))


def test_preset_values_from_the_thesis():
    romp, rowc = preset("romp"), preset("rowc")
    assert romp.m == rowc.m == 8
    assert romp.redundancy == 2
    assert romp.platform.mass == 366.0
    assert rowc.platform.mass == 14.0
    np.testing.assert_array_equal(romp.pulley_radius, 0.075)
    np.testing.assert_array_equal(romp.winch_radius, 0.06)
    np.testing.assert_array_equal(romp.gear_ratio, 40)
    np.testing.assert_allclose(romp.young_modulus * romp.cross_section, 102.2e9 * 7.1675e-6)
    np.testing.assert_array_equal(romp.pretension, [474, 538, 513, 483, 516, 501, 438, 522])
    np.testing.assert_allclose(romp.home_pose, [0, -0.12, 1.5175, 0, 0, 0])
    np.testing.assert_array_equal(rowc.winch_radius, 0.04)
    np.testing.assert_array_equal(rowc.gear_ratio, 5)
    np.testing.assert_allclose(rowc.young_modulus * rowc.cross_section, 100e9 * 0.81e-6)
    np.testing.assert_array_equal(rowc.t_min, 10.0)
    np.testing.assert_array_equal(rowc.t_max, 150.0)
    np.testing.assert_allclose(rowc.home_pose, [1.5, 0.35, 0.59, 0, 0, 0])


def _base():
    return copy.deepcopy(robot_to_dict(preset("rowc")))


def _del(d, *keys):
    for k in keys[:-1]:
        d = d[k]
    del d[keys[-1]]


def _set(d, value, *keys):
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value


def _mutations():
    def missing(*keys):
        def f(d):
            _del(d, *keys)

        return f

    def setter(value, *keys):
        def f(d):
            _set(d, value, *keys)

        return f

    def coincident(d):
        d["cables"][1] = copy.deepcopy(d["cables"][0])

    def point_anchors(d):  # all anchors at P: W has rank 3 at home
        for c in d["cables"]:
            c["anchor_point"] = [0.0, 0.0, 0.0]

    def seven_pretensions(d):
        d["pretension"] = [10.0] * 7

    return [
        ("missing name", missing("name"), "name"),
        ("missing cables", missing("cables"), "cables"),
        ("missing exit point", missing("cables", 3, "exit_point"), "cables[3].exit_point"),
        ("missing material", missing("cable_material"), "cable_material"),
        (
            "missing modulus",
            missing("cable_material", "young_modulus"),
            "cable_material.young_modulus",
        ),
        ("missing mass", missing("platform", "mass"), "platform.mass"),
        ("missing drives", missing("drives"), "drives"),
        ("missing winch", missing("drives", "winch_radius"), "drives.winch_radius"),
        ("missing limits", missing("tension_limits"), "tension_limits"),
        ("wrong count", seven_pretensions, "pretension"),
        ("short vector", setter([1.0, 2.0], "cables", 2, "anchor_point"), "cables[2].anchor_point"),
        ("too few cables", lambda d: d.__setitem__("cables", d["cables"][:5]), "cables"),
        (
            "NaN",
            setter([0.0, float("nan"), 1.0], "cables", 1, "exit_point"),
            "cables[1].exit_point[1]",
        ),
        (
            "inf modulus",
            setter(float("inf"), "cable_material", "young_modulus"),
            "cable_material.young_modulus",
        ),
        ("string number", setter("14", "platform", "mass"), "platform.mass"),
        ("negative mass", setter(-14.0, "platform", "mass"), "platform.mass"),
        ("zero winch", setter(0.0, "drives", "winch_radius"), "drives.winch_radius"),
        ("max below min", setter(5.0, "tension_limits", "max"), "tension_limits.max"),
        ("coincident", coincident, "cables[1].exit_point"),
        ("rank deficient", point_anchors, "reference_poses"),
        ("millimetres", setter("mm", "units", "length"), "units.length"),
        ("kilonewtons", setter("kN", "units", "force"), "units.force"),
        ("degrees", setter("deg", "units", "angle"), "units.angle"),
        ("unknown quantity", setter("s", "units", "time"), "units.time"),
        (
            "zero axis",
            setter({"radius": 0.01, "axis": [0, 0, 0]}, "cables", 0, "pulley"),
            "cables[0].pulley.axis",
        ),
        (
            "negative radius",
            setter({"radius": -0.01}, "cables", 0, "pulley"),
            "cables[0].pulley.radius",
        ),
        (
            "asymmetric inertia",
            setter([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]], "platform", "inertia"),
            "platform.inertia",
        ),
        ("wrong format", setter("urdf", "format"), "format"),
        ("bad kind", setter("planar", "kind"), "kind"),
        ("bad pose", setter([1.5, 0.35], "reference_poses", "home"), "reference_poses.home"),
    ]


MUTATIONS = _mutations()


@pytest.mark.parametrize(("label", "mutate", "field"), MUTATIONS, ids=[m[0] for m in MUTATIONS])
def test_bad_definition_names_the_field(label, mutate, field):
    data = _base()
    mutate(data)
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(json.loads(json.dumps(data, allow_nan=True)))
    assert err.value.field == field, f"{label}: {err.value}"
    assert err.value.message
    assert field in str(err.value)


def test_unparsable_text():
    with pytest.raises(DefinitionError) as err:
        parse_definition("{not json", "json")
    assert err.value.field == "<document>"
    with pytest.raises(DefinitionError):
        parse_definition("- a\n- b\n", "yaml")


def test_yaml_aliases_are_refused_before_they_expand():
    """A billion-laughs document (3 KB, ~10⁷ values once expanded) is refused at its first
    anchor; nothing is expanded."""
    from models.definition import load_document

    bomb = "\n".join(
        ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
        + [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]" for k in range(1, 8)]
    )
    with pytest.raises(DefinitionError, match="aliases") as exc:
        load_document(bomb, "yaml")
    assert exc.value.field == "<document>"
    with pytest.raises(DefinitionError, match="aliases"):
        parse_definition("base: &b {x: 1}\nother: *b\n", "yaml")


def test_yaml_values_stay_json(tmp_path):
    """Dates in unknown keys are kept as strings; binary, sets and non-string keys are refused
    with a field; documents beyond the node bound are refused."""
    from models.definition import MAX_DOCUMENT_NODES, check_document, load_document

    data = robot_to_dict(preset("rowc"))
    text = yaml.safe_dump(dict(data, commissioned="X")).replace(
        "commissioned: X", "commissioned: 2024-05-01"
    )
    doc = load_document(text, "yaml")
    assert doc["commissioned"] == "2024-05-01"
    json.dumps(doc)  # storable
    robot_from_dict(doc)
    for bad, field in (
        ("x: !!binary aGVsbG8=", "x"),
        ("x: !!set {a: null}", "x"),
        ("1: 2", "<document>"),
    ):
        with pytest.raises(DefinitionError) as exc:
            load_document(bad, "yaml")
        assert exc.value.field == field
    with pytest.raises(DefinitionError, match="values"):
        check_document({"junk": [0] * (MAX_DOCUMENT_NODES + 1)})
    big = dict(data, reference_poses={f"p{k}": data["reference_poses"]["home"] for k in range(100)})
    with pytest.raises(DefinitionError) as exc:
        robot_from_dict(big)
    assert exc.value.field == "reference_poses"
