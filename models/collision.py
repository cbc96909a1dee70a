"""Collision geometry of a robot and its cell: cable diameters, the platform's shape, obstacles.

Every solid is a **convex shape** described by its support function, one representation for
all (:class:`ConvexShape`)::

    shape = conv(vertices) ⊕ disc(disc_radius ⊥ axis) ⊕ ball(radius)

    box        8 corner vertices                       (radius 0, disc 0)
    mesh       the convex hull's vertices of an STL/OBJ file or an inline vertex list
    sphere     1 vertex (the centre), radius r
    cylinder   2 vertices (the axis end points), disc of the cylinder's radius ⊥ axis
    cable      2 vertices (exit point, anchor), radius = diameter / 2 (a capsule)

so that one distance routine (GJK, :mod:`solvers.interference`) measures every pair exactly for
polytopes and to a relative 1e-12 for the curved cylinder. The definition file's fields (all
optional; ``models.definition`` parses them with :func:`parse_obstacles`,
:func:`parse_platform_collision`)::

    cable_material: {diameter: 0.003 | [..m..]}   default 2 √(S/π) from cross_section [m]
    platform: {collision: {shape: hull}}          default: convex hull of the anchor points
              {collision: {shape: box, centre: [..], half_extents: [..]}}   (default: box)
              {collision: {shape: parts, parts: [[[x, y, z], ...], ...]}}   (convex parts, F_p)
              {collision: {shape: none}}          (no platform solid: a point mass)
    interference: {end_exclusion: 0.01}           [m] see below
    obstacles: [{name, shape: box, centre, half_extents, orientation: [φx, φy, φz]},
                {name, shape: cylinder, centre, axis, radius, length},
                {name, shape: sphere, centre, radius},
                {name, shape: mesh, file: part.stl | vertices: [[x, y, z], ...],
                 pose: [x, y, z, φx, φy, φz], scale: 1.0}]          (all in F_b [m, rad])

A mesh ``file`` (ASCII or binary STL, or OBJ ``v`` lines) is read when a definition is loaded
from a file, relative to that file's folder (:func:`inline_mesh_files`), and replaced by the
vertices of its convex hull, so the stored definition — and the robot version hashed from it —
holds the geometry itself. Bounds: ``MAX_MESH_BYTES`` per file, ``MAX_MESH_VERTICES`` read,
``MAX_HULL_VERTICES`` on the hull, ``MAX_OBSTACLES`` obstacles, ``MAX_PLATFORM_PARTS`` parts.

**End exclusion rule.** A cable is attached to the platform at its anchor, which lies on the
platform's shape: measured against the platform the cable would always touch it. The first
``end_exclusion`` metres of a cable from its own anchor are therefore not checked against the
platform. Two cables that share an exit point or an anchor point (a point-mass ring, a common
eyelet) overlap by construction near it: straight cables of radii r_i, r_j at an angle θ there
are closer than r_i + r_j out to s* = (r_i + r_j) / (2 sin(θ/2)) along each. They are compared
without their first s* + ``end_exclusion`` metres from the shared point; when that reaches the
shorter cable's length they lie along each other and are compared without the first
``end_exclusion`` metres only (an interference). Everything else (the rest of the cable, every
other pair, every obstacle) is checked in full.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import DefinitionError
from models.rotation import euler_xyz_to_matrix

Array = npt.NDArray[np.float64]

MAX_OBSTACLES = 256
MAX_PLATFORM_PARTS = 16
MAX_MESH_BYTES = 8_000_000
MAX_MESH_VERTICES = 200_000
MAX_HULL_VERTICES = 512
MAX_INLINE_VERTICES = 512
#: default length [m] of a cable near its own anchor (or a shared end) not checked (module doc)
END_EXCLUSION = 0.01
MAX_COORDINATE = 1e4
SHAPES = ("box", "cylinder", "sphere", "mesh")
PLATFORM_SHAPES = ("hull", "box", "parts", "none")


def _frozen(a: npt.ArrayLike) -> Array:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ConvexShape:
    """conv(vertices) ⊕ disc(disc_radius ⊥ axis) ⊕ ball(radius) (module doc).

    vertices (k, 3) [m]; radius [m] ≥ 0; disc_radius [m] ≥ 0 with axis (3,) a unit vector.
    """

    vertices: Array
    radius: float = 0.0
    disc_radius: float = 0.0
    axis: Array = field(default_factory=lambda: _frozen([0.0, 0.0, 1.0]))

    def transformed(self, R: Array, p: Array) -> ConvexShape:
        """The shape moved by rotation R (3, 3) and translation p (3,): x -> R x + p."""
        return ConvexShape(
            _frozen(self.vertices @ R.T + p), self.radius, self.disc_radius, _frozen(R @ self.axis)
        )


@dataclass(frozen=True, eq=False)
class Obstacle:
    """An obstacle of the cell: ``name``, ``kind`` (one of SHAPES), its shape in F_b and the
    definition entry that made it (``spec``, mesh files inlined: it round-trips)."""

    name: str
    kind: str
    shape: ConvexShape
    spec: dict[str, Any]


def default_diameters(cross_section: Array) -> Array:
    """Cable diameters (m,) [m] of solid round cables of cross-section S (m,) [m²]: 2 √(S/π)."""
    return np.asarray(2.0 * np.sqrt(np.asarray(cross_section, float) / math.pi), dtype=float)


def box_vertices(centre: Array, half_extents: Array, R: Array | None = None) -> Array:
    """The 8 corners (8, 3) of a box: centre (3,), half extents (3,) [m], rotation R (3, 3)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = signs * np.asarray(half_extents, float)
    if R is not None:
        local = local @ np.asarray(R).T
    return np.asarray(local + np.asarray(centre, float), dtype=float)


