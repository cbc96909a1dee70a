"""Geometric paths (lines, circular arcs, blends, waypoints, a G-code subset) and their
jerk-limited time scaling.

A path is a chain of segments parametrised by the arc length s [m] of the platform origin P.
Each segment maps s to the pose coordinates X(s) = [p(s), φ(s)] with derivatives X', X'', X'''
(lines interpolate the Euler angles linearly in s, or slerp the orientation with
``slerp=True``; arcs keep the orientation or slerp it to ``end_orientation``; a pure rotation
is a slerp Line without translation, s then being rotation_length × the rotation angle).
Corners (where the platform stops) are tangent discontinuities of p or jumps of φ'.

Time scaling (``plan_path``): the path is cut into smooth chunks at tangent discontinuities
(corners, where the platform must stop) and, by default, at jumps of X'' (curvature jumps);
on each chunk ruckig plans the 1-D path coordinate s
rest-to-rest from 0 to the chunk length with constant limits (v_s, a_s, j_s). With
Ẋ = X' ṡ, Ẍ = X'' ṡ² + X' s̈, X⃛ = X''' ṡ³ + 3 X'' ṡ s̈ + X' s⃛, per coordinate i with
G1 = max|X'_i|, G2 = max|X''_i|, G3 = max|X'''_i| over the chunk, the Cartesian limits hold if

    G1 v_s ≤ V_i,   G1 a_s + G2 v_s² ≤ A_i,   G1 j_s + G3 v_s³ + 3 G2 v_s a_s ≤ J_i.

We take v_s ≤ V/G1 and v_s ≤ √(½ A/G2) (half the acceleration budget for the centripetal
part), then the largest a_s and j_s left (v_s shrinks until j_s > 0). The platform follows the
geometric path exactly (s(t) only changes the speed). Where a circular arc meets a line
tangentially the curvature jumps: passing it at speed ṡ makes the Cartesian acceleration jump
by ṡ² Δκ, an unbounded jerk, so by default (``stop_at_curvature_jumps=True``) the platform
stops there. Blended waypoints use curvature-continuous clothoid blends (``ClothoidBlend``)
so they need no stop: every path type respects the v, a, j limits (tested by finite
differences at 1 kHz).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from ruckig import ControlInterface, Synchronization
from scipy.special import fresnel

from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import GeometricModel, on_plane
from models.robot import Robot
from models.rotation import euler_xyz_to_matrix, matrix_to_euler_xyz
from solvers.trajectory import _ruckig
from solvers.trajectory._euler import _E_parts
from solvers.trajectory.optimal_path import plan_path_time_optimal
from solvers.trajectory.point_to_point import (
    as_limits,
    as_vector,
    check_in_frame,
    failed_trajectory,
)
from solvers.trajectory.types import Array, Limits, PiecewiseJerk, Trajectory, TrajectoryStatus

_TANGENT_TOL = 1e-6  # [rad] tangent directions closer than this are "smooth"
_CURV_TOL = 1e-9  # [1/m]


def _rotation_vector(R: Array) -> Array:
    """Rotation vector θ k (3,) of a rotation matrix (3, 3), θ ∈ [0, π]."""
    c = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    th = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-12:
        return 0.5 * v
    if math.pi - th < 1e-6:  # near π: axis from the symmetric part
        B = (R + np.eye(3)) / 2.0
        k = B[int(np.argmax(np.diag(B)))]
        k = k / np.linalg.norm(k)
        if float(np.dot(k, v)) < 0:
            k = -k
        return th * k
    return th / (2.0 * math.sin(th)) * v


def _rodrigues(rv: Array) -> Array:
    """Batched Rodrigues: rotation vectors (N, 3) -> matrices (N, 3, 3)."""
    th = np.linalg.norm(rv, axis=1)
    safe = np.where(th > 1e-12, th, 1.0)
    k = rv / safe[:, None]
    K = np.zeros((rv.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _wrap(a: Array) -> Array:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, eq=False)
class Slerp:
    """Orientation slerp from Euler angles ``start`` to ``end`` (3,) over a parameter length
    ``length`` [m]: R(u) = exp((u/length) [θ k]×) R0 with θ k the rotation vector of R1 R0ᵀ
    (base frame), so ω = (θ k / length) u̇ keeps a constant direction (SO(3) geodesic).
    Euler-coordinate derivatives from E(φ) g1 = w = θ k / length (constant), g1 = dφ/du:
    g2 = −E⁻¹ E' g1, g3 = −E⁻¹ (E'' g1 + 2 E' g2), E' = E_y g1y + E_z g1z (see ``_euler``).
    """

    start: Array
    end: Array
    length: float

    @property
    def rotvec(self) -> Array:
        R0, R1 = euler_xyz_to_matrix(self.start), euler_xyz_to_matrix(self.end)
        return _rotation_vector(R1 @ R0.T)

    @property
    def angle(self) -> float:
        return float(np.linalg.norm(self.rotvec))

    def evaluate(self, u: Array) -> tuple[Array, Array, Array, Array]:
        """φ and its derivatives d/du, d²/du², d³/du³ at u (N,) -> each (N, 3)."""
        rv = self.rotvec
        R0 = euler_xyz_to_matrix(self.start)
        sig = np.clip(u / self.length, 0.0, 1.0)
        phi = matrix_to_euler_xyz(_rodrigues(sig[:, None] * rv) @ R0)
        phi = self.start + _wrap(phi - self.start)  # the branch continuous from the start
        w = rv / self.length
        E, Ey, Ez, Eyy, Eyz, Ezz = _E_parts(phi)
        g1 = np.linalg.solve(E, np.broadcast_to(w, phi.shape)[..., None])[..., 0]
        y1, z1 = g1[:, 1, None, None], g1[:, 2, None, None]
        Ed = Ey * y1 + Ez * z1
        g2 = -np.linalg.solve(E, Ed @ g1[..., None])[..., 0]
        Edd = (
            Ey * g2[:, 1, None, None]
            + Ez * g2[:, 2, None, None]
            + Eyy * y1**2
            + 2.0 * Eyz * y1 * z1
            + Ezz * z1**2
        )
        g3 = -np.linalg.solve(E, Edd @ g1[..., None] + 2.0 * (Ed @ g2[..., None]))[..., 0]
        return phi, g1.astype(float), g2.astype(float), g3.astype(float)


@dataclass(frozen=True, eq=False)
class Line:
    """Straight segment from pose ``start`` to pose ``end`` (6,).

    Orientation: Euler angles linear in s (default), or with ``slerp=True`` the geodesic
    (constant-axis) rotation from the start to the end orientation, uniform in s. With
    ``slerp=True`` the translation may be zero (a pure rotation): the path coordinate then
    runs over ``rotation_length`` × rotation angle [m/rad · rad] (default 1 m/rad: s is the
    angle). For a translating line s is the arc length of P.
    """

    start: Array
    end: Array
    feed: float | None = None  # optional speed cap along the path [m/s]
    slerp: bool = False
    rotation_length: float = 1.0  # [m/rad] parameter length per radian of a pure rotation

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rotation_length) and self.rotation_length > 0):
            raise InvalidInputError("must be finite and > 0", field="path.rotation_length")
        if self.translation < 1e-12 and not (self.slerp and self._rotation_angle() > 1e-12):
            raise InvalidInputError(
                "a path line needs a non-zero translation (or slerp=True and a rotation)",
                field="path",
            )

    def _rotation_angle(self) -> float:
        return Slerp(self.start[3:], self.end[3:], 1.0).angle

    @property
    def translation(self) -> float:
        return float(np.linalg.norm(self.end[:3] - self.start[:3]))

    @property
    def length(self) -> float:
        L = self.translation
        return L if L >= 1e-12 else self.rotation_length * self._rotation_angle()

    @property
    def curvature(self) -> float:
        return 0.0

    def derivative(self) -> Array:
        return (self.end - self.start) / self.length

    def evaluate(self, u: Array) -> tuple[Array, Array, Array, Array]:
        d = self.derivative()
        X = self.start + u[:, None] * d
        d1 = np.array(np.broadcast_to(d, X.shape))
        d2 = np.zeros_like(X)
        if not self.slerp:
            return X, d1, d2, d2
        d3 = np.zeros_like(X)
        X[:, 3:], d1[:, 3:], d2[:, 3:], d3[:, 3:] = Slerp(
            self.start[3:], self.end[3:], self.length
        ).evaluate(u)
        return X, d1, d2, d3

    def tangent(self, at_end: bool) -> Array:
        d = self.end[:3] - self.start[:3]
        n = float(np.linalg.norm(d))
        return d / n if n >= 1e-12 else np.zeros(3)

    def bounds(self) -> tuple[Array, Array, Array]:
        if not self.slerp:
            return np.abs(self.derivative()), np.zeros(6), np.zeros(6)
        return _grid_bounds(self)


@dataclass(frozen=True, eq=False)
class Arc:
    """Circular arc p(θ) = c + r (cos θ e1 + sin θ e2), θ from 0 to ``angle`` (> 0).
    Arc length s = r θ. Orientation (3,) constant, or, if ``end_orientation`` is given, the
    slerp (constant-axis geodesic rotation) from ``orientation`` to ``end_orientation``,
    uniform in the arc length."""

    center: Array
    radius: float
    e1: Array
    e2: Array
    angle: float
    orientation: Array
    feed: float | None = None
    end_orientation: Array | None = None

    @staticmethod
    def through(
        start: npt.ArrayLike,
        via: npt.ArrayLike,
        end: npt.ArrayLike,
        orientation: npt.ArrayLike = (0.0, 0.0, 0.0),
        feed: float | None = None,
        end_orientation: npt.ArrayLike | None = None,
    ) -> Arc:
        """The arc from ``start`` through ``via`` to ``end`` (positions (3,) [m])."""
        a, b, c = (np.asarray(x, dtype=float)[:3] for x in (start, via, end))
        ab, ac = b - a, c - a
        axb = np.cross(ab, ac)
        nn = float(np.dot(axb, axb))
        if nn < 1e-20:
            raise InvalidInputError("arc points are collinear", field="path")
        n = axb / math.sqrt(nn)
        centre = a + (np.dot(ac, ac) * np.cross(axb, ab) + np.dot(ab, ab) * np.cross(ac, axb)) / (
            2.0 * nn
        )
        r = float(np.linalg.norm(a - centre))
        e1 = (a - centre) / r
        e2 = np.cross(n, e1)
        ang_end = math.atan2(float(np.dot(c - centre, e2)), float(np.dot(c - centre, e1)))
        ang_end %= 2 * math.pi
        eo = (
            None
            if end_orientation is None
            else as_vector(end_orientation, "path.end_orientation", 3)
        )
        return Arc(
            centre, r, e1, e2, ang_end, as_vector(orientation, "path.orientation", 3), feed, eo
        )

    @property
    def length(self) -> float:
        return self.radius * self.angle

    @property
    def curvature(self) -> float:
        return 1.0 / self.radius

    def _frame(self, th: Array) -> tuple[Array, Array]:
        radial = np.cos(th)[:, None] * self.e1 + np.sin(th)[:, None] * self.e2
        tang = -np.sin(th)[:, None] * self.e1 + np.cos(th)[:, None] * self.e2
        return radial, tang

    def evaluate(self, u: Array) -> tuple[Array, Array, Array, Array]:
        r = self.radius
        radial, tang = self._frame(u / r)
        n = u.size
        X = np.empty((n, 6))
        X[:, :3] = self.center + r * radial
        d1, d2, d3 = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
        d1[:, :3] = tang
        d2[:, :3] = -radial / r
        d3[:, :3] = -tang / r**2
        if self.end_orientation is None:
            X[:, 3:] = self.orientation
        else:
            X[:, 3:], d1[:, 3:], d2[:, 3:], d3[:, 3:] = Slerp(
                self.orientation, self.end_orientation, self.length
            ).evaluate(u)
        return X, d1, d2, d3

    def tangent(self, at_end: bool) -> Array:
        _, t = self._frame(np.array([self.angle if at_end else 0.0]))
        return t[0]

    def bounds(self) -> tuple[Array, Array, Array]:
        return _grid_bounds(self)


@dataclass(frozen=True, eq=False)
class ClothoidBlend:
    """Curvature-continuous corner blend: a symmetric pair of clothoids (Euler spirals).

    Replaces the corner ``corner`` (3,) between the incoming direction ``d_in`` and the
    outgoing ``d_out`` (unit (3,), turn angle θ) from the point at ``tangent_length`` before the
    corner to the point at ``tangent_length`` after it. Each half has length L; the curvature
    rises linearly from 0 to κ_max = θ / L at the middle and back to 0, so position, tangent
    and curvature are continuous with the adjacent lines (C²): the path jerk stays bounded
    (a circular blend makes the acceleration jump by ṡ² / r at both ends). Tangent angle on the
    first half ψ(u) = θ u² / (2 L²); position by Fresnel integrals. Constant ``orientation``.
    s is the arc length (the segment length is 2 L).
    """

    corner: Array
    d_in: Array
    d_out: Array
    tangent_length: float
    orientation: Array
    feed: float | None = None

    @property
    def theta(self) -> float:
        return math.acos(float(np.clip(np.dot(self.d_in, self.d_out), -1.0, 1.0)))

    @property
    def half_length(self) -> float:
        """L [m] such that the pair starts ``tangent_length`` before the corner."""
        return self.tangent_length / _clothoid_tangent_factor(self.theta)

    @property
    def length(self) -> float:
        return 2.0 * self.half_length

    @property
    def curvature(self) -> float:
        """Largest curvature κ_max = θ / L [1/m] (at the middle)."""
        return self.theta / self.half_length

    def _half(self, w: Array) -> tuple[Array, Array, Array, Array]:
        """Local (tangential, normal) coordinates of a clothoid half from its straight end,
        and their first three derivatives in w: each (N, 2)."""
        th, L = self.theta, self.half_length
        a = th / (2.0 * L * L)  # ψ = a w²
        scale = math.sqrt(math.pi / (2.0 * a))
        fs, fc = fresnel(w / scale)
        psi = a * w * w
        kap = 2.0 * a * w
        c, s_ = np.cos(psi), np.sin(psi)
        p = np.stack([scale * fc, scale * fs], axis=1)
        d1 = np.stack([c, s_], axis=1)
        d2 = kap[:, None] * np.stack([-s_, c], axis=1)
        d3 = 2.0 * a * np.stack([-s_, c], axis=1) - (kap * kap)[:, None] * d1
        return p, d1, d2, d3

    def _frames(self) -> tuple[Array, Array, Array, Array, Array, Array]:
        n_in = self.d_out - np.dot(self.d_out, self.d_in) * self.d_in
        n_in /= np.linalg.norm(n_in)
        n_out = -self.d_in + np.dot(self.d_in, self.d_out) * self.d_out
        n_out /= np.linalg.norm(n_out)
        start = self.corner - self.tangent_length * self.d_in
        end = self.corner + self.tangent_length * self.d_out
        return start, self.d_in, n_in, end, -self.d_out, n_out

    def evaluate(self, u: Array) -> tuple[Array, Array, Array, Array]:
        L = self.half_length
        uu = np.clip(np.asarray(u, dtype=float), 0.0, 2.0 * L)
        first = uu <= L
        w = np.where(first, uu, 2.0 * L - uu)
        p, d1, d2, d3 = self._half(w)
        S, t_in, n_in, E, t_out, n_out = self._frames()
        sign = np.where(first, 1.0, -1.0)[:, None]
        base = np.where(first[:, None], S, E)
        et = np.where(first[:, None], t_in, t_out)
        en = np.where(first[:, None], n_in, n_out)
        n = uu.size
        X = np.empty((n, 6))
        X[:, :3] = base + p[:, :1] * et + p[:, 1:] * en
        X[:, 3:] = self.orientation
        out = []
        for k, d in enumerate((d1, d2, d3), start=1):
            D = np.zeros((n, 6))
            D[:, :3] = sign**k * (d[:, :1] * et + d[:, 1:] * en)
            out.append(D)
        return X, out[0], out[1], out[2]

    def tangent(self, at_end: bool) -> Array:
        return self.d_out.copy() if at_end else self.d_in.copy()

    def bounds(self) -> tuple[Array, Array, Array]:
        return _grid_bounds(self)

    def reversed(self) -> ClothoidBlend:
        return ClothoidBlend(
            self.corner, -self.d_out, -self.d_in, self.tangent_length, self.orientation, self.feed
        )


def _clothoid_tangent_factor(theta: float) -> float:
    """Distance from the corner to the start of a symmetric clothoid pair of unit half length
    and total turn θ: x_M + y_M tan(θ/2), (x_M, y_M) the end of the first half."""
    a = theta / 2.0
    scale = math.sqrt(math.pi / (2.0 * a))
    fs, fc = fresnel(1.0 / scale)
    return float(scale * fc + scale * fs * math.tan(theta / 2.0))


def _grid_bounds(seg: Line | Arc | ClothoidBlend) -> tuple[Array, Array, Array]:
    """max |X'|, |X''|, |X'''| per coordinate over a fine grid of the segment (+ margin)."""
    rotating = not (isinstance(seg, Arc) and seg.end_orientation is None)
    u = np.linspace(0.0, seg.length, 2049 if rotating else 513)
    _, d1, d2, d3 = seg.evaluate(u)
    pad = 1.0 + (1e-3 if rotating else 1e-4)  # grid refinement margin
    return (np.abs(d1).max(0) * pad, np.abs(d2).max(0) * pad, np.abs(d3).max(0) * pad)


Segment = Line | Arc | ClothoidBlend


@dataclass(frozen=True, eq=False)
class Path:
    """A chain of segments; s ∈ [0, length] [m]. ``name`` for reports."""

    segments: tuple[Segment, ...]
    name: str = ""
    offsets: Array = field(init=False)

    def __post_init__(self) -> None:
        if not self.segments:
            raise InvalidInputError("a path needs at least one segment", field="path")
        lengths = np.array([s.length for s in self.segments])
        object.__setattr__(self, "offsets", np.concatenate([[0.0], np.cumsum(lengths)]))

    @property
    def length(self) -> float:
        return float(self.offsets[-1])

    @property
    def start(self) -> Array:
        return self.evaluate(np.array([0.0]))[0][0]

    @property
    def end(self) -> Array:
        return self.evaluate(np.array([self.length]))[0][0]

    def reversed(self) -> Path:
        """The same geometry travelled backwards."""
        segs: list[Segment] = []
        for seg in reversed(self.segments):
            if isinstance(seg, ClothoidBlend):
                segs.append(seg.reversed())
            elif isinstance(seg, Line):
                segs.append(Line(seg.end, seg.start, seg.feed, seg.slerp, seg.rotation_length))
            else:
                th = seg.angle
                e1 = math.cos(th) * seg.e1 + math.sin(th) * seg.e2
                e2 = -(-math.sin(th) * seg.e1 + math.cos(th) * seg.e2)
                if seg.end_orientation is None:
                    segs.append(Arc(seg.center, seg.radius, e1, e2, th, seg.orientation, seg.feed))
                else:
                    segs.append(
                        Arc(
                            seg.center,
                            seg.radius,
                            e1,
                            e2,
                            th,
                            seg.end_orientation,
                            seg.feed,
                            seg.orientation,
                        )
                    )
        return Path(tuple(segs), name=f"{self.name}-reversed" if self.name else "")

    def evaluate(self, s: npt.ArrayLike) -> tuple[Array, Array, Array, Array]:
        """X(s), X'(s), X''(s), X'''(s) at path positions s (N,) -> each (N, 6)."""
        ss = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        idx = np.clip(
            np.searchsorted(self.offsets, ss, side="right") - 1, 0, len(self.segments) - 1
        )
        out = [np.empty((ss.size, 6)) for _ in range(4)]
        for k, seg in enumerate(self.segments):
            sel = idx == k
            if not np.any(sel):
                continue
            vals = seg.evaluate(ss[sel] - self.offsets[k])
            for o, v in zip(out, vals):
                o[sel] = v
        return out[0], out[1], out[2], out[3]

    def kinematics(
        self, s: Array, sd: Array, sdd: Array, sddd: Array
    ) -> tuple[Array, Array, Array, Array]:
        """Chain rule: pose coordinates and their time derivatives from s, ṡ, s̈, s⃛ (N,)."""
        X, d1, d2, d3 = self.evaluate(s)
        sd_, sdd_, sddd_ = sd[:, None], sdd[:, None], sddd[:, None]
        Xd = d1 * sd_
        Xdd = d2 * sd_**2 + d1 * sdd_
        Xddd = d3 * sd_**3 + 3.0 * d2 * sd_ * sdd_ + d1 * sddd_
        return X, Xd, Xdd, Xddd

    def chunks(self, stop_at_curvature_jumps: bool = True) -> list[tuple[int, int]]:
        """Index ranges [i, j) of segments between stops: corners (tangent or φ' jumps) and,
        with ``stop_at_curvature_jumps``, jumps of X'' (curvature, e.g. line → circular arc)."""
        out, first = [], 0
        for k in range(1, len(self.segments)):
            a, b = self.segments[k - 1], self.segments[k]
            cosang = float(np.clip(np.dot(a.tangent(True), b.tangent(False)), -1.0, 1.0))
            corner = math.acos(cosang) > _TANGENT_TOL
            ea = a.evaluate(np.array([a.length]))
            eb = b.evaluate(np.array([0.0]))
            if not corner:  # the orientation rates must match too (X' continuous)
                corner = float(np.abs(ea[1][0, 3:] - eb[1][0, 3:]).max()) > _TANGENT_TOL
            jump = stop_at_curvature_jumps and curvature_jump(ea[2][0], eb[2][0])
            if corner or jump:
                out.append((first, k))
                first = k
        out.append((first, len(self.segments)))
        return out

    def curvature_jumps(self) -> list[int]:
        """Indices k of junctions (segment k − 1 → k) where X'' jumps."""
        out = []
        for k in range(1, len(self.segments)):
            a, b = self.segments[k - 1], self.segments[k]
            if curvature_jump(
                a.evaluate(np.array([a.length]))[2][0], b.evaluate(np.array([0.0]))[2][0]
            ):
                out.append(k)
        return out


def curvature_jump(d2_end: Array, d2_start: Array) -> bool:
    """True if X'' (6,) differs across a junction by more than _CURV_TOL (relative to 1/m)."""
    scale = max(1.0, float(np.abs(d2_end).max()), float(np.abs(d2_start).max()))
    return float(np.abs(d2_end - d2_start).max()) > _CURV_TOL * scale


# --------------------------------------------------------------------------- constructors


def line(start: npt.ArrayLike, end: npt.ArrayLike, feed: float | None = None) -> Line:
    """A Line between two poses (6,) or positions (3,) (zero orientation)."""
    return Line(_pose(start, "path.start"), _pose(end, "path.end"), feed)


def rotation(
    pose: npt.ArrayLike,
    end_orientation: npt.ArrayLike,
    *,
    rotation_length: float = 1.0,
    feed: float | None = None,
) -> Line:
    """A pure-rotation segment at the position of ``pose`` (6,): slerp from its orientation to
    ``end_orientation`` (3,) [rad]; the path coordinate runs over rotation_length × angle."""
    start = _pose(pose, "path.start")
    end = start.copy()
    end[3:] = as_vector(end_orientation, "path.end_orientation", 3)
    return Line(start, end, feed, slerp=True, rotation_length=rotation_length)


def _pose(x: npt.ArrayLike, name: str) -> Array:
    arr = np.asarray(x, dtype=float)
    if arr.shape == (3,):
        arr = np.concatenate([arr, np.zeros(3)])
    return as_vector(arr, name)


def waypoints(
    points: npt.ArrayLike,
    *,
    blend_radius: float = 0.0,
    orientation: npt.ArrayLike = (0.0, 0.0, 0.0),
    name: str = "",
    blend: str = "clothoid",
) -> Path:
    """Polyline through waypoints (K, 3) with optional blends at the interior corners.

    The blend of a corner with turn angle θ spans the same tangent points as a circular arc of
    radius ``blend_radius`` [m] (r tan(θ/2) from the corner; shrunk to fit the whole incoming
    and half the outgoing line). ``blend``: "clothoid" (default: a symmetric clothoid pair,
    curvature continuous, so the path jerk stays within the limits without stopping) or "arc"
    (the circular arc: the path leaves the corner by r (1/cos(θ/2) − 1), but the curvature
    jumps at both ends, where ``plan_path`` then stops by default)."""
    if blend not in ("clothoid", "arc"):
        raise InvalidInputError(
            f"unknown blend '{blend}', expected 'clothoid' or 'arc'", field="blend"
        )
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise InvalidInputError("expected (K, 3) waypoints with K >= 2", field="points")
    if not np.all(np.isfinite(P)):
        raise InvalidInputError("must be finite", field="points")
    if not (np.isfinite(blend_radius) and blend_radius >= 0):
        raise InvalidInputError("must be finite and >= 0", field="blend_radius")
    phi = np.asarray(orientation, dtype=float)
    segs: list[Segment] = []
    cur = P[0]
    for k in range(1, P.shape[0]):
        corner = P[k]
        if k == P.shape[0] - 1 or blend_radius == 0.0:
            segs.append(Line(np.r_[cur, phi], np.r_[corner, phi]))
            cur = corner
            continue
        d1 = corner - P[k - 1]
        d2 = P[k + 1] - corner
        d1 /= np.linalg.norm(d1)
        d2 /= np.linalg.norm(d2)
        theta = math.acos(float(np.clip(np.dot(d1, d2), -1.0, 1.0)))
        if theta < _TANGENT_TOL or theta > math.pi - 1e-6:
            segs.append(Line(np.r_[cur, phi], np.r_[corner, phi]))
            cur = corner
            continue
        room = min(
            float(np.linalg.norm(corner - cur)), float(np.linalg.norm(P[k + 1] - corner)) / 2.0
        )
        d_tan = min(blend_radius * math.tan(theta / 2.0), room)
        r = d_tan / math.tan(theta / 2.0)
        a, b = corner - d1 * d_tan, corner + d2 * d_tan
        if np.linalg.norm(a - cur) > 1e-12:
            segs.append(Line(np.r_[cur, phi], np.r_[a, phi]))
        if blend == "clothoid":
            segs.append(ClothoidBlend(corner.copy(), d1.copy(), d2.copy(), d_tan, phi.copy()))
        else:
            bis = (d2 - d1) / np.linalg.norm(d2 - d1)
            mid = corner + bis * (r / math.cos(theta / 2.0) - r)
            segs.append(Arc.through(a, mid, b, phi))
        cur = b
    return Path(tuple(segs), name=name)


_GCODE_WORD = re.compile(r"([A-Z])\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)")


def parse_gcode(
    text: str, *, start: npt.ArrayLike | None = None, rapid_feed: float | None = None
) -> Path:
    """Parse a G-code subset into a Path of Lines.

    Supported: G0 (rapid, speed = the limits) and G1 (linear, speed capped by F), words
    X Y Z F, G20/G21 (inch/mm, default mm), G90/G91 (absolute/relative, default absolute),
    comments "( ... )" and "; ...", N line numbers. F is in units per minute (G-code
    convention: F6000 with mm = 0.1 m/s) and is modal. Coordinates are in the robot's base
    frame. ``start``: the current pose (6,) or position (3,); if None, the first G0/G1 sets the
    start point (no motion). Anything else raises UnsupportedError(field="gcode").
    """
    scale = 1e-3
    absolute = True
    feed: float | None = None
    cur: Array | None = None if start is None else _pose(start, "start")
    segs: list[Segment] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        code = re.sub(r"\(.*?\)", "", raw).split(";")[0].strip().upper()
        if not code:
            continue
        words = _GCODE_WORD.findall(code)
        if "".join(f"{a}{b}" for a, b in words).replace(" ", "") != code.replace(" ", ""):
            raise UnsupportedError(f"line {lineno}: cannot parse '{raw.strip()}'", field="gcode")
        motion: int | None = None
        coords: dict[str, float] = {}
        for letter, value in words:
            v = float(value)
            if letter == "N":
                continue
            if letter == "G":
                g = int(v)
                if g in (0, 1):
                    motion = g
                elif g == 20:
                    scale = 0.0254
                elif g == 21:
                    scale = 1e-3
                elif g == 90:
                    absolute = True
                elif g == 91:
                    absolute = False
                else:
                    raise UnsupportedError(f"line {lineno}: G{g} not supported", field="gcode")
            elif letter in "XYZ":
                coords[letter] = v
            elif letter == "F":
                if v <= 0:
                    raise InvalidInputError(f"line {lineno}: F must be > 0", field="gcode")
                feed = v * scale / 60.0
            else:
                raise UnsupportedError(f"line {lineno}: word {letter} not supported", field="gcode")
        if not coords:
            continue
        if motion is None:
            raise UnsupportedError(f"line {lineno}: coordinates without G0/G1", field="gcode")
        base = np.zeros(6) if cur is None else cur.copy()
        target = base.copy()
        for axis, letter in enumerate("XYZ"):
            if letter in coords:
                val = coords[letter] * scale
                target[axis] = val if absolute or cur is None else base[axis] + val
        if cur is None:
            cur = target
            continue
        if np.linalg.norm(target[:3] - cur[:3]) < 1e-12:
            continue
        seg_feed = rapid_feed if motion == 0 else feed
        segs.append(Line(cur, target, seg_feed))
        cur = target
    if not segs:
        raise InvalidInputError("the program contains no motion", field="gcode")
    return Path(tuple(segs), name="gcode")


# --------------------------------------------------------------------------- time scaling


def chunk_limits(segments: tuple[Segment, ...], limits: Limits) -> tuple[float, float, float]:
    """(v_s, a_s, j_s) on the path coordinate for a smooth chunk (see module docstring)."""
    G1 = np.zeros(6)
    G2 = np.zeros(6)
    G3 = np.zeros(6)
    for seg in segments:
        b1, b2, b3 = seg.bounds()
        G1, G2, G3 = np.maximum(G1, b1), np.maximum(G2, b2), np.maximum(G3, b3)
    V, A, J = limits.max_velocity, limits.max_acceleration, limits.max_jerk
    with np.errstate(divide="ignore", invalid="ignore"):
        v = float(np.min(np.where(G1 > 0, V / G1, np.inf)))
        v = min(v, float(np.min(np.where(G2 > 0, np.sqrt(0.5 * A / G2), np.inf))))
        feeds = [s.feed for s in segments if s.feed is not None]
        if feeds:
            v = min(v, min(feeds))
        for _ in range(60):
            a = float(np.min(np.where(G1 > 0, (A - G2 * v * v) / G1, np.inf)))
            j = float(np.min(np.where(G1 > 0, (J - G3 * v**3 - 3.0 * G2 * v * a) / G1, np.inf)))
            if a > 0 and j > 0:
                return v, a, j
            v *= 0.8
    raise InvalidInputError("no positive path limits for this curvature", field="limits")


def _plan_chunks(
    lengths: list[float], lim: list[tuple[float, float, float]], vscale: float
) -> tuple[TrajectoryStatus, list[PiecewiseJerk], list[float]]:
    profiles, durations = [], []
    for L, (v, a, j) in zip(lengths, lim):
        inp = _ruckig.make_input(
            np.zeros(1),
            np.zeros(1),
            np.zeros(1),
            np.array([v * vscale]),
            np.array([a]),
            np.array([j]),
            target_position=np.array([L]),
            interface=ControlInterface.Position,
            synchronization=Synchronization.Time,
        )
        status, prof, dur = _ruckig.calculate(inp)
        if prof is None:
            return status, [], []
        profiles.append(prof)
        durations.append(dur)
    return TrajectoryStatus.OK, profiles, durations


def plan_path(
    robot: Robot,
    path: Path,
    limits: Limits | dict[str, npt.ArrayLike],
    *,
    duration: float | None = None,
    stop_at_curvature_jumps: bool = True,
    timing: str = "ruckig",
    model: GeometricModel = "II",
    mass: float | None = None,
) -> Trajectory:
    """Jerk-limited time scaling of ``path`` (ruckig on s, per smooth chunk, rest-to-rest).

    timing: "ruckig" (this jerk-limited scaling) or "time_optimal": the fastest traversal with
    the tensions feasible at every node (``optimal_path.plan_path_time_optimal``, CasADi;
    acceleration level, velocity and acceleration limits of ``limits``, no jerk limit; model
    and mass for its wrench; ``duration`` and ``stop_at_curvature_jumps`` do not apply).

    duration [s]: if given, the path speed is scaled down (bisection on the velocity limit,
    acceleration and jerk kept) so the whole path takes ``duration``; if the path cannot be
    that fast the time-optimal plan is returned (status OK, ``message`` says so, and
    ``Trajectory.duration`` is the achieved one).
    stop_at_curvature_jumps: stop where X'' jumps (a circular arc meeting a line, ...). At such
    a junction the acceleration jumps by ṡ² Δκ, so the jerk limit cannot hold at any non-zero
    speed: True (default) keeps every limit; False passes through (the jerk limit is then
    violated there; ``message`` says how many such junctions there are).
    Raises InvalidInputError if the path leaves robot.frame_box or limits are invalid.
    """
    lim = as_limits(limits)
    if not isinstance(path, Path):
        raise InvalidInputError("expected a Path", field="path")
    if timing not in ("ruckig", "time_optimal"):
        raise InvalidInputError(
            f"unknown timing '{timing}', expected 'ruckig' or 'time_optimal'", field="timing"
        )
    probe = np.linspace(0.0, path.length, 2001)
    probe_poses = path.evaluate(probe)[0]
    check_in_frame(robot, probe_poses[:, :3], "path")
    on_plane(robot, probe_poses, "path")  # a planar robot's path stays in its plane
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise InvalidInputError("must be finite and > 0", field="duration")
    if timing == "time_optimal":
        return plan_path_time_optimal(robot, path, lim, model=model, mass=mass)[0]
    ranges = path.chunks(stop_at_curvature_jumps)
    lengths = [float(path.offsets[j] - path.offsets[i]) for i, j in ranges]
    chunk_lim = [chunk_limits(path.segments[i:j], lim) for i, j in ranges]
    status, profiles, durations = _plan_chunks(lengths, chunk_lim, 1.0)
    message = ""
    if not stop_at_curvature_jumps:
        jumps = len(path.curvature_jumps())
        if jumps:
            message = (
                f"{jumps} curvature jump(s) passed at speed: the jerk limit is exceeded "
                "there (stop_at_curvature_jumps=False)"
            )
    if status is TrajectoryStatus.OK and duration is not None:
        total = sum(durations)
        if total > duration + 1e-9:
            message = (message + "; " if message else "") + (
                f"requested duration {duration} s is shorter than the fastest {total:.4f} s"
            )
        else:
            lo, hi = 1e-6, 1.0
            for _ in range(80):
                mid = math.sqrt(lo * hi) if hi / lo > 4 else 0.5 * (lo + hi)
                st, pr, du = _plan_chunks(lengths, chunk_lim, mid)
                if st is not TrajectoryStatus.OK:
                    break
                if sum(du) > duration:
                    lo = mid
                else:
                    hi = mid
                    profiles, durations = pr, du
                if hi - lo < 1e-12 * hi:
                    break
            chunk_lim = [(v * hi, a, j) for v, a, j in chunk_lim]
    if status is not TrajectoryStatus.OK:
        return failed_trajectory(status, "path", path.start, lim)
    offsets = list(np.concatenate([[0.0], np.cumsum(durations)[:-1]]))
    # shift each chunk's s to the global path coordinate
    shifted = []
    for prof, s0 in zip(profiles, [float(path.offsets[i]) for i, _ in ranges]):
        shifted.append(PiecewiseJerk(prof.starts, prof.p + s0, prof.v, prof.a, prof.j))
    profile = _ruckig.concatenate(shifted, offsets)
    return Trajectory(
        TrajectoryStatus.OK,
        "path",
        float(sum(durations)),
        profile,
        lim,
        path=path,
        path_limits=tuple(chunk_lim),
        message=message,
    )
