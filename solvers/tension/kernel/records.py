"""The compiled kernel's calling convention: one robot-constants record, one request record,
one output record, each a flat float64 array read and written through the named slots here
(the model: ruckig's InputParameter / OutputParameter).

A value can be followed from the request to the reply by its name:

    request  (6,), (12,) or (18,)   pose [m, rad] | wrench [N, N·m] | controller force [N, N·m]
             (missing parts are zero); the kernel balances w = wrench − controller force
             (+ gravity when asked), refuses a non-finite entry or one beyond MAX_MAGNITUDE
    robot    (robot_layout(m).size,) the per-robot constants (:func:`pack_robot`, built once
             per DistributionContext): header slots R_*, then the arrays at robot_layout(m)
    bounds   (2, m)                  t_min, t_max [N]
    probe_d  (2, 6)                  the SOTDA probe wrench δw and its unit vector d
    out      (output_layout(m).size,) header slots O_* (code, verdict, polygon kind, corner
             count, residual, margins...), then the arrays at output_layout(m) (W, t_p, N, the
             corners, λ, t, motor torques, K(λ) coefficients...)

Small integers (m, the free pair, basic cable indices, codes, corner labels) are stored as
floats, which holds them exactly. :func:`robot_layout` and :func:`output_layout` are plain
arithmetic, compiled by the kernel (:mod:`solvers.tension.kernel.compiled`) and called as
they are here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

#: [SI] larger inputs (poses, wrenches, twists) are rejected as unphysical
MAX_MAGNITUDE = 1e9

# --- request ---------------------------------------------------------------------------------
IN_POSE, IN_WRENCH, IN_CONTROLLER = 0, 6, 12
REQUEST_SIZE = 18

# --- robot constants -------------------------------------------------------------------------
#: header: cable count, m_platform g [N], g [m/s²], finite-difference step h [m, rad], the
#: free pair (j1, j2) and the 6 basic cables of the partition t = t_p + N (t_j1, t_j2)
R_M, R_WEIGHT, R_GRAVITY, R_FD_STEP, R_J1, R_J2, R_BASIC = range(7)
ROBOT_HEADER = R_BASIC + 6


class RobotLayout(NamedTuple):
    """Offsets of the robot record's arrays (row-major)."""

    exit_points: int  # A (m, 3) [m]
    anchors: int  # b_i in the platform frame (m, 3) [m]
    stiffness: int  # E S per cable (m,) [N]
    dead_lengths: int  # (m,) [m]
    torque: int  # motor torque per newton of tension (m,) [N·m/N]
    mass_com: int  # m_platform s_p (3,) [kg·m]
    pulley_axis: int  # (m, 3)
    pulley_radius: int  # (m,) [m]
    fd_rotations: int  # exp(±h [e_j]x), +h then −h (6, 3, 3)
    size: int


def robot_layout(m: int) -> RobotLayout:
    exit_points = ROBOT_HEADER
    anchors = exit_points + 3 * m
    stiffness = anchors + 3 * m
    dead_lengths = stiffness + m
    torque = dead_lengths + m
    mass_com = torque + m
    pulley_axis = mass_com + 3
    pulley_radius = pulley_axis + 3 * m
    fd_rotations = pulley_radius + m
    return RobotLayout(
        exit_points,
        anchors,
        stiffness,
        dead_lengths,
        torque,
        mass_com,
        pulley_axis,
        pulley_radius,
        fd_rotations,
        fd_rotations + 54,
    )


def pack_robot(
    exit_points: Array,
    anchors: Array,
    stiffness: Array,
    dead_lengths: Array,
    torque: Array,
    mass_com: Array,
    pulley_axis: Array,
    pulley_radius: Array,
    fd_rotations: Array,
    weight: float,
    gravity: float,
    fd_step: float,
    free: tuple[int, int],
    basic: npt.NDArray[np.int64],
) -> Array:
    """The robot record (see the module doc) from the robot's arrays."""
    m = exit_points.shape[0]
    lay = robot_layout(m)
    rec = np.zeros(lay.size)
    rec[R_M], rec[R_WEIGHT], rec[R_GRAVITY], rec[R_FD_STEP] = m, weight, gravity, fd_step
    rec[R_J1], rec[R_J2] = free
    rec[R_BASIC : R_BASIC + 6] = basic
    for offset, values in (
        (lay.exit_points, exit_points),
        (lay.anchors, anchors),
        (lay.stiffness, stiffness),
        (lay.dead_lengths, dead_lengths),
        (lay.torque, torque),
        (lay.mass_com, mass_com),
        (lay.pulley_axis, pulley_axis),
        (lay.pulley_radius, pulley_radius),
        (lay.fd_rotations, fd_rotations),
    ):
        flat = np.asarray(values, dtype=float).ravel()
        rec[offset : offset + flat.size] = flat
    return rec


