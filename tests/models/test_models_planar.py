"""Planar robots (motion: planar; x, y, θ in the plane z = z0): W rows fx, fy, mz checked as the
Jacobian of the cable lengths (finite differences, W = −Jᵀ), dynamics and stiffness blocks
against independent planar formulas, the plane enforced on every pose and rate, and the
definition rules of a planar file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.definition import robot_from_dict, robot_to_dict
from models.dynamics import dynamic_wrench
from models.errors import DefinitionError, InvalidInputError
from models.fastpath import wrench_and_lengths
from models.forward_kinematics import forward_kinematics
from models.kinematics import cable_lengths, cable_rates, jacobian, wrench_matrix
from models.presets import preset, preset_path
from models.statics import controlled_wrench, gravity_wrench
from models.stiffness import stability_eigenvalue, stiffness_matrix
from tests.robots_testlib import planar5_definition, planar_definition, planar_wrench_matrix

RNG = np.random.default_rng(17)


@pytest.fixture(scope="module")
def planar4():
    return preset("planar4")


@pytest.fixture(scope="module")
def planar5():
    return robot_from_dict(planar5_definition())


def planar_pose(x: float, y: float, theta: float, z0: float = 0.0) -> np.ndarray:
    return np.array([x, y, z0, 0.0, 0.0, theta])


POSES = [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1), (-0.5, 0.4, -0.25), (0.7, 0.5, 0.3)]


@pytest.mark.parametrize("q", POSES)
@pytest.mark.parametrize("name", ["planar4", "planar5"])
def test_w_is_minus_the_length_jacobian_transpose(q, name, planar4, planar5) -> None:
    """W (3, m) = −(∂l/∂(x, y, θ))ᵀ by central differences, and equals the first-principles
    planar wrench matrix."""
    robot = planar4 if name == "planar4" else planar5
    X = planar_pose(*q)
    W = wrench_matrix(robot, X)
    assert W.shape == (3, robot.m)
    h = 1e-6
    J = np.empty((robot.m, 3))
    for k, coord in enumerate((0, 1, 5)):
        e = np.zeros(6)
        e[coord] = h
        J[:, k] = (cable_lengths(robot, X + e) - cable_lengths(robot, X - e)) / (2 * h)
    np.testing.assert_allclose(W, -J.T, atol=1e-8)
    np.testing.assert_allclose(W, planar_wrench_matrix(robot, q), atol=1e-12)
    np.testing.assert_allclose(jacobian(robot, X), -W.T, atol=0)
    Wf, lengths = wrench_and_lengths(robot, X)
    np.testing.assert_allclose(Wf, W, atol=1e-12)
    np.testing.assert_allclose(lengths, cable_lengths(robot, X), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_planar_robots_w_is_the_length_gradient(seed: int) -> None:
    """Property: for any planar robot (exit points on the edges of a 2 m × 1.5 m frame,
    platform points within 0.15 m, 4–7 cables, plane at a random height) and any in-plane pose
    near the centre, W = −(∂l/∂(x, y, θ))ᵀ and equals the first-principles planar W."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(4, 8))
    z0 = float(rng.uniform(-2.0, 2.0))
    d = planar5_definition()
    corners = np.array([[-1.0, -0.75], [1.0, -0.75], [1.0, 0.75], [-1.0, 0.75]])
    side = rng.integers(0, 4, m)  # exit points on the frame's edges, platform points inside
    along = rng.uniform(0, 1, (m, 1))
    exits = corners[side] + along * (corners[(side + 1) % 4] - corners[side])
    d["cables"] = [
        {
            "exit_point": [*map(float, a), z0],
            "anchor_point": [*map(float, rng.uniform(-0.15, 0.15, 2)), 0.0],
        }
        for a in exits
    ]
    d["reference_poses"] = {}
    try:
        robot = robot_from_dict(d)
    except DefinitionError:  # a random layout can be singular at the centre: not the property
        return
    q = np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5)])
    X = planar_pose(*q, z0=z0)
    h = 1e-6
    J = np.empty((m, 3))
    for k, coord in enumerate((0, 1, 5)):
        e = np.zeros(6)
        e[coord] = h
        J[:, k] = (cable_lengths(robot, X + e) - cable_lengths(robot, X - e)) / (2 * h)
    W = wrench_matrix(robot, X)
    np.testing.assert_allclose(W, -J.T, atol=1e-6)
    np.testing.assert_allclose(W, planar_wrench_matrix(robot, q), atol=1e-10)


