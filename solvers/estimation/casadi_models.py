"""Symbolic CDPR models in CasADi (IGM I / II and the wrench matrix W).

The expressions mirror :mod:`models.kinematics` (same conventions, same pulley geometry) so that
the estimators get exact derivatives from CasADi's algorithmic differentiation; the tests check
them against the numpy models to machine precision.

Pose X = [p (3), φ (3)], R = Rz(φz)·Ry(φy)·Rx(φx) (Eq. 3.2–3.4). Exit points A_i may be symbolic
(self-calibration) or numeric. Model "I": point exit points, l_i = ‖a_i − p − R b_i‖ (Eq. 3.1,
with the norm, design §8). Model "II": 2-DoF swivel pulley of radius r_i about the axis w_i through
A_i: sheave centre o = A + r x_p, tangent angle φ = atan2(d_w, d_u) + arccos(r / D), straight part
l_c = √(D² − r²), wrap l_p = r (π − φ) (Eq. 2.7, 3.16).

Functions built here are cached per robot (``Robot`` hashes by identity) and per model.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from models import argcheck
from models.kinematics import GeometricModel
from models.robot import Robot

Array = npt.NDArray[np.float64]
Sym = Any  # casadi SX / MX expression

MODELS: tuple[GeometricModel, ...] = argcheck.GEOMETRIC_MODELS
#: the one geometric-model check (models.argcheck), under the name this package's callers use
check_model = argcheck.geometric_model


def rotation_xyz(phi: Sym) -> Sym:
    """R = Rz·Ry·Rx (3, 3) from XYZ Euler angles φ (3,) [rad] (symbolic)."""
    cx, cy, cz = ca.cos(phi[0]), ca.cos(phi[1]), ca.cos(phi[2])
    sx, sy, sz = ca.sin(phi[0]), ca.sin(phi[1]), ca.sin(phi[2])
    return ca.vertcat(
        ca.horzcat(cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx),
        ca.horzcat(sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx),
        ca.horzcat(-sy, cy * sx, cy * cx),
    )


def _fallback_perp(w: Array) -> Array:
    ref = np.array([1.0, 0.0, 0.0]) if abs(w[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    v = np.cross(w, ref)
    return np.asarray(v / np.linalg.norm(v), dtype=float)


def cable_terms(
    exit_point: Sym,
    anchor: Sym,
    platform_point: Sym,
    radius: float,
    axis: Array,
    model: GeometricModel,
) -> tuple[Sym, Sym, Sym]:
    """One cable: (length l_i, free length l_c,i, unit vector u_i (3,)) — symbolic.

    exit_point A_i (3,) in F_b; anchor R b_i (3,) in F_b; platform_point B_i = p + R b_i (3,).
    u_i points from B_i towards the (effective) exit point, as in :mod:`models.kinematics`.
    """
    if model == "I" or radius <= 0.0:
        vec = exit_point - platform_point
        length = ca.norm_2(vec)
        return length, length, vec / length
    w = ca.DM(axis)
    d = platform_point - exit_point
    d_w = ca.dot(d, w)
    d_perp = d - d_w * w
    h = ca.norm_2(d_perp)
    fb = ca.DM(_fallback_perp(np.asarray(axis, dtype=float)))
    x_p = ca.if_else(h > 1e-12, d_perp / ca.fmax(h, 1e-300), fb)
    d_u = h - radius
    D = ca.sqrt(d_u * d_u + d_w * d_w)
    phi = ca.atan2(d_w, d_u) + ca.acos(ca.fmin(ca.fmax(radius / D, -1.0), 1.0))
    free = ca.sqrt(ca.fmax(D * D - radius * radius, 0.0))
    wrap_angle = np.pi - phi
    wrap_angle = ca.if_else(wrap_angle < 0, wrap_angle + 2 * np.pi, wrap_angle)
    wrap = radius * wrap_angle
    centre = exit_point + radius * x_p
    tangent = centre + radius * (ca.cos(phi) * x_p + ca.sin(phi) * w)
    u = (tangent - platform_point) / free
    return free + wrap, free, u


def geometry_sym(
    robot: Robot, pose: Sym, model: GeometricModel, exit_points: Sym | None = None
) -> tuple[Sym, Sym, Sym]:
    """IGM at a symbolic pose: (lengths (m,), free lengths (m,), W (6, m)).

    exit_points: (3m,) symbolic/numeric vector [A_1; A_2; …] (row-major), default the robot's.
    """
    argcheck.geometric_model(model)
    R = rotation_xyz(pose[3:6])
    p = pose[0:3]
    lengths, frees, cols = [], [], []
    for i in range(robot.m):
        a = ca.DM(robot.exit_points[i]) if exit_points is None else exit_points[3 * i : 3 * i + 3]
        b = R @ ca.DM(robot.anchor_points[i])
        l_i, lc_i, u_i = cable_terms(
            a, b, p + b, float(robot.pulley_radius[i]), robot.pulley_axis[i], model
        )
        lengths.append(l_i)
        frees.append(lc_i)
        cols.append(ca.vertcat(u_i, ca.cross(b, u_i)))
    return ca.vertcat(*lengths), ca.vertcat(*frees), ca.horzcat(*cols)


@lru_cache(maxsize=64)
def igm_function(robot: Robot, model: GeometricModel = "I") -> ca.Function:
    """CasADi Function ``igm(pose (6,)) -> (lengths (m,), W (6, m))`` for the robot's geometry."""
    X = ca.SX.sym("X", 6)
    lengths, _, W = geometry_sym(robot, X, model)
    return ca.Function(f"igm_{model}", [X], [lengths, W], ["pose"], ["lengths", "W"])


@lru_cache(maxsize=64)
def wrench_function(robot: Robot, model: GeometricModel = "I") -> ca.Function:
    """CasADi Function ``W(pose (6,)) -> (6, m)``."""
    X = ca.SX.sym("X", 6)
    _, _, W = geometry_sym(robot, X, model)
    return ca.Function(f"W_{model}", [X], [W], ["pose"], ["W"])


@lru_cache(maxsize=64)
def lengths_function(robot: Robot, model: GeometricModel = "I") -> ca.Function:
    """CasADi Function ``lengths(pose (6,), exit_points (3m,)) -> (m,)`` (exit points symbolic)."""
    X = ca.SX.sym("X", 6)
    a = ca.SX.sym("a", 3 * robot.m)
    lengths, _, _ = geometry_sym(robot, X, model, exit_points=a)
    return ca.Function(f"lengths_{model}", [X, a], [lengths], ["pose", "exit_points"], ["lengths"])


def evaluate_igm(
    robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I"
) -> tuple[Array, Array]:
    """Numeric IGM via CasADi: (lengths (m,), W (6, m)) at one pose (6,)."""
    out = igm_function(robot, argcheck.geometric_model(model))(np.asarray(pose, dtype=float))
    return np.asarray(out[0]).ravel(), np.asarray(out[1])


__all__ = [
    "check_model",
    "MODELS",
    "cable_terms",
    "evaluate_igm",
    "geometry_sym",
    "igm_function",
    "lengths_function",
    "rotation_xyz",
    "wrench_function",
]
