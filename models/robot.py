"""The robot as data: a frozen, validated description of a CDPR.

All per-cable quantities are arrays over the m cables so the models stay vectorised.
Units: SI throughout (m, N, N·m, kg, kg·m², Pa, m²).

A robot with ``dof == 6`` has a rigid platform (W is 6×m); ``dof == 3`` is a point-mass
robot (Skycam-like; anchor points must be zero, W is 3×m). Suspended robots (all exit points
above the platform, gravity as the extra "cable") and fully constrained robots are both
described by the same data: ``kind`` only informs defaults and reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

GRAVITY = 9.81  # [m/s²], along −z_b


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
    Drives: winch_radius (m,) [m], gear_ratio (m,) [-], max_motor_torque (m,) [N·m, motor side],
        coulomb_friction (m,) [N·m], viscous_friction (m,) [N·m·s/rad] (Model A, App. B,
        motor side).
    """

    name: str
    version: int
    kind: str  # "suspended" | "fully_constrained"
    dof: int  # 6 (rigid platform) or 3 (point mass)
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

    @property
    def has_pulleys(self) -> bool:
        return bool(np.any(self.pulley_radius > 0))

    @property
    def stiffness_coefficients(self) -> Array:
        """E S per cable (m,) [N]; cable stiffness is E S / l_total."""
        return self.young_modulus * self.cross_section

    @property
    def home_pose(self) -> Array:
        """The 'home' reference pose, else the first reference pose, else the frame centre."""
        if "home" in self.reference_poses:
            return self.reference_poses["home"]
        if self.reference_poses:
            return next(iter(self.reference_poses.values()))
        centre = self.frame_box.mean(axis=0)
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
)


def _replace(robot: Robot, **changes: object) -> Robot:
    from dataclasses import replace

    return replace(robot, **changes)  # type: ignore[arg-type]


__all__ = ["GRAVITY", "PER_CABLE_FIELDS", "Platform", "Robot"]