def test_cable_rates_follow_the_planar_twist(planar4) -> None:
    """l̇ = −Wᵀ [ẋ, ẏ, θ̇] equals the finite difference of the lengths along the motion."""
    X = planar_pose(0.2, 0.1, 0.05)
    v = np.array([0.3, -0.1, 0.0, 0.0, 0.0, 0.4])
    h = 1e-6
    fd = (cable_lengths(planar4, X + h * v) - cable_lengths(planar4, X - h * v)) / (2 * h)
    np.testing.assert_allclose(cable_rates(planar4, X, v), fd, atol=1e-8)


@pytest.mark.parametrize(("coord", "value"), [(2, 0.01), (3, 0.02), (4, -0.02)])
def test_poses_off_the_plane_are_refused(planar4, coord, value) -> None:
    X = planar_pose(0.1, 0.1, 0.0)
    X[coord] = value
    for fn in (wrench_matrix, cable_lengths, wrench_and_lengths):
        with pytest.raises(InvalidInputError, match="off the plane") as err:
            fn(planar4, X)
        assert err.value.field == "pose"
    batch = np.stack([planar_pose(0, 0, 0), X])
    with pytest.raises(InvalidInputError, match=str(X.tolist()).replace("[", r"\[")):
        wrench_matrix(planar4, batch)


@pytest.mark.parametrize(("coord", "name"), [(2, "twist"), (3, "twist"), (4, "accel")])
def test_out_of_plane_rates_are_refused(planar4, coord, name) -> None:
    rate = np.zeros(6)
    rate[coord] = 0.1
    kw = {"twist": rate} if name == "twist" else {"accel": rate}
    with pytest.raises(InvalidInputError) as err:
        dynamic_wrench(planar4, planar4.home_pose, **kw)
    assert err.value.field == name


def test_dynamics_match_planar_newton_euler() -> None:
    """With the CoM offset by s in the plane and gravity in the plane (a vertical robot drawn in
    x–y), the cable wrench is [m a_G − m g ; I_G α + (r_G × m (a_G − g))_z] with
    a_G = a + α × r − ω² r, r = R(θ) s (planar Newton–Euler about P)."""
    d = planar_definition(gravity=[0.0, -9.81, 0.0])
    d["platform"].update(
        com=[0.03, -0.01, 0.0], inertia=[[0.01, 0, 0], [0, 0.02, 0], [0, 0, 0.025]]
    )
    robot = robot_from_dict(d)
    m, Izz, g = 2.0, 0.025, np.array([0.0, -9.81])
    theta, omega, alpha = 0.3, 1.5, -2.0
    a = np.array([0.4, -0.7])
    X = planar_pose(0.1, 0.05, theta)
    c, s_ = np.cos(theta), np.sin(theta)
    r = np.array([[c, -s_], [s_, c]]) @ np.array([0.03, -0.01])
    a_G = a + alpha * np.array([-r[1], r[0]]) - omega**2 * r
    f = m * (a_G - g)
    moment = Izz * alpha + (r[0] * f[1] - r[1] * f[0])
    b = dynamic_wrench(robot, X, [0, 0, 0, 0, 0, omega], [a[0], a[1], 0, 0, 0, alpha])
    np.testing.assert_allclose(b, [f[0], f[1], moment], atol=1e-12)
    # at rest: −w_g in the rows fx, fy, mz
    w = controlled_wrench(robot, gravity_wrench(robot, X))
    np.testing.assert_allclose(w, [0.0, m * g[1], r[0] * m * g[1]], atol=1e-12)