def hull_vertices(points: Array, fld: str) -> Array:
    """Vertices (k, 3) of the convex hull of points (n, 3); a flat or collinear set (no volume)
    keeps its extreme points in its own plane/line. DefinitionError naming ``fld`` past
    MAX_HULL_VERTICES."""
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415 - optional or heavy, loaded on first use

    pts = np.unique(np.asarray(points, float), axis=0)
    if pts.shape[0] <= 4:
        return pts
    centred = pts - pts.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    rank = int(np.sum(s > 1e-9 * max(s[0], 1e-300)))
    try:
        if rank == 3:
            idx = ConvexHull(pts).vertices
        elif rank == 2:
            idx = ConvexHull(centred @ vt[:2].T).vertices
        else:
            t = centred @ vt[0]
            idx = np.array([int(np.argmin(t)), int(np.argmax(t))])
    except QhullError as exc:  # pragma: no cover - degenerate beyond the rank test
        raise DefinitionError(f"cannot build the convex hull: {exc}", field=fld) from exc
    out = pts[np.sort(idx)]
    if out.shape[0] > MAX_HULL_VERTICES:
        raise DefinitionError(
            f"the convex hull has {out.shape[0]} vertices, at most "
            f"{MAX_HULL_VERTICES} are accepted (simplify the mesh)",
            field=fld,
        )
    return out


# ---- mesh files ----------------------------------------------------------------------------


def read_mesh_vertices(data: bytes, name: str, fld: str) -> Array:
    """Vertices (n, 3) of an STL (ASCII or binary) or OBJ file's bytes; ``name`` gives the
    format by its suffix. DefinitionError naming ``fld`` for anything malformed or too big."""
    if len(data) > MAX_MESH_BYTES:
        raise DefinitionError(
            f"the mesh file has {len(data)} bytes, at most {MAX_MESH_BYTES}", field=fld
        )
    suffix = Path(name).suffix.lower()
    if suffix == ".stl":
        pts = _stl_vertices(data, fld)
    elif suffix == ".obj":
        pts = _obj_vertices(data, fld)
    else:
        raise DefinitionError("a mesh file is .stl (ASCII or binary) or .obj", field=fld)
    if pts.shape[0] < 1:
        raise DefinitionError("the mesh file has no vertices", field=fld)
    if not np.all(np.isfinite(pts)) or np.abs(pts).max() > MAX_COORDINATE:
        raise DefinitionError(
            f"mesh coordinates must be finite and within ±{MAX_COORDINATE:g}", field=fld
        )
    return pts


