"""Clearances at poses: every cable pair, every cable against the platform, every cable and the
platform against every obstacle (collision geometry: ``models.collision``).

    pairs = pair_table(robot)                       # the fixed order of the pairs
    c = clearances(robot, poses, margin=0.005)      # poses (6,) or (N, 6)
    c.clearance (N, P) [m]; c.worst (N,) [m]; c.worst_pair (N,); c.interference (N,) bool

A clearance is the distance between the two solids' surfaces [m]: a cable is a capsule of its
diameter around the straight segment from its exit point (model I: A_i; model II: the pulley
tangent point A'_i of ``models.kinematics``) to its anchor B_i; the platform is its convex
parts; an obstacle its convex shape. Negative: the solids overlap; once the cores (segment,
polytope, cylinder) meet the value is −(sum of the ball radii), a floor (the penetration depth
is not measured). The end-exclusion rule of ``models.collision`` applies: a cable's first
``robot.end_exclusion`` metres from its own anchor are not compared with the platform, nor
from a shared end with the cables sharing it.

A pose **interferes** when its worst clearance is below ``margin`` [m] (default 0: touching or
overlapping). Pairs declared in ``crossing_cables`` (crossed in projection by design) are
checked in 3-D like every other pair: crossing is allowed, touching is not.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.collision import ConvexShape, Obstacle
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, as_robot_poses, cable_geometry
from models.presets import preset
from models.robot import Robot
from solvers.interference import _kernel

Array = npt.NDArray[np.float64]
PairKind = Literal["cable_cable", "cable_platform", "cable_obstacle", "platform_obstacle"]
#: two end points closer than this [m] (plus 1e-9 × the exit extent) count as one (shared)
SHARED_TOL = 1e-9
#: bound on the margin a caller may ask for [m]
MAX_MARGIN = 10.0


class InterferenceStatus(StrEnum):
    """Verdict at a pose: every clearance ≥ margin, or not."""

    CLEAR = "clear"
    INTERFERENCE = "interference"


@dataclass(frozen=True)
class Pair:
    """One checked pair: ``kind``, cable indices (0-based; one for a cable against the platform
    or an obstacle, none for the platform), the obstacle's name, and whether the cables are
    declared crossing by design."""

    kind: PairKind
    cables: tuple[int, ...]
    obstacle: str | None = None
    crossing: bool = False

    @property
    def label(self) -> str:
        """Readable name, e.g. 'cables[0]–cables[3]', 'cables[2]–platform', 'platform–column'."""
        a = "platform" if self.kind == "platform_obstacle" else f"cables[{self.cables[0]}]"
        if self.kind == "cable_cable":
            b = f"cables[{self.cables[1]}]"
        elif self.kind == "cable_platform":
            b = "platform"
        else:
            b = str(self.obstacle)
        return f"{a}–{b}"


@dataclass(frozen=True, eq=False)
class Clearances:
    """Clearances of every pair at N poses.

    pairs (P,) the pairs (:func:`pair_table`); clearance (N, P) [m]; points (N, P, 2, 3) the
    closest points of each pair in F_b [m] (first solid's, second's); margin [m]; worst (N,)
    the smallest clearance [m] (+inf with no pair); worst_pair (N,) its index (−1 none);
    interference (N,) worst < margin; status (N,) per pose; model the cable geometry used."""

    pairs: tuple[Pair, ...]
    clearance: Array
    points: Array
    margin: float
    model: GeometricModel

    @property
    def worst(self) -> Array:
        if not self.pairs:
            return np.full(self.clearance.shape[0], np.inf)
        return np.asarray(self.clearance.min(axis=1), dtype=float)

    @property
    def worst_pair(self) -> npt.NDArray[np.intp]:
        if not self.pairs:
            return np.full(self.clearance.shape[0], -1, dtype=np.intp)
        return np.asarray(self.clearance.argmin(axis=1), dtype=np.intp)

    @property
    def interference(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.worst < self.margin)

    @property
    def status(self) -> list[InterferenceStatus]:
        return [
            InterferenceStatus.INTERFERENCE if x else InterferenceStatus.CLEAR
            for x in self.interference.tolist()
        ]


@dataclass(frozen=True, eq=False)
class _Packed:
    pairs: tuple[Pair, ...]
    radius: Array
    shared: npt.NDArray[np.int64]
    pp_verts: Array
    pp_start: npt.NDArray[np.int64]
    ob_verts: Array
    ob_start: npt.NDArray[np.int64]
    ob_radius: Array
    ob_disc: Array
    ob_axis: Array
    ob_centre: Array
    ob_bound: Array
    pp_centre: Array
    pp_bound: float
    pp_planes: Array
    pl_start: npt.NDArray[np.int64]


_PACKED: weakref.WeakKeyDictionary[Robot, _Packed] = weakref.WeakKeyDictionary()


def pair_table(robot: Robot) -> tuple[Pair, ...]:
    """The checked pairs in their fixed order: cable pairs (i < j, row by row), each cable
    against the platform (when it has a shape), each cable against each obstacle (cable by
    cable, obstacles in definition order), the platform against each obstacle."""
    return _packed(robot).pairs


def shared_ends(robot: Robot) -> npt.NDArray[np.int64]:
    """(m, m) int: 1 where two cables share their exit point, 2 their anchor point, else 0."""
    return _packed(robot).shared


def _packed(robot: Robot) -> _Packed:
    got = _PACKED.get(robot)
    if got is not None:
        return got
    m = robot.m
    crossing = set(robot.crossing_cables)
    pairs: list[Pair] = [
        Pair("cable_cable", (i, j), crossing=(i, j) in crossing)
        for i in range(m)
        for j in range(i + 1, m)
    ]
    parts = robot.collision_parts
    if parts:
        pairs += [Pair("cable_platform", (i,)) for i in range(m)]
    pairs += [Pair("cable_obstacle", (i,), ob.name) for i in range(m) for ob in robot.obstacles]
    if parts:
        pairs += [Pair("platform_obstacle", (), ob.name) for ob in robot.obstacles]
    tol = SHARED_TOL * (1.0 + robot.exit_extent)
    A, B = robot.exit_points, robot.anchor_points
    shared = np.zeros((m, m), dtype=np.int64)
    for i in range(m):
        for j in range(m):
            if i != j and np.linalg.norm(A[i] - A[j]) <= tol:
                shared[i, j] = 1
            elif i != j and np.linalg.norm(B[i] - B[j]) <= tol:
                shared[i, j] = 2
    obs = robot.obstacles

    def stack(shapes: list[Array]) -> tuple[Array, npt.NDArray[np.int64]]:
        start = np.zeros(len(shapes) + 1, dtype=np.int64)
        start[1:] = np.cumsum([s.shape[0] for s in shapes])
        verts = np.concatenate(shapes) if shapes else np.zeros((0, 3))
        return np.ascontiguousarray(verts, dtype=float), start

    pp_verts, pp_start = stack([p.vertices for p in parts])
    ob_verts, ob_start = stack([o.shape.vertices for o in obs])
    ob_centre = np.zeros((len(obs), 3))
    ob_bound = np.zeros(len(obs))
    for k, o in enumerate(obs):  # a bounding sphere (not the smallest: centre of the box)
        v = o.shape.vertices
        ob_centre[k] = 0.5 * (v.min(axis=0) + v.max(axis=0))
        ob_bound[k] = (
            float(np.linalg.norm(v - ob_centre[k], axis=1).max())
            + o.shape.disc_radius
            + o.shape.radius
        )
    pp_centre = 0.5 * (pp_verts.min(axis=0) + pp_verts.max(axis=0)) if parts else np.zeros(3)
    pp_bound = float(np.linalg.norm(pp_verts - pp_centre, axis=1).max()) if parts else 0.0
    pp_planes, pl_start = stack([_facet_planes(p.vertices) for p in parts])
    packed = _Packed(
        pairs=tuple(pairs),
        radius=np.ascontiguousarray(robot.cable_diameters / 2.0),
        shared=shared,
        pp_verts=pp_verts,
        pp_start=pp_start,
        ob_verts=ob_verts,
        ob_start=ob_start,
        ob_radius=np.array([o.shape.radius for o in obs], dtype=float),
        ob_disc=np.array([o.shape.disc_radius for o in obs], dtype=float),
        ob_axis=np.ascontiguousarray(
            np.array([o.shape.axis for o in obs], dtype=float).reshape(-1, 3)
        ),
        ob_centre=ob_centre,
        ob_bound=ob_bound,
        pp_centre=np.ascontiguousarray(pp_centre),
        pp_bound=pp_bound,
        pp_planes=pp_planes.reshape(-1, 4),
        pl_start=pl_start,
    )
    _PACKED[robot] = packed
    return packed


def _facet_planes(vertices: Array) -> Array:
    """Facet planes (f, 4) of a convex part's hull, rows (n, h) with n·x ≤ h inside, |n| = 1,
    coplanar facets merged; h is the largest n·v over the vertices plus 1e-12 × (1 + extent) so
    that every vertex lies inside to rounding (a lower bound built on them stays one). A part
    with no volume (flat, a segment, a point) has no planes (0, 4)."""
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415 - loaded on first use

    v = np.asarray(vertices, dtype=float)
    if v.shape[0] < 4:
        return np.zeros((0, 4))
    try:
        eq = ConvexHull(v).equations
    except (QhullError, ValueError):
        return np.zeros((0, 4))
    normals = eq[:, :3] / np.linalg.norm(eq[:, :3], axis=1, keepdims=True)
    normals = np.unique(np.round(normals, 12), axis=0)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    slack = 1e-12 * (1.0 + float(np.abs(v).max()))
    h = (v @ normals.T).max(axis=0) + slack
    return np.ascontiguousarray(np.column_stack([normals, h]))


def check_margin(margin: float, field: str = "margin") -> float:
    """A margin [m]: finite, |margin| ≤ MAX_MARGIN; InvalidInputError naming ``field``."""
    x = float(margin)
    if not np.isfinite(x) or abs(x) > MAX_MARGIN:
        raise InvalidInputError(f"must be finite and within ±{MAX_MARGIN:g} m", field=field)
    return x


def clearances(
    robot: Robot,
    poses: npt.ArrayLike,
    *,
    margin: float = 0.0,
    model: GeometricModel | None = None,
    name: str = "poses",
    exact_below: float = np.inf,
) -> Clearances:
    """Clearances of every pair (:func:`pair_table`) at poses (6,) or (N, 6) [m, rad] (module
    doc); ``model`` the cable geometry (default the robot's own: II with pulleys). An invalid
    pose is an InvalidInputError naming ``name`` (``name[k]``). ``exact_below`` [m] (default
    inf: all exact): a pair with an obstacle whose bounding spheres are farther apart than
    this gets that lower bound instead (closest points zero) — what a verdict needs (maps)."""
    margin = check_margin(margin)
    X = np.atleast_2d(as_robot_poses(robot, poses, name))
    mdl: GeometricModel = robot.own_model if model is None else model
    geom = cable_geometry(robot, X, mdl, name=name)
    E = np.ascontiguousarray(geom.exit_points, dtype=float)
    Bw = np.ascontiguousarray(X[:, None, :3] + geom.anchors, dtype=float)
    if not (np.all(np.isfinite(E)) and np.all(np.isfinite(Bw))):
        raise InvalidInputError(
            "the cable geometry is undefined at this pose (an anchor on its pulley)", field=name
        )
    pk = _packed(robot)
    P = len(pk.pairs)
    out = np.empty((X.shape[0], P))
    wit = np.zeros((X.shape[0], P, 2, 3))
    if P:
        _kernel.pose_clearances(
            E,
            Bw,
            np.ascontiguousarray(geom.rotation),
            np.ascontiguousarray(X[:, :3]),
            pk.radius,
            pk.shared,
            float(robot.end_exclusion),
            pk.pp_verts,
            pk.pp_start,
            pk.ob_verts,
            pk.ob_start,
            pk.ob_radius,
            pk.ob_disc,
            pk.ob_axis,
            pk.ob_centre,
            pk.ob_bound,
            pk.pp_centre,
            pk.pp_bound,
            float(exact_below),
            out,
            wit,
        )
    return Clearances(pairs=pk.pairs, clearance=out, points=wit, margin=margin, model=mdl)


def warmup() -> None:
    """Compile (or load from the on-disk cache) the distance kernels."""

    robot = preset("rowc")
    ob = Obstacle(
        "warmup",
        "cylinder",
        ConvexShape(
            np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), 0.0, 0.1, np.array([0.0, 0.0, 1.0])
        ),
        {},
    )

    clearances(replace(robot, obstacles=(ob,)), robot.home_pose)


__all__ = [
    "Clearances",
    "InterferenceStatus",
    "Pair",
    "PairKind",
    "check_margin",
    "clearances",
    "pair_table",
    "shared_ends",
    "warmup",
]
