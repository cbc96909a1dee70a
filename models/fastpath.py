"""Fast evaluation of cable lengths and the wrench matrix (same results as ``models.kinematics``).

``models.kinematics`` is the reference: readable, vectorised over (..., m, 3) arrays. Its cost
is ~30 numpy calls per evaluation, which dominates for one pose (≈ 50–100 µs) and leaves
(N, m, 3) temporaries and einsum/cross overheads for batches. This module trades readability
for speed, built once per robot (:class:`WrenchKernel`) and checked against the reference in
tests to ~1e-15.

Single pose, model I — one matrix-vector product. With n_i = A_i − p − R b_i:

    W_i = [n_i ; (R b_i) × (A_i − p)] / l_i,   l_i = |n_i|,

every numerator is linear in z = [vec R (9), p (3), vec(R ⊗ p) (27), |p|², 1] (41), so the
W numerators (6m) = G z with a constant G (6m × 41) built once; l_i is the norm of the
difference n_i it computed (never the expanded |A|² + |p|² − 2 A·p …, which loses every digit
far from the origin and returns l = 0 near an exit point). Per call: R and z in plain Python
floats, one BLAS gemv, one sum of squares, one sqrt, one divide.

Single pose, model II — plain Python floats per cable (the pulley geometry is not linear).

Batches (N, 6), both models — structure-of-arrays arithmetic on (m, N) component arrays (long
inner loops over N) with the angle-sum formulas for the tangent point (one atan2 per cable for
the wrap angle only). Poses where an anchor lies on a swivel axis (the model II singularity)
fall back to the reference implementation.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from models import argcheck
from models.kinematics import (
    GeometricModel,
    as_poses,
    as_robot_poses,
    cable_geometry,
    wrench_from_geometry,
)
from models.robot import Robot
from models.rotation import matrix_to_euler_xyz, rotation_tuple

Array = npt.NDArray[np.float64]

_LEVI_CIVITA = np.zeros((3, 3, 3))
for _a, _b, _c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _LEVI_CIVITA[_a, _b, _c] = 1.0
    _LEVI_CIVITA[_a, _c, _b] = -1.0


def _linear_map(A: Array, b: Array) -> Array:
    """G (6m, 41) with W numerators (6, m) row-major = G z (module docstring)."""
    m = A.shape[0]
    eps = _LEVI_CIVITA
    G = np.zeros((6, m, 41))
    iR, ip, iRp, ione = slice(0, 9), slice(9, 12), slice(12, 39), 40  # 39: |p|², unused
    for i in range(m):
        Ai, bi = A[i], b[i]
        # n_c = A_c − p_c − Σ_k R_ck b_k
        for c in range(3):
            G[c, i, ione] = Ai[c]
            G[c, i, ip][c] = -1.0
            G[c, i, iR][3 * c : 3 * c + 3] = -bi
        # ((R b) × A)_c = Σ_jkl ε_cjl R_jk b_k A_l ;  ((R b) × p)_c = Σ_jkl ε_cjl b_k R_jk p_l
        rbA = np.einsum("cjl,k,l->cjk", eps, bi, Ai).reshape(3, 9)
        rbp = np.einsum("cjl,k->cjkl", eps, bi).reshape(3, 27)
        G[3:6, i, iR] = rbA
        G[3:6, i, iRp] = -rbp
    return np.ascontiguousarray(G.reshape(6 * m, 41))


class WrenchKernel:
    """Cable lengths and W for one robot and geometric model, built once, evaluated per cycle.

    ``single(pose)`` -> (W (6, m), lengths (m,)) for pose (6,) (list or array) [m, rad];
    ``batch(poses)`` -> (W (N, 6, m), lengths (N, m)) for poses (N, 6).
    Always 6 rows (:func:`wrench_and_lengths` returns the rows ``robot.wrench_rows``, like
    ``models.kinematics.wrench_matrix``).
    Lengths are exit point → anchor incl. pulley wrap for model II [m]. Inputs are validated
    only in ``batch``; ``single`` trusts a finite (6,) pose (use the reference for untrusted
    input).
    """

    def __init__(self, robot: Robot, model: GeometricModel = "I") -> None:
        argcheck.geometric_model(model)
        self.robot = robot
        self.model: GeometricModel = "II" if model == "II" and robot.has_pulleys else "I"
        self.m = robot.m
        A = np.asarray(robot.exit_points, dtype=float)
        b = np.asarray(robot.anchor_points, dtype=float)
        self._G = _linear_map(A, b)
        self._cables = [
            (
                tuple(map(float, A[i])),
                tuple(map(float, b[i])),
                tuple(map(float, robot.pulley_axis[i])),
                float(robot.pulley_radius[i]),
            )
            for i in range(self.m)
        ]
        # Batch constants, shaped (m, 1) for broadcasting against (1, N).
        self._A = [A[:, k][:, None] for k in range(3)]
        self._b = [b[:, k][:, None] for k in range(3)]
        self._w = [np.asarray(robot.pulley_axis)[:, k][:, None] for k in range(3)]
        self._r = np.asarray(robot.pulley_radius, dtype=float)[:, None]
        self._all_pulleys = bool(np.all(robot.pulley_radius > 0))
        axes = np.asarray(robot.pulley_axis, dtype=float)
        vertical = bool(np.all(axes[:, :2] == 0.0) and np.all(np.abs(axes[:, 2]) == 1.0))
        self._axis_sign = axes[:, 2:3].copy() if vertical else None  # (m, 1) or None

    # -- one pose ------------------------------------------------------------------------------
    def single(self, pose: Array | Sequence[float]) -> tuple[Array, Array]:
        """(W (6, m), lengths (m,)) at one pose (6,)."""
        values: Sequence[float] = pose.tolist() if isinstance(pose, np.ndarray) else pose
        x, y, z, ax, ay, az = values
        if self.model == "II":
            return self._single_pulleys(x, y, z, rotation_tuple(ax, ay, az))
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = rotation_tuple(ax, ay, az)
        zvec = np.array(
            (
                r0,
                r1,
                r2,
                r3,
                r4,
                r5,
                r6,
                r7,
                r8,
                x,
                y,
                z,
                r0 * x,
                r0 * y,
                r0 * z,
                r1 * x,
                r1 * y,
                r1 * z,
                r2 * x,
                r2 * y,
                r2 * z,
                r3 * x,
                r3 * y,
                r3 * z,
                r4 * x,
                r4 * y,
                r4 * z,
                r5 * x,
                r5 * y,
                r5 * z,
                r6 * x,
                r6 * y,
                r6 * z,
                r7 * x,
                r7 * y,
                r7 * z,
                r8 * x,
                r8 * y,
                r8 * z,
                x * x + y * y + z * z,
                1.0,
            )
        )
        W = (self._G @ zvec).reshape(6, self.m)
        n = W[:3]
        lengths = np.sqrt((n * n).sum(axis=0))
        if lengths.min() > 0.0:
            W /= lengths
        else:  # a cable of zero length: its column is undefined (inf / NaN), no warning
            with np.errstate(divide="ignore", invalid="ignore"):
                W /= lengths
        return W, lengths

    def _single_pulleys(
        self, x: float, y: float, z: float, R: tuple[float, ...]
    ) -> tuple[Array, Array]:
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = R
        m = self.m
        out = [0.0] * (7 * m)
        sqrt, atan2, two_pi = math.sqrt, math.atan2, 2.0 * math.pi
        for i, ((Ax, Ay, Az), (bx, by, bz), (wx, wy, wz), r) in enumerate(self._cables):
            px = r0 * bx + r1 * by + r2 * bz
            py = r3 * bx + r4 * by + r5 * bz
            pz = r6 * bx + r7 * by + r8 * bz
            dx, dy, dz = x + px - Ax, y + py - Ay, z + pz - Az  # B − A
            dw = dx * wx + dy * wy + dz * wz
            qx, qy, qz = dx - dw * wx, dy - dw * wy, dz - dw * wz
            h = sqrt(qx * qx + qy * qy + qz * qz)
            if r <= 0.0 or h <= 1e-12:
                if r > 0.0:  # anchor on the swivel axis: defer to the reference
                    return self._reference_single(x, y, z, R)
                length = sqrt(dx * dx + dy * dy + dz * dz)
                if length > 0.0:
                    ux, uy, uz = -dx / length, -dy / length, -dz / length
                else:  # zero length: the column is undefined
                    ux = uy = uz = math.nan
            else:
                du = h - r
                D2 = du * du + dw * dw
                free = sqrt(max(D2 - r * r, 0.0))
                if free <= 0.0:  # anchor on the sheave: the column is undefined
                    out[i] = out[m + i] = out[2 * m + i] = math.nan
                    out[3 * m + i] = out[4 * m + i] = out[5 * m + i] = math.nan
                    out[6 * m + i] = r * math.pi
                    continue
                cphi = (du * r - dw * free) / D2
                sphi = (dw * r + du * free) / D2
                wrap = r * ((math.pi - atan2(sphi, cphi)) % two_pi)
                c1 = (r * cphi - du) / (h * free)
                c2 = (r * sphi - dw) / free - c1 * dw
                ux, uy, uz = c1 * dx + c2 * wx, c1 * dy + c2 * wy, c1 * dz + c2 * wz
                length = free + wrap
            out[i] = ux
            out[m + i] = uy
            out[2 * m + i] = uz
            out[3 * m + i] = py * uz - pz * uy
            out[4 * m + i] = pz * ux - px * uz
            out[5 * m + i] = px * uy - py * ux
            out[6 * m + i] = length
        arr = np.array(out).reshape(7, m)
        return arr[:6], arr[6]

    def _reference_single(
        self, x: float, y: float, z: float, R: tuple[float, ...]
    ) -> tuple[Array, Array]:
        phi = matrix_to_euler_xyz(np.array(R).reshape(3, 3))
        geom = cable_geometry(self.robot, np.r_[x, y, z, phi], self.model)
        return wrench_from_geometry(geom), geom.lengths

    # -- batches -------------------------------------------------------------------------------
    def batch(self, poses: npt.ArrayLike, chunk: int = 4096) -> tuple[Array, Array]:
        """(W (N, 6, m), lengths (N, m)) for poses (N, 6) [m, rad].

        Computed in a (component, m, N) layout (long inner loops) and in chunks of ``chunk``
        poses so the temporaries stay in cache (and below malloc's mmap threshold); the results
        are transposed views of that storage, so not C-contiguous (``np.ascontiguousarray``).
        """
        X = as_poses(poses, "poses")
        if X.ndim == 1:
            W1, l1 = self.single(X)
            return W1.copy(), l1.copy()
        N, m = X.shape[0], self.m
        Xt = np.ascontiguousarray(X.T)  # (6, N)
        out = np.empty((7, m, N))
        with np.errstate(divide="ignore", invalid="ignore"):  # zero length: undefined column
            for start in range(0, N, chunk):
                stop = min(start + chunk, N)
                if not self._block(Xt[:, start:stop], out[:, :, start:stop]):
                    geom = cable_geometry(self.robot, X, self.model)
                    return wrench_from_geometry(geom), geom.lengths
        return out[:6].transpose(2, 0, 1), out[6].T

    def _block(self, Xt: Array, out: Array) -> bool:
        """Fill out (7, m, n) = [W rows; lengths] for poses Xt (6, n); False at a singularity."""
        c = np.cos(Xt[3:])
        s = np.sin(Xt[3:])
        cx, cy, cz = c[0:1], c[1:2], c[2:3]  # (1, N)
        sx, sy, sz = s[0:1], s[1:2], s[2:3]
        szcx, szsx, czcx, czsx = sz * cx, sz * sx, cz * cx, cz * sx
        R = (
            (cz * cy, czsx * sy - szcx, czcx * sy + szsx),
            (sz * cy, szsx * sy + czcx, szcx * sy - czsx),
            (-sy, cy * sx, cy * cx),
        )
        bx, by, bz = self._b  # (m, 1)
        rb = [R[k][0] * bx + R[k][1] * by + R[k][2] * bz for k in range(3)]  # R b (m, N)
        P = [Xt[k : k + 1] for k in range(3)]
        if self.model == "I":
            n = [np.subtract(self._A[k] - P[k], rb[k], out=out[k]) for k in range(3)]  # A − B
            lengths = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2], out=out[6])
            inv = 1.0 / lengths
            u = [np.multiply(n[k], inv, out=out[k]) for k in range(3)]
        else:
            d = [P[k] + rb[k] - self._A[k] for k in range(3)]  # B − A
            wx, wy, wz = self._w
            r = self._r
            # h = distance of B from the swivel axis, from the perpendicular part of d (no
            # cancellation); vertical axes (the usual case) need only the horizontal part.
            if self._axis_sign is not None:
                dw = d[2] * self._axis_sign
                h2 = d[0] * d[0] + d[1] * d[1]
                dd = h2 + d[2] * d[2]
            else:
                dw = d[0] * wx + d[1] * wy + d[2] * wz
                q = [d[k] - dw * self._w[k] for k in range(3)]
                h2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2]
                dd = h2 + dw * dw
            h = np.sqrt(h2)
            if np.any((h <= 1e-12) & (r > 0)):
                return False
            du = h - r
            free2 = dd - 2.0 * r * h  # D² − r², D the distance of B from the sheave centre
            free = np.sqrt(np.maximum(free2, 0.0))
            # Tangent point at angle φ with D² (cos φ, sin φ) = (du r − dw l_c, dw r + du l_c).
            Cn = du * r - dw * free
            Sn = dw * r + du * free
            # atan2 ∈ (−π, π] so π − φ ∈ [0, 2π): the reference's mod 2π is implied (np.mod is
            # slower than everything else here together).
            wrap = np.arctan2(Sn, Cn)
            np.subtract(np.pi, wrap, out=wrap)
            wrap *= r
            lengths = np.add(free, wrap, out=out[6])
            inv_free = 1.0 / free
            rD2 = r / (free2 + r * r)
            if self._all_pulleys:
                c1 = (rD2 * Cn - du) * inv_free / h
                c2 = (rD2 * Sn - dw) * inv_free - c1 * dw
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    c1 = np.where(r > 0, (rD2 * Cn - du) * inv_free / h, -inv_free)
                c2 = np.where(r > 0, (rD2 * Sn - dw) * inv_free - c1 * dw, 0.0)
            u = [np.add(c1 * d[k], c2 * self._w[k], out=out[k]) for k in range(3)]
        np.subtract(rb[1] * u[2], rb[2] * u[1], out=out[3])
        np.subtract(rb[2] * u[0], rb[0] * u[2], out=out[4])
        np.subtract(rb[0] * u[1], rb[1] * u[0], out=out[5])
        return True


_KERNELS: weakref.WeakKeyDictionary[Robot, dict[str, WrenchKernel]] = weakref.WeakKeyDictionary()


def kernel(robot: Robot, model: GeometricModel = "I") -> WrenchKernel:
    """The (memoised, immutable) :class:`WrenchKernel` of a robot and model."""
    per_robot = _KERNELS.setdefault(robot, {})
    if model not in per_robot:
        per_robot[model] = WrenchKernel(robot, model)
    return per_robot[model]


def wrench_and_lengths(
    robot: Robot, pose: npt.ArrayLike, model: GeometricModel = "I"
) -> tuple[Array, Array]:
    """(W, lengths) for one pose (6,) -> ((6, m), (m,)) or a batch (N, 6) -> ((N, 6, m), (N, m)).

    Validated entry point to the fast path (same values as ``models.kinematics`` to ~1e-15).
    """
    X = as_robot_poses(robot, pose)
    k = kernel(robot, model)
    W, lengths = k.single(X) if X.ndim == 1 else k.batch(X)
    return robot.rows_of(W, axis=-2), lengths


__all__ = ["WrenchKernel", "kernel", "wrench_and_lengths"]
