"""The robot as data: a frozen, validated description of a CDPR.

All per-cable quantities are arrays over the m cables so the models stay vectorised.
Units: SI throughout (m, N, N·m, kg, kg·m², Pa, m²).

``motion`` says which of the platform's six twist components the cables control, and so which
rows of the 6-row wrench matrix [u_i ; (R b_i) × u_i] a robot uses (:attr:`Robot.wrench_rows`,
the one place this rule lives; W, wrenches, twists, stiffness blocks are all selected by it):

    motion        dof  rows of W (= twist/pose coordinates)   platform
    "spatial"      6   0..5  fx fy fz mx my mz                 rigid body in space
    "point_mass"   3   0 1 2 fx fy fz                          a point (anchor points zero)
    "planar"       3   0 1 5 fx fy mz                          rigid body in the plane z = z0

A planar robot moves in the horizontal plane z = z0 of its exit points (:attr:`plane_height`)
with φx = φy = 0: its poses are the 6-vectors [x, y, z0, 0, 0, θ], its anchor points lie in
the platform's plane (b_z = 0), and the out-of-plane wrench (fz, mx, my) is carried by the
plane's support, not by the cables. Its ``gravity`` vector is configurable (default along −z:
no in-plane load; a vertical planar robot drawn in x–y sets e.g. [0, −9.81, 0]); every other
robot has gravity along −z_b (design §3). Suspended robots (all exit points above the platform,
gravity as the extra "cable") and fully constrained robots are both described by the same
data: ``kind`` only informs defaults and reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Literal

import numpy as np
import numpy.typing as npt

from models.collision import END_EXCLUSION, ConvexShape, Obstacle, default_diameters, hull_vertices

Array = npt.NDArray[np.float64]

GRAVITY = 9.81  # [m/s²], along −z_b

#: the cable models a definition may name (class doc of :class:`Robot`)
CABLE_MODELS = ("straight", "catenary")

#: motion -> rows of the 6-row wrench matrix (and twist / pose coordinates) the cables control
MOTION_ROWS: dict[str, tuple[int, ...]] = {
    "spatial": (0, 1, 2, 3, 4, 5),
    "point_mass": (0, 1, 2),
    "planar": (0, 1, 5),
}
#: motion -> readable names of those coordinates (messages, docs)
MOTION_AXES: dict[str, tuple[str, ...]] = {
    "spatial": ("x", "y", "z", "φx", "φy", "φz"),
    "point_mass": ("x", "y", "z"),
    "planar": ("x", "y", "θ (φz)"),
}


def _frozen(a: npt.ArrayLike) -> Array:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Platform:
    """Rigid platform: mass [kg], CoM s_p in F_p (3,) [m], inertia about the CoM in F_p (3, 3).

    Inertia in [kg·m²]; ``box`` holds the half-extents of the platform box in F_p [m].
    """

    mass: float
    com: Array
    inertia: Array
    box: Array  # (3,) half-extents of the platform box in F_p [m] (bounds for CoM estimation)

    def with_mass(self, mass: float, com: npt.ArrayLike | None = None) -> Platform:
        """Same platform carrying a different total mass (inertia scaled) and optional CoM."""
        scale = mass / self.mass if self.mass > 0 else 1.0
        return Platform(
            mass=float(mass),
            com=_frozen(self.com if com is None else com),
            inertia=_frozen(self.inertia * scale),
            box=self.box,
        )


@dataclass(frozen=True, eq=False)
class Robot:
    """A cable-driven parallel robot with m cables.

    Geometry (base frame F_b / platform frame F_p):
        exit_points (m, 3)   A_i in F_b [m] (swivel pulley: on its axis, level with the sheave axis)
        anchor_points (m, 3) B_i in F_p [m]
        pulley_radius (m,)   sheave radius r_p [m]; 0 = point exit (model II equals model I there)
        pulley_axis (m, 3)   unit vector along the swivel axis, the direction the cable travels when
                             it arrives at A_i from the winch (ROMP: [0, 0, 1], arriving from below)
        dead_lengths (m,)    cable length winch -> A_i [m] (counts for elasticity only)
    Cables: young_modulus (m,) [Pa], cross_section (m,) [m²], pretension (m,) t_0 [N].
    Tension limits: t_min (m,), t_max (m,) [N], 0 < t_min < t_max.
    Cable model: ``cable_model`` "straight" (massless, straight: rigid for the kinematics,
        linear elastic in models.elastostatics / models.stiffness) or "catenary" (sagging
        elastic cables of linear mass ``linear_mass`` (m,) [kg/m], models.catenary; the
        straight model is its limit μ → 0).
    Drives: winch_radius (m,) [m], gear_ratio (m,) [-], max_motor_torque (m,) [N·m, motor side],
        coulomb_friction (m,) [N·m], viscous_friction (m,) [N·m·s/rad] (Model A, App. B,
        motor side).
    """

    name: str
    version: int
    kind: str  # "suspended" | "fully_constrained"
    dof: int  # 6 (spatial rigid platform) or 3 (point mass, planar); = len(wrench_rows)
    exit_points: Array
    anchor_points: Array
    pulley_radius: Array
    pulley_axis: Array
    dead_lengths: Array
    young_modulus: Array
    cross_section: Array
    pretension: Array
    t_min: Array
    t_max: Array
    winch_radius: Array
    gear_ratio: Array
    max_motor_torque: Array
    coulomb_friction: Array
    viscous_friction: Array
    platform: Platform
    reference_poses: dict[str, Array] = field(default_factory=dict)
    frame_box: Array = field(default_factory=lambda: _frozen(np.zeros((2, 3))))  # [[min],[max]] [m]
    provenance: str = ""
    motion: str = "spatial"  # "spatial" | "point_mass" | "planar" (module doc); with dof 3
    # the default means "point_mass" (as before this field existed)
    gravity: Array = field(default_factory=lambda: _frozen([0.0, 0.0, -GRAVITY]))  # (3,) [m/s²]
    #: cable index pairs (i < j, 0-based) the definition declares crossed by design
    crossing_cables: tuple[tuple[int, int], ...] = ()
    #: what the definition loader noticed but accepted (crossing cables at home, ...)
    warnings: tuple[str, ...] = ()
    #: "straight" | "catenary" (class doc)
    cable_model: str = "straight"
    #: μ (m,) [kg/m], linear mass of the cables (empty: zero for every cable)
    linear_mass: Array = field(default_factory=lambda: _frozen(np.zeros(0)))
    #: collision geometry (models.collision): cable diameters (m,) [m] (empty: 2 √(S/π)), the
    #: platform's convex parts in F_p (None: the hull of the anchor points), the platform
    #: shape's kind, the cell's obstacles in F_b and the end-exclusion length [m]
    cable_diameter: Array = field(default_factory=lambda: _frozen(np.zeros(0)))
    platform_parts: tuple[ConvexShape, ...] | None = None
    platform_shape: str = "hull"
    obstacles: tuple[Obstacle, ...] = ()
    end_exclusion: float = END_EXCLUSION

    def __post_init__(self) -> None:
        if self.motion == "spatial" and self.dof == 3:  # dof 3 alone meant a point mass
            object.__setattr__(self, "motion", "point_mass")
        rows = MOTION_ROWS.get(self.motion)
        if rows is None:
            raise ValueError(
                f"unknown motion '{self.motion}', expected one of {sorted(MOTION_ROWS)}"
            )
        if self.dof != len(rows):
            raise ValueError(f"a '{self.motion}' robot has dof {len(rows)}, got {self.dof}")
        if self.cable_model not in CABLE_MODELS:
            raise ValueError(
                f"unknown cable model '{self.cable_model}', expected one of {list(CABLE_MODELS)}"
            )
        if self.linear_mass.shape != (self.m,):
            object.__setattr__(
                self,
                "linear_mass",
                _frozen(np.zeros(self.m) if self.linear_mass.size == 0 else self.linear_mass),
            )

    @property
    def sags(self) -> bool:
        """True when the robot's cables are catenaries (``cable_model`` "catenary")."""
        return self.cable_model == "catenary"

    @property
    def cable_weight(self) -> Array:
        """w = μ |g| (m,) [N/m]: the cables' weight per unstrained length."""
        return self.linear_mass * float(np.linalg.norm(self.gravity))

    @cached_property
    def wrench_rows(self) -> npt.NDArray[np.intp]:
        """Rows of the 6-row W (and components of wrenches, twists, poses) the cables control,
        (dof,) read-only index array: ``W6[robot.wrench_rows]`` is this robot's W (module doc)."""
        rows = np.array(MOTION_ROWS[self.motion], dtype=np.intp)
        rows.setflags(write=False)
        return rows

    def rows_of(self, a: npt.ArrayLike, axis: int = -1) -> Array:
        """``a`` restricted to :attr:`wrench_rows` along ``axis`` (e.g. a wrench (..., 6) with
        axis −1, a batch of W (N, 6, m) with axis −2), as a C-contiguous float array; ``a``
        itself for a spatial robot, which keeps all six. (Indexing ``a[:, rows]`` would give a
        Fortran-ordered copy that makes the batched linear algebra after it ~30 % slower.)"""
        arr = np.asarray(a, dtype=float)
        if self.dof == 6:
            return arr
        return np.take(arr, self.wrench_rows, axis=axis)

    @property
    def planar(self) -> bool:
        """True for a planar robot (x, y, θ in the plane z = :attr:`plane_height`)."""
        return self.motion == "planar"

    @property
    def plane_height(self) -> float:
        """z0 [m] of a planar robot's motion plane (its exit points' common height); the
        mean exit-point height for other robots."""
        return float(np.mean(self.exit_points[:, 2])) if self.exit_points.size else 0.0

    @property
    def m(self) -> int:
        """Number of cables."""
        return int(self.exit_points.shape[0])

    @property
    def redundancy(self) -> int:
        """Degree of redundancy r = m − dof."""
        return self.m - self.dof

    @cached_property
    def exit_extent(self) -> float:
        """max |coordinate| of the exit points [m] (sets the rounding scale of the geometry)."""
        return float(np.max(np.abs(self.exit_points))) if self.exit_points.size else 0.0

    @cached_property
    def cable_diameters(self) -> Array:
        """Cable diameters (m,) [m]: the definition's, else 2 √(S/π) from the cross-section."""
        if self.cable_diameter.size == self.m:
            return self.cable_diameter
        return _frozen(default_diameters(self.cross_section))

    @cached_property
    def collision_parts(self) -> tuple[ConvexShape, ...]:
        """The platform's convex parts in F_p: the definition's, else the convex hull of the
        anchor points (none for a point mass, whose anchors all sit at the origin)."""
        if self.platform_parts is not None:
            return self.platform_parts
        if self.motion == "point_mass" or not np.any(self.anchor_points):
            return ()
        return (ConvexShape(_frozen(hull_vertices(self.anchor_points, "platform.collision"))),)

    @cached_property
    def has_pulleys(self) -> bool:
        """Some cable has a swivel pulley (a sheave radius > 0)."""
        return bool(np.any(self.pulley_radius > 0))

    @property
    def own_model(self) -> Literal["I", "II"]:
        """The geometric model this robot's definition calls for: II (swivel pulleys) when a
        cable has a sheave radius, else I (point exits). Every surface uses it by default."""
        return "II" if self.has_pulleys else "I"

    @property
    def stiffness_coefficients(self) -> Array:
        """E S per cable (m,) [N]; cable stiffness is E S / l_total."""
        return self.young_modulus * self.cross_section

    @property
    def home_pose(self) -> Array:
        """The 'home' reference pose, else the first reference pose, else the frame centre
        (for a planar robot: on its plane)."""
        if "home" in self.reference_poses:
            return self.reference_poses["home"]
        if self.reference_poses:
            return next(iter(self.reference_poses.values()))
        centre = self.frame_box.mean(axis=0)
        if self.motion == "planar":
            centre[2] = self.plane_height
        return _frozen(np.concatenate([centre, np.zeros(3)]))

    def with_platform(self, platform: Platform) -> Robot:
        """Copy with another platform (e.g. with payload)."""
        return _replace(self, platform=platform)

    def without_cable(self, k: int) -> Robot:
        """Copy with cable k (0-based) removed (cable failure)."""
        if not 0 <= k < self.m:
            raise IndexError(f"cable index {k} out of range 0..{self.m - 1}")
        keep = np.arange(self.m) != k
        changes: dict[str, object] = {}
        for name in PER_CABLE_FIELDS:
            changes[name] = _frozen(getattr(self, name)[keep])
        if self.cable_diameter.size == self.m:
            changes["cable_diameter"] = _frozen(self.cable_diameter[keep])
        changes["platform_parts"] = self.collision_parts  # the platform itself is unchanged
        changes["crossing_cables"] = tuple(
            (i - (i > k), j - (j > k)) for i, j in self.crossing_cables if k not in (i, j)
        )
        return _replace(self, name=f"{self.name}-without-{k + 1}", **changes)

    def with_tension_limits(self, t_min: npt.ArrayLike, t_max: npt.ArrayLike) -> Robot:
        """Copy with other tension bounds (scalars broadcast to all cables)."""
        return _replace(
            self,
            t_min=_frozen(np.broadcast_to(np.asarray(t_min, float), (self.m,))),
            t_max=_frozen(np.broadcast_to(np.asarray(t_max, float), (self.m,))),
        )


PER_CABLE_FIELDS = (
    "exit_points",
    "anchor_points",
    "pulley_radius",
    "pulley_axis",
    "dead_lengths",
    "young_modulus",
    "cross_section",
    "pretension",
    "t_min",
    "t_max",
    "winch_radius",
    "gear_ratio",
    "max_motor_torque",
    "coulomb_friction",
    "viscous_friction",
    "linear_mass",
)


def _replace(robot: Robot, **changes: object) -> Robot:

    return replace(robot, **changes)  # type: ignore[arg-type]


__all__ = [
    "CABLE_MODELS",
    "GRAVITY",
    "MOTION_AXES",
    "MOTION_ROWS",
    "PER_CABLE_FIELDS",
    "Platform",
    "Robot",
]
