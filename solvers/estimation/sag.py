"""Measured tensions of sagging cables: the catenary each one is, and the wrench it exerts.

With catenary cables (``cable_model: catenary``, ``docs/catenary.md``) a measured tension
does not give the force on the platform directly: the cable pulls its anchor B with
F_B = H e_h + V_B e_z along the tangent at B, and a winch or a force sensor at the exit A
reads the exit tension τ_A = √(H² + V_A²), V_A = V_B + w L, which exceeds the anchor tension
τ_B by about the weight of the cable's rise (τ_A − τ_B = w z exactly for an inextensible
cable, z the rise of A above B). Each cable's measured tension and its chord (pose and exit
point) fix its catenary:

* measured at the anchor (``tension_at="anchor"``): :func:`models.catenary.solve_from_tension`;
* measured at the exit (``tension_at="exit"``, what winches and exit sensors read): Newton on
  τ_B with τ_A(τ_B) = τ_A,measured, from τ_B = τ_A − w z; each step one
  ``solve_from_tension`` of every cable of every sample at once.

The derivative of the anchor force with respect to the measured tension (what the noise of a
measurement does to the wrench) follows from the implicit-function theorem. At a fixed chord
the catenaries form a one-parameter family in q = (H, V_B, L) on which

    x(q) = span,  z(q) = height,   ∂(x, z)/∂(H, V_B) = the flexibility F,
    ∂x/∂L = H / E S + H / τ_A,     ∂z/∂L = V_A / E S + V_A / τ_A

(the exit end's strained tangent); the family's tangent is n = r₀ × r₁ with r₀, r₁ the rows of
[F | ∂(x, z)/∂L], and along it dτ = ∇τ · n (∇τ_A = (H, V_A, w V_A) / τ_A,
∇τ_B = (H, V_B, 0) / τ_B), so d(H, V_B)/dτ_measured = n[:2] / (∇τ_measured · n). The straight
cable is the limit w → 0: F_B = τ u along the chord and its derivative u, the columns of W.

Everything here is per sample (N poses) and per cable (m); forces in F_b [N], moments about
the platform origin P [N·m].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from models.catenary import cable_planes, flexibility, solve_from_tension
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, cable_geometry
from models.robot import Robot

Array = npt.NDArray[np.float64]

#: where a measured tension is taken: at the exit point (winch, exit force sensor) or at the
#: platform anchor (a load cell on the platform)
TENSION_AT = ("exit", "anchor")
#: Newton on τ_B stops when |τ_A(τ_B) − τ_A,measured| ≤ this × τ_A,measured [-]
EXIT_TOL = 1e-13
#: bound on those Newton steps (each one m N catenaries)
EXIT_ITERATIONS = 30


def check_tension_at(value: str) -> str:
    """``value`` when it is one of :data:`TENSION_AT`, else InvalidInputError naming
    ``tension_at``."""
    if value not in TENSION_AT:
        raise InvalidInputError(
            f"unknown tension_at '{value}', expected one of {list(TENSION_AT)}", "tension_at"
        )
    return value


@dataclass(frozen=True, eq=False)
class MeasuredCables:
    """The catenaries of N samples of m measured cables.

    wrench (N, 6): Σ_i [F_B,i ; (R b_i) × F_B,i], what the cables exert on the platform [N, N·m];
    jacobian (N, 6, m): ∂wrench / ∂t_measured (column i: cable i's anchor force and moment per
    newton of its measured tension) [-, m]; for straight cables this is W;
    anchor_tensions, exit_tensions (N, m) [N]; horizontal, vertical_anchor (N, m) [N]: H and
    V_B; unstrained_lengths (N, m) [m] of the catenary part (exit point → anchor);
    wrap_lengths (N, m) [m] on the sheaves (model II; 0 for model I); chord_tangent_angle
    (N, m) [rad]; iterations: Newton steps on τ_B (0 for the anchor).
    """

    wrench: Array
    jacobian: Array
    anchor_tensions: Array
    exit_tensions: Array
    horizontal: Array
    vertical_anchor: Array
    unstrained_lengths: Array
    wrap_lengths: Array
    chord_tangent_angle: Array
    iterations: int

    def paid_out(self, robot: Robot) -> Array:
        """Unstrained lengths (N, m) [m] from the winch: the catenary, plus the sheave wrap
        and the dead length straight at the exit tension
        (:attr:`models.catenary.CableCatenaries.unstrained_lengths`)."""
        straight = (self.wrap_lengths + robot.dead_lengths) / (
            1.0 + self.exit_tensions / robot.stiffness_coefficients
        )
        out: Array = self.unstrained_lengths + straight
        return out


@lru_cache(maxsize=32)
def straight_twin(robot: Robot) -> Robot:
    """The same robot with straight cables (same geometry, material and bounds), one per
    robot object (so what is built per robot, such as a calibration's CasADi Function, is
    built once)."""
    return dataclasses.replace(robot, cable_model="straight")


def _planes(robot: Robot, X: Array, model: GeometricModel) -> tuple[Array, ...]:
    """Each cable's vertical plane at N poses, vectorised (as :func:`models.catenary.
    cable_planes` per pose): span, height, weight, E S, wrap (N, m); e_h (N, m, 3); e_z (3,);
    anchors R b_i (N, m, 3)."""
    if robot.planar or np.any(robot.linear_mass <= 0):  # models.catenary's own checks
        cable_planes(robot, X[0], model)  # raises, naming the field
    geom = cable_geometry(robot, X, model)
    g = np.asarray(robot.gravity, dtype=float)
    e_z = -g / float(np.linalg.norm(g))
    d = geom.exit_points - (X[:, None, :3] + geom.anchors)
    height = d @ e_z
    d_h = d - height[..., None] * e_z
    span = np.linalg.norm(d_h, axis=-1)
    fallback = np.cross(e_z, [1.0, 0.0, 0.0] if abs(e_z[0]) < 0.9 else [0.0, 1.0, 0.0])
    fallback /= np.linalg.norm(fallback)
    ok = span > 1e-12 * (np.abs(height) + 1.0)
    e_h = np.where(ok[..., None], d_h / np.where(ok, span, 1.0)[..., None], fallback)
    span = np.maximum(span, 1e-9 * np.hypot(span, height) + 1e-12)
    shape = span.shape
    w = np.broadcast_to(robot.cable_weight, shape).copy()
    EA = np.broadcast_to(robot.stiffness_coefficients, shape).copy()
    wrap = np.broadcast_to(geom.wrap_lengths, shape).copy()
    return span, height, w, EA, wrap, e_h, e_z, np.asarray(geom.anchors)


def family_tangent(H: Array, VB: Array, L: Array, w: Array, EA: Array) -> Array:
    """n (..., 3): the tangent, in (H, V_B, L), of the catenaries through fixed ends (module
    doc), oriented so that the anchor tension grows along it where it can."""
    F = flexibility(H, VB, L, w, EA)
    VA = VB + w * L
    tA = np.hypot(H, VA)
    r0 = np.stack([F[..., 0, 0], F[..., 0, 1], H / EA + H / tA], axis=-1)
    r1 = np.stack([F[..., 1, 0], F[..., 1, 1], VA / EA + VA / tA], axis=-1)
    n: Array = np.cross(r0, r1)
    return n


def tension_gradients(H: Array, VB: Array, L: Array, w: Array) -> tuple[Array, Array]:
    """(∇τ_B, ∇τ_A) (..., 3): gradients of the anchor and exit tensions in (H, V_B, L)."""
    VA = VB + w * L
    tA, tB = np.hypot(H, VA), np.hypot(H, VB)
    gB = np.stack([H / tB, VB / tB, np.zeros_like(H)], axis=-1)
    gA = np.stack([H / tA, VA / tA, w * VA / tA], axis=-1)
    return gB, gA


def measured_cables(
    robot: Robot,
    poses: Array,
    tensions: Array,
    model: GeometricModel = "I",
    tension_at: str = "exit",
) -> MeasuredCables:
    """The catenaries of a sagging robot's cables from measured tensions.

    Args:
        robot: a catenary robot (linear mass > 0 on every cable, not planar).
        poses: (N, 6) [m, rad]; tensions: (N, m) measured tensions [N] > 0.
        model: "I" (exit points) or "II" (the sheaves' tangent points).
        tension_at: "exit" (the winch's or an exit sensor's reading) or "anchor".
    Raises:
        InvalidInputError naming ``tensions``: a tension ≤ 0, or one no catenary of that
        weight can have between its exit point and anchor at that pose (the cable could not
        carry its own weight: the tension and the pose disagree).
    """
    check_tension_at(tension_at)
    X = np.asarray(poses, dtype=float).reshape(-1, 6)
    t = np.asarray(tensions, dtype=float).reshape(X.shape[0], robot.m)
    if not np.all(np.isfinite(t)) or np.any(t <= 0):
        raise InvalidInputError("a sagging cable's tension must be finite and > 0", "tensions")
    x, z, w, EA, wrap, e_h, e_z, b = _planes(robot, X, model)
    iterations = 0
    if tension_at == "anchor":
        c = solve_from_tension(x, z, t, w, EA)
    else:
        tau_b = t - w * z  # exact for an inextensible cable (module doc)
        if np.any(tau_b <= 0):
            raise InvalidInputError(
                "an exit tension below the weight of its cable's rise: no catenary", "tensions"
            )
        c = solve_from_tension(x, z, tau_b, w, EA)
        while True:
            if not np.all(c.converged):
                break
            r = c.tension_exit - t
            if np.all(np.abs(r) <= EXIT_TOL * t) or iterations >= EXIT_ITERATIONS:
                break
            n = family_tangent(c.horizontal, c.vertical_anchor, c.unstrained_length, w, EA)
            gB, gA = tension_gradients(c.horizontal, c.vertical_anchor, c.unstrained_length, w)
            slope = np.einsum("...i,...i", gA, n) / np.einsum("...i,...i", gB, n)  # dτ_A/dτ_B
            tau_b = np.maximum(tau_b - r / slope, 0.5 * tau_b)
            c = solve_from_tension(x, z, tau_b, w, EA, start=c)
            iterations += 1
        if np.all(c.converged) and not np.all(np.abs(c.tension_exit - t) <= 1e-9 * t):
            raise InvalidInputError(
                "no catenary has these exit tensions at these poses", "tensions"
            )
    if not np.all(c.converged):
        raise InvalidInputError(
            "a tension below the least a cable of this weight can hold between its exit "
            "point and anchor at that pose: no catenary (the tension and the pose disagree)",
            "tensions",
        )
    H, VB = c.horizontal, c.vertical_anchor
    F = H[..., None] * e_h + VB[..., None] * e_z  # (N, m, 3)
    n = family_tangent(H, VB, c.unstrained_length, w, EA)
    gB, gA = tension_gradients(H, VB, c.unstrained_length, w)
    g = gA if tension_at == "exit" else gB
    d = n[..., :2] / np.einsum("...i,...i", g, n)[..., None]  # d(H, V_B)/dτ (N, m, 2)
    dF = d[..., 0:1] * e_h + d[..., 1:2] * e_z
    wrench = np.concatenate([F.sum(axis=1), np.cross(b, F).sum(axis=1)], axis=-1)
    jac = np.concatenate([dF, np.cross(b, dF)], axis=-1).transpose(0, 2, 1)
    return MeasuredCables(
        wrench=wrench,
        jacobian=np.ascontiguousarray(jac),
        anchor_tensions=c.tension_anchor,
        exit_tensions=c.tension_exit,
        horizontal=H,
        vertical_anchor=VB,
        unstrained_lengths=c.unstrained_length,
        wrap_lengths=wrap,
        chord_tangent_angle=c.chord_tangent_angle,
        iterations=iterations,
    )


__all__ = [
    "EXIT_ITERATIONS",
    "EXIT_TOL",
    "TENSION_AT",
    "MeasuredCables",
    "check_tension_at",
    "family_tangent",
    "measured_cables",
    "straight_twin",
    "tension_gradients",
]
