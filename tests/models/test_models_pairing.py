"""Robot files listing exit points and platform points separately: the explicit
pairing ``cables[i].platform_point_index``, its validation, and the home-pose warnings that
catch a wrong pairing (crossing cables, a home pose nothing can hold)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from models.definition import robot_from_dict, robot_to_dict
from models.definition_checks import crossing_cables, segment_distance, weak_direction
from models.errors import DefinitionError
from models.presets import preset, preset_path


def definition(name: str) -> dict:
    return json.loads(preset_path(name).read_text(encoding="utf-8"))


def listed_separately(d: dict, order: list[int]) -> dict:
    """The per-cable anchor points of ``d`` moved to a top-level ``platform_points`` list in
    the given order, each cable naming its point by index."""
    out = copy.deepcopy(d)
    anchors = [c.pop("anchor_point") for c in out["cables"]]
    out["platform_points"] = [anchors[k] for k in order]
    for i, c in enumerate(out["cables"]):
        c["platform_point_index"] = order.index(i)
    return out


@pytest.mark.parametrize("name", ["romp", "rowc"])
def test_separately_listed_points_give_the_same_robot(name) -> None:
    d = definition(name)
    order = list(np.random.default_rng(5).permutation(len(d["cables"])))
    robot = robot_from_dict(listed_separately(d, [int(k) for k in order]))
    ref = preset(name)
    np.testing.assert_array_equal(robot.anchor_points, ref.anchor_points)
    assert robot.warnings == ref.warnings == ()
    again = robot_from_dict(robot_to_dict(robot))  # serialised per cable, same pairing
    np.testing.assert_array_equal(again.anchor_points, ref.anchor_points)


def test_without_indices_point_i_goes_to_cable_i() -> None:
    d = definition("planar4")
    for c in d["cables"]:
        c.pop("platform_point_index")
    robot = robot_from_dict(d)
    np.testing.assert_array_equal(robot.anchor_points, d["platform_points"])


def test_the_natural_pairing_of_planar4_is_reported_as_crossing_cables() -> None:
    """planar4 lists its platform points in another order than its exit points: read without
    the indices, the cables cross at home — the warning names them."""
    d = definition("planar4")
    for c in d["cables"]:
        c.pop("platform_point_index")
    robot = robot_from_dict(d)
    crossing = [w for w in robot.warnings if "cross" in w]
    assert len(crossing) == 4
    assert any("cables[0] and cables[3]" in w for w in crossing)
    assert all("platform_point_index" in w for w in crossing)
    assert preset("planar4").warnings == ()


def _set(d: dict, i: int, value: object) -> dict:
    d["cables"][i]["platform_point_index"] = value
    return d


@pytest.mark.parametrize(
    ("edit", "field", "match"),
    [
        (lambda d: _set(d, 1, 2), "cables[1].platform_point_index", "already used by cable 1"),
        (lambda d: _set(d, 3, 4), "cables[3].platform_point_index", "0..3"),
        (lambda d: _set(d, 0, -1), "cables[0].platform_point_index", "0..3"),
        (lambda d: _set(d, 2, True), "cables[2].platform_point_index", "index"),
        (lambda d: _set(d, 2, 1.0), "cables[2].platform_point_index", "index"),
        (
            lambda d: (d["cables"][1].pop("platform_point_index"), d)[1],
            "cables[1].platform_point_index",
            "required",
        ),
        (lambda d: (d["platform_points"].pop(), d)[1], "platform_points", "4 points"),
        (
            lambda d: (d["cables"][0].update(anchor_point=[0, 0, 0]), d)[1],
            "cables[0].anchor_point",
            "not both",
        ),
        (lambda d: (d.pop("platform_points"), d)[1], "cables[0].platform_point_index", "missing"),
    ],
)
def test_pairing_errors_name_the_field(edit, field, match) -> None:
    d = definition("planar4")
    d["cables"][0]["platform_point_index"] = 2  # the preset's pairing, explicit
    with pytest.raises(DefinitionError, match=match) as err:
        robot_from_dict(edit(d))
    assert err.value.field == field


def test_rowc_crosses_by_design_and_says_so() -> None:
    """ROWC's four cable pairs intersect at home (Tab. 1.4/1.5): declared in crossing_cables,
    not warned; without the declaration each pair is reported."""
    assert preset("rowc").warnings == ()
    d = definition("rowc")
    del d["crossing_cables"]
    warnings = robot_from_dict(d).warnings
    assert len(warnings) == 4
    assert "cables[1] and cables[2] cross" in warnings[1]


@pytest.mark.parametrize(
    ("value", "field"),
    [
        ("0-3", "crossing_cables"),
        ([[0, 0]], "crossing_cables[0]"),
        ([[0, 1], [2, 9]], "crossing_cables[1]"),
        ([[0, 1, 2]], "crossing_cables[0]"),
    ],
)
def test_crossing_declarations_are_validated(value, field) -> None:
    d = definition("rowc")
    d["crossing_cables"] = value
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(d)
    assert err.value.field == field


def test_declared_crossings_follow_a_removed_cable() -> None:
    rowc = preset("rowc")
    assert rowc.without_cable(1).crossing_cables == ((0, 2), (3, 6), (4, 5))


def test_a_home_pose_nothing_can_hold_is_reported() -> None:
    d = definition("camera4")
    d["tension_limits"]["max"] = 60.0  # 4 × 60 N × sin 15° < 20 kg × g
    warnings = robot_from_dict(d).warnings
    assert len(warnings) == 1
    assert "no tensions within tension_limits hold" in warnings[0]


def test_a_nearly_singular_home_pose_is_reported() -> None:
    d = definition("planar4")
    for p in d["platform_points"]:  # a 1 µm platform: nearly no moment arm
        p[0] *= 1e-5
        p[1] *= 1e-5
    warnings = robot_from_dict(d).warnings
    assert any("nearly singular" in w and "hardly produce the wrench 1 mz" in w for w in warnings)


def test_weak_direction_is_written_out() -> None:
    assert weak_direction(np.array([-0.6, 0.0, 0.8]), [0, 1, 5]) == "-0.6 fx + 0.8 mz"
    assert weak_direction(np.array([0.0, -0.8, 0.6]), [0, 1, 2]) == "0.8 fy - 0.6 fz"


def test_segment_distance_against_dense_sampling() -> None:
    """Closest approach of two segments = the minimum over a dense sampling of both."""
    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 801)
    for _ in range(20):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        dist, a, b = segment_distance(p0, p1, q0, q1)
        P = p0 + s[:, None] * (p1 - p0)
        Q = q0 + s[:, None] * (q1 - q0)
        brute = np.linalg.norm(P[:, None] - Q[None], axis=2).min()
        assert brute - 5e-3 <= dist <= brute + 1e-12  # sampling only overestimates
        gap = (p0 + a * (p1 - p0)) - (q0 + b * (q1 - q0))
        assert np.linalg.norm(gap) == pytest.approx(dist)


def test_cables_meeting_at_their_ends_do_not_cross() -> None:
    """A point mass: every cable ends at the same point — that is not a crossing."""
    A = np.array([[0, 0, 3.0], [4, 0, 3], [4, 3, 3], [0, 3, 3]])
    B = np.tile([2.0, 1.5, 1.0], (4, 1))
    assert crossing_cables(A, B, 4.0) == []
    assert crossing_cables(A, B[[0, 1, 2, 3]] + [[0, 0, 0]] * 4, 4.0) == []
    X = np.array([[0, 0, 0.0], [2, 2, 0]])
    Y = np.array([[2, 0, 0.0], [0, 2, 0]])
    assert [
        (i, j) for i, j, _ in crossing_cables(np.stack([X[0], Y[0]]), np.stack([X[1], Y[1]]), 2.0)
    ] == [(0, 1)]


def test_a_rank_deficient_home_pose_says_which_wrench_is_missing() -> None:
    """planar4 with every cable on the platform centre cannot produce a moment: an error that
    names mz."""
    d = definition("planar4")
    d["platform_points"] = [[0.0, 0.0, 0.0]] * 4
    with pytest.raises(DefinitionError, match="no cable produces the wrench 1 mz") as err:
        robot_from_dict(d)
    assert err.value.field == "reference_poses"