def test_horizontal_planar_robot_has_no_in_plane_gravity(planar4) -> None:
    w = gravity_wrench(planar4, planar4.home_pose)
    assert w[2] == pytest.approx(-2.0 * 9.81)  # carried by the table
    np.testing.assert_array_equal(controlled_wrench(planar4, w), np.zeros(3))


def test_planar_stiffness_block_is_the_derivative_of_the_cable_wrench() -> None:
    """K's (x, y, θ) block = −d(W t)/d(x, y, θ) at constant t plus W K_l Wᵀ, by central
    differences; with in-plane gravity and a CoM offset K_g enters too."""
    d = planar_definition(gravity=[0.0, -9.81, 0.0])
    d["platform"]["com"] = [0.02, 0.01, 0.0]
    robot = robot_from_dict(d)
    X = planar_pose(0.2, -0.1, 0.15)
    t = np.array([40.0, 55.0, 70.0, 35.0])
    S = stiffness_matrix(robot, X, t)
    assert S.block.shape == (3, 3)
    np.testing.assert_array_equal(S.rows, [0, 1, 5])
    h = 1e-6
    Ka = np.empty((3, 3))
    Kg = np.empty((3, 3))
    for k, coord in enumerate((0, 1, 5)):
        e = np.zeros(6)
        e[coord] = h
        Ka[:, k] = -(wrench_matrix(robot, X + e) @ t - wrench_matrix(robot, X - e) @ t) / (2 * h)
        wg = [controlled_wrench(robot, gravity_wrench(robot, X + s * e)) for s in (1, -1)]
        Kg[:, k] = -(wg[0] - wg[1]) / (2 * h)
    W = wrench_matrix(robot, X)
    Kp = (W * S.cable_stiffness) @ W.T
    np.testing.assert_allclose(S.block, Kp + Ka + Kg, rtol=1e-6, atol=1e-4)
    assert stability_eigenvalue(S.K, robot.wrench_rows) == pytest.approx(
        float(np.linalg.eigvalsh(0.5 * (S.block + S.block.T))[0])
    )
    dx = S.displacement([0.5, -0.2, 3.0, 0.1, 0.1, 0.01])  # fz, mx, my: the table's
    assert dx[2] == dx[3] == dx[4] == 0.0
    np.testing.assert_allclose(S.block @ dx[[0, 1, 5]], [0.5, -0.2, 0.01], atol=1e-12)


def test_forward_kinematics_solves_x_y_theta(planar5) -> None:
    X = planar_pose(0.35, -0.25, 0.2)
    res = forward_kinematics(planar5, cable_lengths(planar5, X))
    assert res.ok
    np.testing.assert_allclose(res.pose, X, atol=1e-9)


def test_preset_round_trips_and_keeps_its_pairing(planar4) -> None:
    again = robot_from_dict(robot_to_dict(planar4))
    assert again.motion == "planar"
    assert again.dof == 3
    assert again.warnings == ()
    np.testing.assert_array_equal(again.anchor_points, planar4.anchor_points)
    np.testing.assert_array_equal(again.gravity, [0.0, 0.0, -9.81])
    assert planar4.plane_height == 0.0
    np.testing.assert_array_equal(planar4.wrench_rows, [0, 1, 5])


def test_a_raised_plane_is_the_exit_points_height() -> None:
    d = planar_definition()
    for c in d["cables"]:
        c["exit_point"][2] = 1.2
    d["reference_poses"] = {}
    robot = robot_from_dict(d)
    assert robot.plane_height == pytest.approx(1.2)
    assert robot.home_pose[2] == pytest.approx(1.2)
    assert wrench_matrix(robot, robot.home_pose).shape == (3, 4)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"motion": "planar", "dof": 6}, "dof"),
        (
            {"platform": {"mass": 2.0, "inertia": [[1, 0, 0], [0, 1, 0], [0, 0, 0]]}},
            "platform.inertia",
        ),
        ({"motion": "flying"}, "motion"),
        ({"dof": True}, "dof"),
    ],
)
def test_motion_and_dof_must_agree(change, field) -> None:
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(planar_definition(**change))
    assert err.value.field == field