# --- output ----------------------------------------------------------------------------------
#: header: kernel code (OK, EMPTY, ...), verdict code (solvers.tension.verdict, OK only, else
#: −1), polygon kind (KIND_*), corner count, SOTDA corner index, 1 if that corner is stable,
#: polygon area, |displacement| at the SO corner and at BM, displacement at λ, ‖W t + w‖∞,
#: its scale, margins to t_min / t_max, 1 if sym K(λ) at the selection is positive definite
#: (SO modes; its smallest eigenvalue is computed from the record's K by its reader,
#: ``kernel.outcome.kernel_details``)
(
    O_CODE,
    O_VERDICT,
    O_KIND,
    O_NV,
    O_CORNER,
    O_STABLE,
    O_AREA,
    O_SO_VALUE,
    O_BM_VALUE,
    O_DISPLACEMENT,
    O_RESIDUAL,
    O_SCALE,
    O_MARGIN_MIN,
    O_MARGIN_MAX,
    O_STABLE_AT,
) = range(15)
N_HEADER = 15


class OutputLayout(NamedTuple):
    """Offsets of the output record's arrays (row-major); nv = corner capacity 2 m + 4."""

    wrench: int  # the wrench w balanced (6,)
    W: int  # (6, m)
    lengths: int  # (m,)
    particular: int  # t_p (m,)
    null_basis: int  # N (m, 2)
    vertices: int  # λ at the corners (nv, 2)
    vertex_tensions: int  # t at the corners (nv, m)
    active: int  # the two bounds active at each corner (nv, 2) (Polygon.active labels)
    barycenter: int  # (2,)
    barycenter_tensions: int  # (m,)
    so_lambda: int  # the SOTDA corner (2,)
    lam: int  # λ selected (2,)
    tensions: int  # t (m,)
    torques: int  # motor torques (m,)
    stiffness: int  # K(λ) = K[0] + λ1 K[1] + λ2 K[2]: (3, 6, 6)
    corner_values: int  # displacement at each corner (nv,)
    size: int


def output_layout(m: int) -> OutputLayout:
    nv = 2 * m + 4
    wrench = N_HEADER
    W = wrench + 6
    lengths = W + 6 * m
    particular = lengths + m
    null_basis = particular + m
    vertices = null_basis + 2 * m
    vertex_tensions = vertices + 2 * nv
    active = vertex_tensions + nv * m
    barycenter = active + 2 * nv
    barycenter_tensions = barycenter + 2
    so_lambda = barycenter_tensions + m
    lam = so_lambda + 2
    tensions = lam + 2
    torques = tensions + m
    stiffness = torques + m
    corner_values = stiffness + 3 * 36
    return OutputLayout(
        wrench,
        W,
        lengths,
        particular,
        null_basis,
        vertices,
        vertex_tensions,
        active,
        barycenter,
        barycenter_tensions,
        so_lambda,
        lam,
        tensions,
        torques,
        stiffness,
        corner_values,
        corner_values + nv,
    )


__all__ = [
    "IN_CONTROLLER",
    "IN_POSE",
    "IN_WRENCH",
    "MAX_MAGNITUDE",
    "N_HEADER",
    "O_AREA",
    "O_BM_VALUE",
    "O_CODE",
    "O_CORNER",
    "O_DISPLACEMENT",
    "O_KIND",
    "O_MARGIN_MAX",
    "O_MARGIN_MIN",
    "O_NV",
    "O_RESIDUAL",
    "O_SCALE",
    "O_SO_VALUE",
    "O_STABLE_AT",
    "O_STABLE",
    "O_VERDICT",
    "REQUEST_SIZE",
    "ROBOT_HEADER",
    "R_BASIC",
    "R_FD_STEP",
    "R_GRAVITY",
    "R_J1",
    "R_J2",
    "R_M",
    "R_WEIGHT",
    "OutputLayout",
    "RobotLayout",
    "output_layout",
    "pack_robot",
    "robot_layout",
]