def _stl_vertices(data: bytes, fld: str) -> Array:
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):  # binary: the size says so (ASCII may start "solid")
            if 3 * count > MAX_MESH_VERTICES:
                raise DefinitionError(f"more than {MAX_MESH_VERTICES} vertices", field=fld)
            rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
            tri = np.frombuffer(data, dtype=rec, count=count, offset=84)
            return np.asarray(tri["v"].reshape(-1, 3), dtype=float)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise DefinitionError(
            "not an STL file: neither binary (80-byte header, count, 50-byte triangles) nor ASCII",
            field=fld,
        ) from None
    if not text.lstrip().lower().startswith("solid"):
        raise DefinitionError("not an STL file (an ASCII STL starts with 'solid')", field=fld)
    pts = []
    for k, line in enumerate(text.splitlines()):
        words = line.split()
        if words and words[0].lower() == "vertex":
            if len(words) != 4:
                raise DefinitionError(f"line {k + 1}: 'vertex x y z' expected", field=fld)
            pts.append(_floats(words[1:], k, fld))
            if len(pts) > MAX_MESH_VERTICES:
                raise DefinitionError(f"more than {MAX_MESH_VERTICES} vertices", field=fld)
    return np.array(pts, dtype=float).reshape(-1, 3)


def _obj_vertices(data: bytes, fld: str) -> Array:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise DefinitionError("an OBJ file is UTF-8 text", field=fld) from None
    pts = []
    for k, line in enumerate(text.splitlines()):
        words = line.split()
        if words and words[0] == "v":
            if len(words) not in (4, 5, 7):  # x y z [w] or x y z r g b
                raise DefinitionError(f"line {k + 1}: 'v x y z' expected", field=fld)
            pts.append(_floats(words[1:4], k, fld))
            if len(pts) > MAX_MESH_VERTICES:
                raise DefinitionError(f"more than {MAX_MESH_VERTICES} vertices", field=fld)
    return np.array(pts, dtype=float).reshape(-1, 3)


def _floats(words: list[str], k: int, fld: str) -> list[float]:
    try:
        return [float(w) for w in words]
    except ValueError:
        raise DefinitionError(f"line {k + 1}: not a number", field=fld) from None


def inline_mesh_files(data: Any, base_dir: Path) -> Any:
    """The parsed definition with every obstacle's mesh ``file`` (relative to ``base_dir``, not
    leaving it) replaced by the vertices of its convex hull (``source`` keeps the file name)."""
    if not isinstance(data, dict) or not isinstance(data.get("obstacles"), list):
        return data
    out = dict(data)
    items = []
    for k, ob in enumerate(data["obstacles"]):
        if isinstance(ob, dict) and ob.get("shape") == "mesh" and "file" in ob:
            fld = f"obstacles[{k}].file"
            name = ob["file"]
            if not isinstance(name, str) or not name:
                raise DefinitionError("expected a file name", field=fld)
            root = base_dir.resolve()
            path = (root / name).resolve()
            if not path.is_relative_to(root):
                raise DefinitionError(
                    "a mesh file lies in the definition's folder or below", field=fld
                )
            if not path.is_file():
                raise DefinitionError(f"no such file '{name}'", field=fld)
            if path.stat().st_size > MAX_MESH_BYTES:
                raise DefinitionError(
                    f"the mesh file is larger than {MAX_MESH_BYTES} bytes", field=fld
                )
            pts = hull_vertices(read_mesh_vertices(path.read_bytes(), name, fld), fld)
            ob = {key: v for key, v in ob.items() if key != "file"}
            ob["vertices"] = pts.tolist()
            ob["source"] = name
        items.append(ob)
    out["obstacles"] = items
    return out


# ---- definition fields ---------------------------------------------------------------------