def test_dof_3_alone_still_means_point_mass() -> None:
    d = json.loads(preset_path("camera4").read_text(encoding="utf-8"))
    del d["motion"]
    robot = robot_from_dict(d)
    assert robot.motion == "point_mass"
    np.testing.assert_array_equal(robot.wrench_rows, [0, 1, 2])


def test_only_a_planar_robot_sets_gravity() -> None:
    d = json.loads(preset_path("camera4").read_text(encoding="utf-8"))
    d["gravity"] = [0.0, -9.81, 0.0]
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(d)
    assert err.value.field == "gravity"
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(planar_definition(gravity=[0.0, 1e3, 0.0]))
    assert err.value.field == "gravity"


def _break(d: dict, where: str) -> dict:
    if where == "exit":
        d["cables"][2]["exit_point"][2] = 0.1
    elif where == "platform":
        d["platform_points"][1][2] = 0.01
    elif where == "pulley":
        d["cables"][3]["pulley"] = {"radius": 0.02, "axis": [0.0, 0.0, 1.0]}
    else:
        d["reference_poses"]["offset"][3] = 0.05
    return d


@pytest.mark.parametrize(
    ("where", "field"),
    [
        ("exit", "cables[2].exit_point"),
        ("platform", "platform_points"),
        ("pulley", "cables[3].pulley.axis"),
        ("pose", "reference_poses.offset"),
    ],
)
def test_planar_geometry_must_be_planar(where, field) -> None:
    with pytest.raises(DefinitionError) as err:
        robot_from_dict(_break(planar_definition(), where))
    assert err.value.field == field


def test_in_plane_pulleys_are_accepted_and_keep_w_planar() -> None:
    """A sheave whose swivel axis lies in the plane turns in the plane: model II stays planar,
    W_II = −(∂l/∂(x, y, θ))ᵀ with l including the wrap."""
    d = planar_definition()
    for c, ax in zip(d["cables"], ([-1, 0, 0], [1, 0, 0], [1, 0, 0], [-1, 0, 0]), strict=True):
        c["pulley"] = {"radius": 0.03, "axis": ax}
    robot = robot_from_dict(d)
    X = planar_pose(0.2, 0.1, 0.05)
    W = wrench_matrix(robot, X, "II")
    h = 1e-6
    for k, coord in enumerate((0, 1, 5)):
        e = np.zeros(6)
        e[coord] = h
        fd = (cable_lengths(robot, X + e, "II") - cable_lengths(robot, X - e, "II")) / (2 * h)
        np.testing.assert_allclose(W[k], -fd, atol=1e-7)
    assert not np.allclose(W, wrench_matrix(robot, X, "I"))
    np.testing.assert_allclose(wrench_and_lengths(robot, X, "II")[0], W, atol=1e-12)


def test_point_mass_w_is_the_length_gradient() -> None:
    """camera4: W (3, 4) = −(∂l/∂p)ᵀ by central differences; moments are refused."""
    cam = preset("camera4")
    X = np.array([12.0, -7.0, 15.0, 0, 0, 0])
    W = wrench_matrix(cam, X)
    h = 1e-6
    J = np.stack(
        [
            (cable_lengths(cam, X + h * e) - cable_lengths(cam, X - h * e)) / (2 * h)
            for e in np.eye(6)[:3]
        ],
        axis=1,
    )
    np.testing.assert_allclose(W, -J.T, atol=1e-8)
    with pytest.raises(InvalidInputError, match="moment"):
        controlled_wrench(cam, [0, 0, -10, 1.0, 0, 0])
