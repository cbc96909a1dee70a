"""Robot-definition files (JSON or YAML), format ``cdpr-robot`` version 1.

A definition is plain data with units stated in a ``units`` block (SI only: the loader rejects
anything else, so a file can never be read in the wrong unit). Group values (material, tension
limits, drives) are a scalar for all cables or a list of m values; a cable entry may override
them. Validation raises :class:`DefinitionError` whose ``field`` is the dotted path of the
offending entry (``cables[3].exit_point``). What the loader accepts but finds suspicious at the
home pose (two cables crossing — a wrong pairing of exit and platform points —, a nearly
singular W, a home pose no tensions within the bounds can hold) is returned in
``Robot.warnings`` (:mod:`models.definition_checks`). Shape of a file::

    format: cdpr-robot          format_version: 1
    name: romp                  version: 1          kind: suspended | fully_constrained
    motion: spatial | point_mass | planar           (optional; dof 6 / 3 / 3, see models.robot)
    dof: 6                      provenance: "..."   (optional; alone, dof 3 means point_mass)
    units: {length: m, force: N, torque: N*m, mass: kg, modulus: Pa, area: m^2, angle: rad}
    cables:       [{exit_point: [x,y,z], anchor_point: [x,y,z],
                    pulley: {radius: 0.075, axis: [0,0,1]} | null, dead_length: 0.0}, ...]
    platform_points: [[x,y,z], ...]   (optional, m points in F_p, instead of anchor_point; cable
                    i takes point cables[i].platform_point_index (0-based, a permutation) or,
                    without indices, point i)
    gravity:      [gx, gy, gz]  (planar robots only; default [0, 0, -9.81] m/s^2)
    crossing_cables: [[i, j], ...]  (optional: cable index pairs crossed by design, not warned)
    cable_material: {young_modulus: 1.022e11, cross_section: 7.1675e-6,
                     linear_mass: 0.056,            (linear_mass [kg/m] optional, default 0)
                     diameter: 0.003 | [..m..]}      (optional; default 2 √(S/π))
    cable_model:  straight | catenary                (optional, default straight; catenary
                                                     needs linear_mass > 0, not planar)
    pretension:   474 | [..m..]                      (optional, default 0)
    tension_limits: {min: 100, max: 2667}
    drives: {winch_radius: 0.06, gear_ratio: 40, max_motor_torque: 4.0,
             coulomb_friction: [...], viscous_friction: [...]}
    platform: {mass: 366, com: [0,0,0], inertia: [[..],[..],[..]], box: [0.75,0.75,0.5],
               collision: {shape: hull | box | parts | none, ...}}   (optional; default hull)
    obstacles: [{name, shape: box | cylinder | sphere | mesh, ...}, ...]   (optional)
    interference: {end_exclusion: 0.01}             (optional) — models.collision
    reference_poses: {home: [x, y, z, φx, φy, φz]}
    frame: {min: [x,y,z], max: [x,y,z]}             (optional; default: box of the exit points)
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from api_schemas.limits import MAX_CABLES, MAX_INERTIA, MAX_MASS, MAX_NUMBER, MAX_POSITION
from models.collision import (
    END_EXCLUSION,
    inline_mesh_files,
    parse_end_exclusion,
    parse_obstacles,
    parse_platform_collision,
)
from models.definition_checks import (
    check_planar_geometry,
    check_planar_pose,
    home_pose_warnings,
    parse_crossings,
    weak_direction,
)
from models.errors import DefinitionError
from models.kinematics import cable_geometry, wrench_from_geometry
from models.robot import CABLE_MODELS, GRAVITY, MOTION_ROWS, Platform, Robot, _frozen

FORMAT = "cdpr-robot"
FORMAT_VERSION = 1
SI_UNITS = {
    "length": {"m"},
    "force": {"N"},
    "torque": {"N*m", "N·m", "Nm", "N m"},
    "mass": {"kg"},
    "modulus": {"Pa", "N/m^2"},
    "area": {"m^2", "m2", "m²"},
    "angle": {"rad"},
}


def load_definition(path: str | Path) -> Robot:
    """Read a JSON or YAML robot-definition file and validate it (mesh files of obstacles are
    read relative to its folder: :func:`load_definition_document`)."""
    return robot_from_dict(load_definition_document(path))


def load_definition_document(path: str | Path) -> Any:
    """The parsed definition file as plain data, every obstacle mesh ``file`` read (relative to
    the file's folder) and inlined as the vertices of its hull (``models.collision``): what a
    registry stores, so the robot version covers the obstacle geometry."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    data = load_document(text, fmt="yaml" if path.suffix in {".yaml", ".yml"} else "json")
    return inline_mesh_files(data, path.parent)


# Bounds on a definition document (every count is bounded: cables by MAX_CABLES of
# api_schemas/limits.py, the rest here): a definition is a few KB of plain data, these leave ample
# room.
MAX_DOCUMENT_NODES = 20_000  # scalars + containers, after expansion
MAX_DOCUMENT_DEPTH = 16
MAX_REFERENCE_POSES = 64
MAX_STRING_CHARS = 10_000
# Bounds on the magnitudes a definition stores (api_schemas/limits.py, as on the wire): coordinates
# (points, CoM, box, frame, pose positions) [m], masses [kg], inertia entries [kg·m²], and every
# other number.
MAX_COORDINATE = MAX_POSITION


def _strict_yaml_loader() -> Any:
    """A ``yaml.SafeLoader`` that refuses aliases and anchors (an alias bomb expands a 3 KB file
    into ~50 MB) and reads timestamps as plain strings (JSON has no dates)."""
    import yaml  # noqa: PLC0415 - optional or heavy, loaded on first use

    class StrictLoader(yaml.SafeLoader):
        def compose_node(self, parent: Any, index: Any) -> Any:
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                mark = event.start_mark
                raise DefinitionError(
                    f"YAML anchors and aliases are not accepted (line {mark.line + 1})",
                    field="<document>",
                )
            return super().compose_node(parent, index)

    StrictLoader.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    return StrictLoader


def check_document(data: Any) -> None:
    """Refuse a parsed document that is not plain JSON data (str keys; str, int, float, bool,
    null, lists, mappings) or exceeds the node, depth or string bounds; the field is named."""
    nodes = 0
    stack: list[tuple[Any, str, int]] = [(data, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        nodes += 1
        if nodes > MAX_DOCUMENT_NODES:
            raise DefinitionError(
                f"the document has more than {MAX_DOCUMENT_NODES} values", field="<document>"
            )
        if depth > MAX_DOCUMENT_DEPTH:
            raise DefinitionError(
                f"nested deeper than {MAX_DOCUMENT_DEPTH} levels", field=path or "<document>"
            )
        if isinstance(value, dict):
            for k, v in value.items():
                if not isinstance(k, str):
                    raise DefinitionError(
                        f"keys must be strings, got {type(k).__name__}", field=path or "<document>"
                    )
                stack.append((v, f"{path}.{k}" if path else k, depth + 1))
        elif isinstance(value, list):
            stack.extend((v, f"{path}[{i}]", depth + 1) for i, v in enumerate(value))
        elif isinstance(value, str):
            if len(value) > MAX_STRING_CHARS:
                raise DefinitionError(
                    f"strings are limited to {MAX_STRING_CHARS} characters",
                    field=path or "<document>",
                )
        elif value is not None and not isinstance(value, bool | int | float):
            raise DefinitionError(
                f"not a JSON value ({type(value).__name__}): quote it to make it a string",
                field=path or "<document>",
            )


def load_document(text: str, fmt: str = "json") -> Any:
    """Parse definition text (``fmt`` 'json' or 'yaml') into plain JSON data, bounded (no YAML
    aliases, dates as strings, :func:`check_document`)."""
    try:
        if fmt == "yaml":
            import yaml  # noqa: PLC0415 - optional or heavy, loaded on first use

            data = yaml.load(text, Loader=_strict_yaml_loader())  # noqa: S506 (a SafeLoader)
        else:
            data = json.loads(text)
    except DefinitionError:
        raise
    except Exception as exc:  # parse errors of either library
        raise DefinitionError(f"cannot parse {fmt}: {exc}", field="<document>") from exc
    check_document(data)
    return data


def parse_definition(text: str, fmt: str = "json") -> Robot:
    """Parse definition text (``fmt`` 'json' or 'yaml') into a validated :class:`Robot`."""
    return robot_from_dict(load_document(text, fmt))


def _require(d: dict[str, Any], key: str, path: str) -> Any:
    if key not in d:
        raise DefinitionError("required field is missing", field=f"{path}{key}")
    return d[key]


def _number(
    value: Any, fld: str, *, positive: bool = False, nonneg: bool = False, bound: float = MAX_NUMBER
) -> float:
    """A finite number with |x| ≤ ``bound`` (DefinitionError naming ``fld`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DefinitionError(f"expected a number, got {type(value).__name__}", field=fld)
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range
        raise DefinitionError(f"must be within ±{bound:g}", field=fld) from None
    if not math.isfinite(x):
        raise DefinitionError("must be finite", field=fld)
    if abs(x) > bound:
        raise DefinitionError(f"must be within ±{bound:g}, got {x:g}", field=fld)
    if positive and x <= 0:
        raise DefinitionError(f"must be > 0, got {x}", field=fld)
    if nonneg and x < 0:
        raise DefinitionError(f"must be >= 0, got {x}", field=fld)
    return x


def _vector(value: Any, n: int, fld: str, bound: float = MAX_COORDINATE) -> np.ndarray:
    """n numbers, each within ±``bound`` (default: a coordinate [m])."""
    if not isinstance(value, list | tuple) or len(value) != n:
        raise DefinitionError(f"expected a list of {n} numbers", field=fld)
    return np.array([_number(v, f"{fld}[{i}]", bound=bound) for i, v in enumerate(value)])


def _per_cable(
    value: Any, m: int, fld: str, *, positive: bool = False, nonneg: bool = False
) -> np.ndarray:
    """Scalar broadcast to m cables, or a list of m numbers."""
    if isinstance(value, list | tuple):
        if len(value) != m:
            raise DefinitionError(f"expected {m} values (one per cable), got {len(value)}", fld)
        return np.array(
            [
                _number(v, f"{fld}[{i}]", positive=positive, nonneg=nonneg)
                for i, v in enumerate(value)
            ]
        )
    return np.full(m, _number(value, fld, positive=positive, nonneg=nonneg))


def robot_from_dict(data: Any) -> Robot:
    """Validate a parsed definition (dict) and build the :class:`Robot`."""
    if not isinstance(data, dict):
        raise DefinitionError("a robot definition must be a mapping", field="<document>")
    check_document(data)
    if data.get("format", FORMAT) != FORMAT:
        raise DefinitionError(f"expected '{FORMAT}'", field="format")
    if data.get("format_version", FORMAT_VERSION) != FORMAT_VERSION:
        raise DefinitionError(
            f"unsupported format version, expected {FORMAT_VERSION}", "format_version"
        )
    units = data.get("units", {})
    if not isinstance(units, dict):
        raise DefinitionError("expected a mapping of quantity -> unit", field="units")
    for quantity, unit in units.items():
        if quantity not in SI_UNITS:
            raise DefinitionError(f"unknown quantity '{quantity}'", field=f"units.{quantity}")
        if unit not in SI_UNITS[quantity]:
            allowed = sorted(SI_UNITS[quantity])
            raise DefinitionError(f"only SI is accepted: one of {allowed}", f"units.{quantity}")

    name = _require(data, "name", "")
    if not isinstance(name, str) or not name.strip() or len(name) > 64:
        raise DefinitionError("expected a non-empty string of at most 64 characters", field="name")
    version = data.get("version", 1)
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise DefinitionError("expected an integer >= 1", field="version")
    kind = data.get("kind", "suspended")
    if kind not in {"suspended", "fully_constrained"}:
        raise DefinitionError("expected 'suspended' or 'fully_constrained'", field="kind")
    motion, dof = _motion(data)

    cables = _require(data, "cables", "")
    if not isinstance(cables, list):
        raise DefinitionError("expected a list of cables", field="cables")
    m = len(cables)
    if m < dof:
        raise DefinitionError(f"a {dof}-DoF robot needs at least {dof} cables, got {m}", "cables")
    if m > MAX_CABLES:
        raise DefinitionError(f"at most {MAX_CABLES} cables are supported, got {m}", field="cables")

    A = np.zeros((m, 3))
    B = _platform_points(data, cables)
    r_p = np.zeros(m)
    axis = np.tile([0.0, 0.0, 1.0], (m, 1))
    dead = np.zeros(m)
    for i, c in enumerate(cables):
        p = f"cables[{i}]."
        if not isinstance(c, dict):
            raise DefinitionError("expected a mapping", field=f"cables[{i}]")
        A[i] = _vector(_require(c, "exit_point", p), 3, p + "exit_point")
        dead[i] = _number(c.get("dead_length", 0.0), p + "dead_length", nonneg=True)
        pulley = c.get("pulley")
        if pulley is not None:
            if not isinstance(pulley, dict):
                raise DefinitionError("expected a mapping or null", field=p + "pulley")
            r_p[i] = _number(
                _require(pulley, "radius", p + "pulley."), p + "pulley.radius", nonneg=True
            )
            ax = _vector(pulley.get("axis", [0.0, 0.0, 1.0]), 3, p + "pulley.axis")
            norm = float(np.linalg.norm(ax))
            if norm < 1e-9:
                raise DefinitionError("axis must be a non-zero vector", field=p + "pulley.axis")
            axis[i] = ax / norm
    if motion == "point_mass" and np.any(B != 0):
        raise DefinitionError("a point-mass robot (dof 3) must have zero anchor points", "cables")
    if motion == "planar":
        check_planar_geometry(A, B, r_p, axis, "platform_points" in data)
    gravity = _gravity(data, motion)

    material = _require(data, "cable_material", "")
    if not isinstance(material, dict):
        raise DefinitionError("expected a mapping", field="cable_material")
    E = _per_cable(
        _require(material, "young_modulus", "cable_material."),
        m,
        "cable_material.young_modulus",
        positive=True,
    )
    S = _per_cable(
        _require(material, "cross_section", "cable_material."),
        m,
        "cable_material.cross_section",
        positive=True,
    )
    mu = _per_cable(material.get("linear_mass", 0.0), m, "cable_material.linear_mass", nonneg=True)
    cable_model = _cable_model(data, motion, mu)
    diameter = (
        _per_cable(material["diameter"], m, "cable_material.diameter", positive=True)
        if "diameter" in material
        else np.zeros(0)
    )
    t0 = _per_cable(data.get("pretension", 0.0), m, "pretension", nonneg=True)

    limits = _require(data, "tension_limits", "")
    if not isinstance(limits, dict):
        raise DefinitionError("expected a mapping with 'min' and 'max'", field="tension_limits")
    t_min = _per_cable(
        _require(limits, "min", "tension_limits."), m, "tension_limits.min", positive=True
    )
    t_max = _per_cable(
        _require(limits, "max", "tension_limits."), m, "tension_limits.max", positive=True
    )
    bad = np.flatnonzero(t_max <= t_min)
    if bad.size:
        raise DefinitionError(
            f"max must exceed min (cable {bad[0] + 1})", field="tension_limits.max"
        )

    drives = _require(data, "drives", "")
    if not isinstance(drives, dict):
        raise DefinitionError("expected a mapping", field="drives")
    r_w = _per_cable(
        _require(drives, "winch_radius", "drives."), m, "drives.winch_radius", positive=True
    )
    gear = _per_cable(
        _require(drives, "gear_ratio", "drives."), m, "drives.gear_ratio", positive=True
    )
    tau_max = _per_cable(
        drives.get("max_motor_torque", 1e9), m, "drives.max_motor_torque", positive=True
    )
    f_c = _per_cable(drives.get("coulomb_friction", 0.0), m, "drives.coulomb_friction", nonneg=True)
    f_v = _per_cable(drives.get("viscous_friction", 0.0), m, "drives.viscous_friction", nonneg=True)

    plat = _require(data, "platform", "")
    if not isinstance(plat, dict):
        raise DefinitionError("expected a mapping", field="platform")
    mass = _number(
        _require(plat, "mass", "platform."), "platform.mass", positive=True, bound=MAX_MASS
    )
    com = _vector(plat.get("com", [0.0, 0.0, 0.0]), 3, "platform.com")
    inertia_raw = plat.get("inertia")
    box = _vector(plat.get("box", list(np.abs(B).max(axis=0) + 1e-3)), 3, "platform.box")
    if np.any(box <= 0):
        raise DefinitionError("half-extents must be > 0", field="platform.box")
    if inertia_raw is None:  # uniform box of half-extents `box`
        a, b, c = 2 * box
        inertia = mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    else:
        if not isinstance(inertia_raw, list) or len(inertia_raw) != 3:
            raise DefinitionError("expected a 3x3 matrix", field="platform.inertia")
        inertia = np.array(
            [
                _vector(row, 3, f"platform.inertia[{k}]", MAX_INERTIA)
                for k, row in enumerate(inertia_raw)
            ]
        )
        if not np.allclose(inertia, inertia.T, atol=1e-9 * max(1.0, np.abs(inertia).max())):
            raise DefinitionError("must be symmetric", field="platform.inertia")
        if dof == 6 and np.linalg.eigvalsh(inertia).min() <= 0:
            raise DefinitionError("must be positive definite", field="platform.inertia")
        if motion == "planar" and inertia[2, 2] <= 0:
            raise DefinitionError(
                "a planar platform turns about z: I_zz must be > 0", field="platform.inertia"
            )

    poses: dict[str, np.ndarray] = {}
    raw_poses = data.get("reference_poses", {})
    if not isinstance(raw_poses, dict):
        raise DefinitionError("expected a mapping name -> pose", field="reference_poses")
    if len(raw_poses) > MAX_REFERENCE_POSES:
        raise DefinitionError(
            f"at most {MAX_REFERENCE_POSES} reference poses, got {len(raw_poses)}",
            field="reference_poses",
        )
    for key, pose in raw_poses.items():
        poses[str(key)] = _frozen(_vector(pose, 6, f"reference_poses.{key}"))
        if motion == "planar":
            check_planar_pose(poses[str(key)], float(A[0, 2]), f"reference_poses.{key}")

    frame = data.get("frame")
    if frame is None:
        frame_box = np.stack([A.min(axis=0), A.max(axis=0)])
    else:
        if not isinstance(frame, dict):
            raise DefinitionError("expected a mapping with 'min' and 'max'", field="frame")
        frame_box = np.stack(
            [
                _vector(_require(frame, "min", "frame."), 3, "frame.min"),
                _vector(_require(frame, "max", "frame."), 3, "frame.max"),
            ]
        )
        flat_ok = np.array([False, False, motion != "spatial"])  # a 3-DoF robot's frame may
        if np.any((frame_box[1] < frame_box[0]) | ((frame_box[1] == frame_box[0]) & ~flat_ok)):
            raise DefinitionError(
                "max must exceed min on every axis (a point-mass or planar "
                "robot's may be flat in z)",
                field="frame.max",
            )

    _check_geometry(A, B, motion)
    shape_kind, parts = parse_platform_collision(plat.get("collision"), B, box)
    if shape_kind == "hull" and (motion == "point_mass" or not np.any(B)):
        shape_kind, parts = "none", ()
    robot = Robot(
        name=name.strip(),
        version=version,
        kind=kind,
        dof=dof,
        exit_points=_frozen(A),
        anchor_points=_frozen(B),
        pulley_radius=_frozen(r_p),
        pulley_axis=_frozen(axis),
        dead_lengths=_frozen(dead),
        young_modulus=_frozen(E),
        cross_section=_frozen(S),
        pretension=_frozen(t0),
        t_min=_frozen(t_min),
        t_max=_frozen(t_max),
        winch_radius=_frozen(r_w),
        gear_ratio=_frozen(gear),
        max_motor_torque=_frozen(tau_max),
        coulomb_friction=_frozen(f_c),
        viscous_friction=_frozen(f_v),
        platform=Platform(mass=mass, com=_frozen(com), inertia=_frozen(inertia), box=_frozen(box)),
        reference_poses=poses,
        frame_box=_frozen(frame_box),
        provenance=str(data.get("provenance", "")),
        motion=motion,
        gravity=_frozen(gravity),
        crossing_cables=parse_crossings(data.get("crossing_cables", []), m),
        cable_model=cable_model,
        linear_mass=_frozen(mu),
        cable_diameter=_frozen(diameter),
        platform_parts=parts,
        platform_shape=shape_kind,
        obstacles=parse_obstacles(data.get("obstacles")),
        end_exclusion=parse_end_exclusion(data.get("interference")),
    )
    _check_home_rank(robot)
    return replace(robot, warnings=home_pose_warnings(robot))


def _motion(data: dict[str, Any]) -> tuple[str, int]:
    """(motion, dof) from the optional ``motion`` and ``dof`` fields (dof 3 alone: point mass,
    as before ``motion`` existed; both given must agree)."""
    dof = data.get("dof")
    if dof is not None and (isinstance(dof, bool) or dof not in {3, 6}):
        raise DefinitionError(
            "expected 6 (spatial rigid platform) or 3 (point mass, planar)", field="dof"
        )
    motion = data.get("motion")
    if motion is None:
        motion = "point_mass" if dof == 3 else "spatial"
    elif motion not in MOTION_ROWS:
        raise DefinitionError(f"expected one of {sorted(MOTION_ROWS)}", field="motion")
    n = len(MOTION_ROWS[motion])
    if dof is not None and dof != n:
        raise DefinitionError(f"a '{motion}' robot has dof {n}, got {dof}", field="dof")
    return motion, n


def _cable_model(data: dict[str, Any], motion: str, linear_mass: np.ndarray) -> str:
    """The ``cable_model`` field: "straight" (default) or "catenary"; a catenary robot needs
    every cable's ``cable_material.linear_mass`` > 0 and is not planar (its gravity is not
    in the cables' plane of sag)."""
    model = data.get("cable_model", "straight")
    if model not in CABLE_MODELS:
        raise DefinitionError(f"expected one of {list(CABLE_MODELS)}", field="cable_model")
    if model == "catenary":
        if motion == "planar":
            raise DefinitionError(
                "the catenary model is for robots whose cables hang in "
                "gravity (spatial or point mass), not planar ones",
                field="cable_model",
            )
        zero = np.flatnonzero(linear_mass <= 0)
        if zero.size:
            raise DefinitionError(
                f"the catenary model needs a linear mass > 0 [kg/m] for "
                f"every cable (cable {zero[0] + 1} has 0)",
                field="cable_material.linear_mass",
            )
    return str(model)


def _gravity(data: dict[str, Any], motion: str) -> np.ndarray:
    """The gravity vector (3,) [m/s²]: a planar robot may set it (default along −z: no in-plane
    load); every other robot has g = 9.81 m/s² along −z_b (design §3)."""
    if "gravity" not in data:
        return np.array([0.0, 0.0, -GRAVITY])
    if motion != "planar":
        raise DefinitionError(
            "only a planar robot sets gravity (the others have 9.81 m/s² "
            "along -z of the base frame)",
            field="gravity",
        )
    g = _vector(data["gravity"], 3, "gravity")
    if float(np.linalg.norm(g)) > 100.0:
        raise DefinitionError("expected an acceleration of at most 100 m/s^2", field="gravity")
    return g


def _platform_points(data: dict[str, Any], cables: list[Any]) -> np.ndarray:
    """Anchor points B (m, 3) in F_p: per cable (``anchor_point``), or from the top-level
    ``platform_points`` list paired by ``cables[i].platform_point_index`` (a permutation of
    0..m−1; without indices cable i takes point i)."""
    m = len(cables)
    listed = data.get("platform_points")
    for i, c in enumerate(cables):
        if not isinstance(c, dict):
            raise DefinitionError("expected a mapping", field=f"cables[{i}]")
        if listed is not None and "anchor_point" in c:
            raise DefinitionError(
                "give either the top-level platform_points (paired by "
                "platform_point_index) or a per-cable anchor_point, not both",
                field=f"cables[{i}].anchor_point",
            )
        if listed is None and "platform_point_index" in c:
            raise DefinitionError(
                "names a point of the top-level platform_points list, which is missing",
                field=f"cables[{i}].platform_point_index",
            )
    if listed is None:
        return np.array(
            [
                _vector(c.get("anchor_point", [0.0, 0.0, 0.0]), 3, f"cables[{i}].anchor_point")
                for i, c in enumerate(cables)
            ]
        )
    if not isinstance(listed, list) or len(listed) != m:
        raise DefinitionError(
            f"expected a list of {m} points (one per cable)", field="platform_points"
        )
    points = np.array([_vector(v, 3, f"platform_points[{k}]") for k, v in enumerate(listed)])
    indexed = ["platform_point_index" in c for c in cables]
    if not any(indexed):
        return points
    owner: dict[int, int] = {}
    for i, c in enumerate(cables):
        fld = f"cables[{i}].platform_point_index"
        if not indexed[i]:
            raise DefinitionError("required once any cable names its platform point", field=fld)
        k = c["platform_point_index"]
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < m:
            raise DefinitionError(f"expected an index 0..{m - 1} into platform_points", field=fld)
        if k in owner:
            raise DefinitionError(
                f"platform point {k} is already used by cable {owner[k] + 1} "
                "(the pairing must be a permutation)",
                field=fld,
            )
        owner[k] = i
    return points[[c["platform_point_index"] for c in cables]]


def _check_geometry(A: np.ndarray, B: np.ndarray, motion: str) -> None:
    m = A.shape[0]
    for i in range(m):
        for j in range(i + 1, m):
            if np.linalg.norm(A[i] - A[j]) < 1e-6 and (
                motion == "point_mass" or np.linalg.norm(B[i] - B[j]) < 1e-6
            ):
                raise DefinitionError(
                    f"cables {i + 1} and {j + 1} coincide", field=f"cables[{j}].exit_point"
                )


def _check_home_rank(robot: Robot) -> None:

    pose = robot.home_pose
    geom = cable_geometry(robot, pose, model="I")
    if np.any(geom.lengths < 1e-6):
        raise DefinitionError("a cable has zero length at the home pose", field="reference_poses")
    W = robot.rows_of(wrench_from_geometry(geom), axis=-2)
    if not np.all(np.isfinite(W)):
        raise DefinitionError("the wrench matrix is not finite at the home pose", "reference_poses")
    U, s, _ = np.linalg.svd(W)
    if s[-1] < 1e-9 * max(s[0], 1.0):
        raise DefinitionError(
            f"the wrench matrix is rank-deficient at the home pose {list(np.round(pose, 4))} "
            f"(singular values {np.array2string(s, precision=3)}; no cable produces the wrench "
            f"{weak_direction(U[:, -1], robot.wrench_rows)}: a wrong pairing of exit and "
            "platform points?)",
            field="reference_poses",
        )


def robot_to_dict(robot: Robot) -> dict[str, Any]:
    """Serialise a robot to a definition mapping (round-trips through :func:`robot_from_dict`)."""

    def lst(a: np.ndarray) -> Any:
        return np.asarray(a).tolist()

    cables = []
    for i in range(robot.m):
        c: dict[str, Any] = {
            "exit_point": lst(robot.exit_points[i]),
            "anchor_point": lst(robot.anchor_points[i]),
            "dead_length": float(robot.dead_lengths[i]),
        }
        c["pulley"] = (
            {"radius": float(robot.pulley_radius[i]), "axis": lst(robot.pulley_axis[i])}
            if robot.pulley_radius[i] > 0
            else None
        )
        cables.append(c)
    p = robot.platform
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": robot.name,
        "version": robot.version,
        "kind": robot.kind,
        "motion": robot.motion,
        "dof": robot.dof,
        "provenance": robot.provenance,
        "units": {
            "length": "m",
            "force": "N",
            "torque": "N*m",
            "mass": "kg",
            "modulus": "Pa",
            "area": "m^2",
            "angle": "rad",
        },
        "cables": cables,
        "cable_material": {
            "young_modulus": lst(robot.young_modulus),
            "cross_section": lst(robot.cross_section),
            **({"linear_mass": lst(robot.linear_mass)} if np.any(robot.linear_mass) else {}),
            **(
                {"diameter": lst(robot.cable_diameter)}
                if robot.cable_diameter.size == robot.m
                else {}
            ),
        },
        **({"cable_model": robot.cable_model} if robot.sags else {}),
        "pretension": lst(robot.pretension),
        "tension_limits": {"min": lst(robot.t_min), "max": lst(robot.t_max)},
        "drives": {
            "winch_radius": lst(robot.winch_radius),
            "gear_ratio": lst(robot.gear_ratio),
            "max_motor_torque": lst(robot.max_motor_torque),
            "coulomb_friction": lst(robot.coulomb_friction),
            "viscous_friction": lst(robot.viscous_friction),
        },
        "platform": {
            "mass": p.mass,
            "com": lst(p.com),
            "inertia": lst(p.inertia),
            "box": lst(p.box),
            **_collision_dict(robot),
        },
        "reference_poses": {k: lst(v) for k, v in robot.reference_poses.items()},
        "frame": {"min": lst(robot.frame_box[0]), "max": lst(robot.frame_box[1])},
        **({"gravity": lst(robot.gravity)} if robot.planar else {}),
        **(
            {"crossing_cables": [list(p) for p in robot.crossing_cables]}
            if robot.crossing_cables
            else {}
        ),
        **({"obstacles": [dict(o.spec) for o in robot.obstacles]} if robot.obstacles else {}),
        **(
            {"interference": {"end_exclusion": robot.end_exclusion}}
            if robot.end_exclusion != END_EXCLUSION
            else {}
        ),
    }


def _collision_dict(robot: Robot) -> dict[str, Any]:
    """``platform.collision`` of a robot (nothing for the default hull)."""
    if robot.platform_shape == "hull":
        return {}
    if robot.platform_shape == "none":
        return {"collision": {"shape": "none"}} if np.any(robot.anchor_points) else {}
    return {
        "collision": {
            "shape": "parts",
            "parts": [part.vertices.tolist() for part in robot.collision_parts],
        }
    }