def _num(value: Any, fld: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DefinitionError(f"expected a number, got {type(value).__name__}", field=fld)
    x = float(value)
    if not math.isfinite(x) or abs(x) > MAX_COORDINATE:
        raise DefinitionError(f"must be finite and within ±{MAX_COORDINATE:g}", field=fld)
    if positive and x <= 0:
        raise DefinitionError(f"must be > 0, got {x:g}", field=fld)
    if nonneg and x < 0:
        raise DefinitionError(f"must be >= 0, got {x:g}", field=fld)
    return x


def _vec(value: Any, n: int, fld: str) -> Array:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise DefinitionError(f"expected a list of {n} numbers", field=fld)
    return np.array([_num(v, f"{fld}[{i}]") for i, v in enumerate(value)])


def _points(value: Any, fld: str, limit: int = MAX_INLINE_VERTICES) -> Array:
    if not isinstance(value, list) or not value:
        raise DefinitionError("expected a non-empty list of [x, y, z] points", field=fld)
    if len(value) > limit:
        raise DefinitionError(f"at most {limit} points", field=fld)
    return np.array([_vec(v, 3, f"{fld}[{i}]") for i, v in enumerate(value)])


def _check_keys(d: dict[str, Any], allowed: set[str], path: str) -> None:
    for key in d:
        if key not in allowed:
            raise DefinitionError(
                f"unknown field (expected one of {sorted(allowed)})", field=f"{path}.{key}"
            )


def parse_obstacles(value: Any) -> tuple[Obstacle, ...]:
    """The ``obstacles`` list (module doc) -> obstacles in F_b; DefinitionError naming the
    entry's field (``obstacles[2].radius``). A mesh ``file`` must have been inlined."""
    if value is None:
        return ()
    if not isinstance(value, list):
        raise DefinitionError("expected a list of obstacles", field="obstacles")
    if len(value) > MAX_OBSTACLES:
        raise DefinitionError(f"at most {MAX_OBSTACLES} obstacles", field="obstacles")
    out: list[Obstacle] = []
    names: set[str] = set()
    for k, ob in enumerate(value):
        p = f"obstacles[{k}]"
        if not isinstance(ob, dict):
            raise DefinitionError("expected a mapping", field=p)
        kind = ob.get("shape")
        if kind not in SHAPES:
            raise DefinitionError(f"expected one of {list(SHAPES)}", field=f"{p}.shape")
        name = ob.get("name", f"obstacle-{k + 1}")
        if not isinstance(name, str) or not name.strip() or len(name) > 64:
            raise DefinitionError(
                "expected a non-empty string of at most 64 characters", field=f"{p}.name"
            )
        if name in names:
            raise DefinitionError(f"two obstacles are named '{name}'", field=f"{p}.name")
        names.add(name)
        out.append(
            Obstacle(
                name=name, kind=kind, shape=_obstacle_shape(ob, kind, p), spec=dict(ob, name=name)
            )
        )
    return tuple(out)


def _obstacle_shape(ob: dict[str, Any], kind: str, p: str) -> ConvexShape:
    def need(key: str) -> Any:
        if key not in ob:
            raise DefinitionError("required field is missing", field=f"{p}.{key}")
        return ob[key]

    if kind == "box":
        _check_keys(ob, {"name", "shape", "centre", "half_extents", "orientation"}, p)
        centre = _vec(need("centre"), 3, f"{p}.centre")
        half = _vec(need("half_extents"), 3, f"{p}.half_extents")
        if np.any(half <= 0):
            raise DefinitionError("half extents must be > 0", field=f"{p}.half_extents")
        R = euler_xyz_to_matrix(_vec(ob.get("orientation", [0, 0, 0]), 3, f"{p}.orientation"))
        return ConvexShape(_frozen(box_vertices(centre, half, R)))
    if kind == "sphere":
        _check_keys(ob, {"name", "shape", "centre", "radius"}, p)
        centre = _vec(need("centre"), 3, f"{p}.centre")
        return ConvexShape(
            _frozen(centre[None, :]), _num(need("radius"), f"{p}.radius", positive=True)
        )
    if kind == "cylinder":
        _check_keys(ob, {"name", "shape", "centre", "axis", "radius", "length"}, p)
        centre = _vec(need("centre"), 3, f"{p}.centre")
        axis = _vec(ob.get("axis", [0.0, 0.0, 1.0]), 3, f"{p}.axis")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise DefinitionError("must be a non-zero vector", field=f"{p}.axis")
        axis = axis / norm
        radius = _num(need("radius"), f"{p}.radius", positive=True)
        half_length = 0.5 * _num(need("length"), f"{p}.length", positive=True)
        ends = np.stack([centre - half_length * axis, centre + half_length * axis])
        return ConvexShape(_frozen(ends), 0.0, radius, _frozen(axis))
    _check_keys(ob, {"name", "shape", "file", "vertices", "source", "pose", "scale"}, p)
    if "file" in ob:
        raise DefinitionError(
            "a mesh file is read where the definition file is loaded (the "
            "command line and the loader inline it); send its vertices",
            field=f"{p}.file",
        )
    if "source" in ob and not isinstance(ob["source"], str):
        raise DefinitionError("expected a string", field=f"{p}.source")
    pts = _points(need("vertices"), f"{p}.vertices", MAX_HULL_VERTICES)
    scale = _num(ob.get("scale", 1.0), f"{p}.scale", positive=True)
    pose = _vec(ob.get("pose", [0.0] * 6), 6, f"{p}.pose")
    verts = hull_vertices(pts * scale, f"{p}.vertices") @ euler_xyz_to_matrix(pose[3:]).T
    return ConvexShape(_frozen(verts + pose[:3]))


def parse_platform_collision(
    value: Any, anchors: Array, box: Array
) -> tuple[str, tuple[ConvexShape, ...]]:
    """``platform.collision`` (module doc) -> (kind, convex parts in F_p); anchors (m, 3) and
    the platform's half extents ``box`` (3,) give the defaults."""
    p = "platform.collision"
    if value is None:
        value = {"shape": "hull"}
    if not isinstance(value, dict):
        raise DefinitionError("expected a mapping with 'shape'", field=p)
    kind = value.get("shape", "hull")
    if kind not in PLATFORM_SHAPES:
        raise DefinitionError(f"expected one of {list(PLATFORM_SHAPES)}", field=f"{p}.shape")
    if kind == "hull":
        _check_keys(value, {"shape"}, p)
        return kind, (ConvexShape(_frozen(hull_vertices(anchors, p))),)
    if kind == "none":
        _check_keys(value, {"shape"}, p)
        return kind, ()
    if kind == "box":
        _check_keys(value, {"shape", "centre", "half_extents"}, p)
        centre = _vec(value.get("centre", [0.0, 0.0, 0.0]), 3, f"{p}.centre")
        half = _vec(value.get("half_extents", list(box)), 3, f"{p}.half_extents")
        if np.any(half <= 0):
            raise DefinitionError("half extents must be > 0", field=f"{p}.half_extents")
        return kind, (ConvexShape(_frozen(box_vertices(centre, half))),)
    _check_keys(value, {"shape", "parts"}, p)
    parts = value.get("parts")
    if not isinstance(parts, list) or not parts:
        raise DefinitionError(
            "expected a non-empty list of convex parts (lists of points)", field=f"{p}.parts"
        )
    if len(parts) > MAX_PLATFORM_PARTS:
        raise DefinitionError(f"at most {MAX_PLATFORM_PARTS} parts", field=f"{p}.parts")
    return kind, tuple(
        ConvexShape(_frozen(hull_vertices(_points(part, f"{p}.parts[{k}]"), f"{p}.parts[{k}]")))
        for k, part in enumerate(parts)
    )


def parse_end_exclusion(value: Any) -> float:
    """``interference.end_exclusion`` [m] (module doc), default END_EXCLUSION."""
    if value is None:
        return END_EXCLUSION
    if not isinstance(value, dict):
        raise DefinitionError("expected a mapping", field="interference")
    _check_keys(value, {"end_exclusion"}, "interference")
    return _num(
        value.get("end_exclusion", END_EXCLUSION), "interference.end_exclusion", nonneg=True
    )


__all__ = [
    "END_EXCLUSION",
    "MAX_OBSTACLES",
    "PLATFORM_SHAPES",
    "SHAPES",
    "ConvexShape",
    "Obstacle",
    "box_vertices",
    "default_diameters",
    "hull_vertices",
    "inline_mesh_files",
    "parse_end_exclusion",
    "parse_obstacles",
    "parse_platform_collision",
    "read_mesh_vertices",
]
