"""The elastic catenary: a sagging, linear elastic cable of uniform weight (Irvine 1981).

One cable hangs in its vertical plane from its exit point A (model I; model II: the tangent
point A' where it leaves the sheave) to the platform anchor B. The plane has the unit vectors
e_h (horizontal, from B towards A) and e_z (up, −g/|g|). Along the unstrained arc coordinate
s ∈ [0, L] measured from B, with w = μ |g| the weight per unstrained length [N/m] (μ the
linear mass [kg/m]) and E S the axial rigidity [N]:

* the cable pulls the platform with F_B = H e_h + V_B e_z (tension τ_B = |F_B| at the anchor);
* the internal tension at s is T(s) = H e_h + (V_B + w s) e_z: H is constant, the vertical
  part grows by the weight of the cable below s; at A it is V_A = V_B + w L, and the cable
  pulls the exit point with F_A = −(H e_h + V_A e_z): F_A + F_B = −w L e_z, the end forces
  differ by the cable's weight (the cable is in equilibrium);
* Hooke's law on each element, ds_strained = (1 + |T| / E S) ds, gives the end position

      x(L) = H L / (E S) + (H / w) [asinh(V_A / H) − asinh(V_B / H)]
      z(L) = (V_B L + w L² / 2) / (E S) + (1 / w) [τ_A − τ_B],   τ = √(H² + V²),

  which must equal the span x = |A − B|_h and the height z = (A − B)·e_z.

Both brackets lose every digit to cancellation when w L ≪ τ (ROMP), so they are evaluated in
forms without it: (τ_A − τ_B) / w = L (V_A + V_B) / (τ_A + τ_B), and the asinh difference as
asinh(Δ) with Δ = p √(1 + q²) − q √(1 + p²) (p = V_A / H, q = V_B / H) rewritten as
(p − q)(p + q) / (p √(1 + q²) + q √(1 + p²)) when p and q have the same sign. The limit
w → 0 is then the straight elastic cable: chord = L (1 + τ / E S) along the chord.

Two ways to fix a cable, both by Newton on the two equations with their exact Jacobian:
:func:`solve_from_length` (given L: the end forces) and :func:`solve_from_tension` (given the
anchor tension τ_B: the angle θ of F_B above the horizontal and L). The in-plane stiffness is
the inverse of the flexibility ∂(x, z)/∂(H, V_B) at fixed L: K = d(H, V_B)/d(x, z) (2, 2)
[N/m], symmetric. Every array below is over cables, shape (m,) (or any common shape).

Not modelled: bending stiffness, the cable's own dynamics, wind, a cable touching the ground
or an obstacle, the dead length's sag (it is straight, winch to exit point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from models import catenary_compiled as _compiled
from models.errors import InvalidInputError, UnsupportedError
from models.kinematics import CableGeometry, GeometricModel, as_robot_poses, cable_geometry
from models.robot import Robot

Array = npt.NDArray[np.float64]

#: Newton stops when the end-position error is below this × (chord + 1 m) [-]
POSITION_TOL = 1e-13
#: iteration bound of the single-cable Newton solves (a call never hangs)
MAX_ITERATIONS = 60


@dataclass(frozen=True, eq=False)
class Catenary:
    """Elastic catenaries of m cables in their vertical planes (module doc for the symbols).

    span (m,) x ≥ 0 [m], height (m,) z [m] (A above B is positive), horizontal (m,) H > 0 [N],
    vertical_anchor (m,) V_B [N], unstrained_length (m,) L [m], weight (m,) w [N/m],
    axial_rigidity (m,) E S [N], converged (m,) bool, iterations: Newton steps taken.
    """

    span: Array
    height: Array
    horizontal: Array
    vertical_anchor: Array
    unstrained_length: Array
    weight: Array
    axial_rigidity: Array
    converged: npt.NDArray[np.bool_]
    iterations: int

    @property
    def vertical_exit(self) -> Array:
        """V_A = V_B + w L (m,) [N]: the vertical tension at the exit end."""
        return self.vertical_anchor + self.weight * self.unstrained_length

    @property
    def tension_anchor(self) -> Array:
        """τ_B (m,) [N]: tension at the platform anchor."""
        return np.hypot(self.horizontal, self.vertical_anchor)

    @property
    def tension_exit(self) -> Array:
        """τ_A (m,) [N]: tension at the exit point (what the winch holds)."""
        return np.hypot(self.horizontal, self.vertical_exit)

    @property
    def chord(self) -> Array:
        """|A − B| (m,) [m]."""
        return np.hypot(self.span, self.height)

    @property
    def anchor_angle(self) -> Array:
        """θ_B (m,) [rad]: angle of F_B above the horizontal."""
        return np.arctan2(self.vertical_anchor, self.horizontal)

    @property
    def chord_tangent_angle(self) -> Array:
        """Angle between the chord B → A and the tangent at the anchor (m,) [rad] (≥ 0)."""
        return np.abs(self.anchor_angle - np.arctan2(self.height, self.span))

    def position(self, s: npt.ArrayLike) -> tuple[Array, Array]:
        """(x(s), z(s)) [m] of the material point at unstrained arc length s from B (same shape
        as the cables, or broadcasting against them)."""
        return _end(
            self.horizontal,
            self.vertical_anchor,
            np.asarray(s, dtype=float),
            self.weight,
            self.axial_rigidity,
        )

    @property
    def sag(self) -> Array:
        """Mid-span sag (m,) [m]: how far the cable hangs below the chord, measured vertically
        at half the span (0 for a vertical cable)."""
        shape = np.broadcast(self.span, self.horizontal).shape
        x, z, H, VB, L, w, EA = (
            np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).ravel()
            for a in (
                self.span,
                self.height,
                self.horizontal,
                self.vertical_anchor,
                self.unstrained_length,
                self.weight,
                self.axial_rigidity,
            )
        )
        out = np.empty(shape)
        _compiled.mid_span_sag(x, z, H, VB, L, w, EA, MAX_ITERATIONS, out.reshape(-1))
        return out

    @property
    def sag_ratio(self) -> Array:
        """Mid-span sag / chord (m,) [-]."""
        return self.sag / self.chord

    @property
    def stiffness(self) -> Array:
        """In-plane stiffness K = d(H, V_B)/d(x, z) at fixed L (m, 2, 2) [N/m]: the change of
        the anchor force (components along e_h, e_z) per displacement of A relative to B."""
        F = flexibility(
            self.horizontal,
            self.vertical_anchor,
            self.unstrained_length,
            self.weight,
            self.axial_rigidity,
        )
        return np.asarray(np.linalg.inv(F), dtype=float)


def _asinh_term(H: Array, VB: Array, L: Array, w: Array) -> Array:
    """(1 / w) [asinh(V_A / H) − asinh(V_B / H)] [m/N] without cancellation: the catenary
    part of x(L) is H times this (module doc)."""
    p = (VB + w * L) / H
    q = VB / H
    rp, rq = np.sqrt(1.0 + p * p), np.sqrt(1.0 + q * q)
    same = p * q > 0
    den = np.where(same, p * rq + q * rp, 1.0)
    # Δ / w for the same-sign case: (p − q) = w L / H exactly
    delta_over_w = np.where(same, (L / H) * (p + q) / den, 0.0)
    # (w > 0 here: the callers validate it, so nothing below divides by zero)
    delta_mixed = p * rq - q * rp
    delta = np.where(same, w * delta_over_w, delta_mixed)
    nonzero = delta != 0.0
    ratio = np.where(nonzero, np.arcsinh(delta) / np.where(nonzero, delta, 1.0), 1.0)
    over_w = np.where(same, delta_over_w, delta_mixed / w)
    return np.asarray(ratio * over_w, dtype=float)


def _end(H: Array, VB: Array, L: Array, w: Array, EA: Array) -> tuple[Array, Array]:
    """(x, z) of the point at unstrained arc length L from B (module doc), [m]."""
    VA = VB + w * L
    tA, tB = np.hypot(H, VA), np.hypot(H, VB)
    x = H * L / EA + H * _asinh_term(H, VB, L, w)
    z = (VB * L + 0.5 * w * L * L) / EA + L * (VA + VB) / (tA + tB)
    return x, z


def _sin_difference_over_w(H: Array, VB: Array, L: Array, w: Array) -> Array:
    """(1 / w) [V_A / τ_A − V_B / τ_B] [1/(N/m)] without cancellation."""
    VA = VB + w * L
    tA, tB = np.hypot(H, VA), np.hypot(H, VB)
    same = VA * VB > 0
    den = np.where(same, VA * tB + VB * tA, 1.0)
    stable = H * H * L * (VA + VB) / den  # (V_A τ_B − V_B τ_A) / w, same signs
    mixed = (VA * tB - VB * tA) / w  # w > 0 (validated by the callers)
    return np.where(same, stable, mixed) / (tA * tB)


def flexibility(
    H: npt.ArrayLike, VB: npt.ArrayLike, L: npt.ArrayLike, w: npt.ArrayLike, EA: npt.ArrayLike
) -> Array:
    """∂(x, z)/∂(H, V_B) at fixed L (..., 2, 2) [m/N], symmetric (module doc)."""
    H, VB, L, w, EA = (np.asarray(a, dtype=float) for a in (H, VB, L, w, EA))
    VA = VB + w * L
    tA, tB = np.hypot(H, VA), np.hypot(H, VB)
    sin_d = _sin_difference_over_w(H, VB, L, w)
    cos_d = -H * L * (VA + VB) / (tA * tB * (tA + tB))  # (1/w)(H/τ_A − H/τ_B)
    f_xx = L / EA + _asinh_term(H, VB, L, w) - sin_d
    f_xz = cos_d
    f_zz = L / EA + sin_d
    out = np.empty(np.broadcast(H, VB, L).shape + (2, 2))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = f_xx, f_xz, f_xz, f_zz
    return out


def _inputs(
    span: npt.ArrayLike,
    height: npt.ArrayLike,
    third: npt.ArrayLike,
    third_name: str,
    weight: npt.ArrayLike,
    axial_rigidity: npt.ArrayLike,
) -> tuple[Array, ...]:
    arrays = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (span, height, third, weight, axial_rigidity))
    )
    x, z, c, w, EA = (np.array(a, dtype=float) for a in arrays)
    for name, a in (
        ("span", x),
        ("height", z),
        (third_name, c),
        ("weight", w),
        ("axial_rigidity", EA),
    ):
        if not np.all(np.isfinite(a)):
            raise InvalidInputError("must be finite (no NaN or inf)", field=name)
    if np.any(x < 0):
        raise InvalidInputError("a span is a horizontal distance: must be >= 0", field="span")
    for name, a in ((third_name, c), ("weight", w), ("axial_rigidity", EA)):
        if np.any(a <= 0):
            raise InvalidInputError("must be > 0", field=name)
    # a vertical cable has no plane: a span of 1e-9 of the chord stands for it (its sag and
    # its horizontal force are then ~0, its tangent vertical to ~1e-9 rad)
    x = np.maximum(x, 1e-9 * np.hypot(x, z) + 1e-12)
    return x, z, c, w, EA


def solve_from_length(
    span: npt.ArrayLike,
    height: npt.ArrayLike,
    unstrained_length: npt.ArrayLike,
    weight: npt.ArrayLike,
    axial_rigidity: npt.ArrayLike,
) -> Catenary:
    """End forces of cables of given unstrained length L (m,) [m] between B and A.

    span, height (m,) [m] of A relative to B (module doc); weight w (m,) [N/m] > 0;
    axial_rigidity E S (m,) [N]. Newton on (H, V_B) from the straight elastic guess (taut
    cables) or Irvine's parabolic guess (slack ones). ``converged`` is False where it did
    not reach the tolerance within :data:`MAX_ITERATIONS` steps.
    """
    x, z, L, w, EA = _inputs(
        span, height, unstrained_length, "unstrained_length", weight, axial_rigidity
    )
    H, VB = np.empty(x.shape), np.empty(x.shape)
    done = np.zeros(x.shape, dtype=bool)
    it = _compiled.from_length(
        x.ravel(),
        z.ravel(),
        L.ravel(),
        w.ravel(),
        EA.ravel(),
        POSITION_TOL,
        MAX_ITERATIONS,
        H.reshape(-1),
        VB.reshape(-1),
        done.reshape(-1),
    )
    return Catenary(x, z, H, VB, L, w, EA, done, it)


def solve_from_tension(
    span: npt.ArrayLike,
    height: npt.ArrayLike,
    tension: npt.ArrayLike,
    weight: npt.ArrayLike,
    axial_rigidity: npt.ArrayLike,
    start: Catenary | None = None,
) -> Catenary:
    """Unstrained length and shape of cables pulling the anchor with tension τ_B (m,) [N].

    Newton on (θ, L), H = τ_B cos θ, V_B = τ_B sin θ, from the straight elastic cable along
    the chord (or from ``start``'s θ and L, a nearby solution of the same cables): it finds
    the taut branch (the one that tends to the straight cable as w → 0).
    Below a minimum tension no catenary spans B → A (the cable cannot carry its own weight
    there): those cables are returned with ``converged`` False, never an exception.
    """
    x, z, tau, w, EA = _inputs(span, height, tension, "tension", weight, axial_rigidity)
    return _tension_core(x, z, tau, w, EA, start)


def _tension_core(
    x: Array, z: Array, tau: Array, w: Array, EA: Array, start: Catenary | None
) -> Catenary:
    """:func:`solve_from_tension` on validated arrays of one shape (x already ≥ its floor)."""
    theta, L = np.empty(x.shape), np.empty(x.shape)
    done = np.zeros(x.shape, dtype=bool)
    th0: Array = theta.reshape(-1)
    L0: Array = th0
    if start is not None:
        th0 = np.ascontiguousarray(start.anchor_angle, dtype=float).reshape(-1)
        L0 = np.ascontiguousarray(start.unstrained_length, dtype=float).reshape(-1)
    it = _compiled.from_tension(
        x.ravel(),
        z.ravel(),
        tau.ravel(),
        w.ravel(),
        EA.ravel(),
        th0.ravel(),
        L0.ravel(),
        start is not None,
        POSITION_TOL,
        MAX_ITERATIONS,
        theta.reshape(-1),
        L.reshape(-1),
        done.reshape(-1),
    )
    H, VB = tau * np.cos(theta), tau * np.sin(theta)
    return Catenary(x, z, H, VB, L, w, EA, done, it)


def minimum_tension(span: npt.ArrayLike, height: npt.ArrayLike, weight: npt.ArrayLike) -> Array:
    """The smallest anchor tension τ_B (m,) [N] of any cable of weight w (m,) [N/m] hanging
    from B to A (span, height (m,) [m]), inextensible: below it no catenary spans B → A.

    The catenaries through both ends are z = a cosh(ξ / a) + c (a = H / w, ξ horizontal
    from the vertex), B at ξ_B = a asinh(h / (2 a sinh(x / 2a))) − x / 2, so τ_B(a) =
    w a cosh(ξ_B / a); minimised over a by golden section on log a (τ_B → ∞ at both ends).
    The strain moves the minimum by ~τ / E S relative, which callers cover with a margin.
    It is below the weight of a cable as long as span plus rise, w (x + |h|).
    """
    x, h, w = (
        np.ascontiguousarray(a, dtype=float)
        for a in np.broadcast_arrays(
            np.asarray(span, dtype=float),
            np.asarray(height, dtype=float),
            np.asarray(weight, dtype=float),
        )
    )
    out = np.empty(x.shape)
    _compiled.minimum_tension(x.ravel(), h.ravel(), w.ravel(), out.reshape(-1))
    return out


# --- the robot's cables as catenaries ---------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CableCatenaries:
    """The m cables of a robot at one pose as elastic catenaries.

    catenary            the in-plane solution (:class:`Catenary`, arrays (m,))
    horizontal_axes     e_h,i (m, 3): horizontal unit vectors from B_i towards A'_i in F_b
    vertical_axis       e_z (3,): up, −g/|g|
    anchors             R b_i (m, 3) [m] (P → B_i, F_b)
    wrap_lengths        l_p,i (m,) [m] on the sheave (model II; 0 for model I)
    dead_lengths        (m,) [m] winch → A_i
    """

    catenary: Catenary
    horizontal_axes: Array
    vertical_axis: Array
    anchors: Array
    wrap_lengths: Array
    dead_lengths: Array

    @property
    def converged(self) -> bool:
        """True when every cable's catenary was solved to the tolerance."""
        return bool(np.all(self.catenary.converged))

    @property
    def anchor_forces(self) -> Array:
        """F_B,i (m, 3) [N]: the force each cable exerts on the platform at its anchor."""
        c = self.catenary
        return (
            c.horizontal[:, None] * self.horizontal_axes
            + c.vertical_anchor[:, None] * self.vertical_axis
        )

    @property
    def exit_forces(self) -> Array:
        """F_A,i (m, 3) [N]: the force each cable exerts on its exit point; F_A + F_B =
        −w L e_z."""
        c = self.catenary
        return -(
            c.horizontal[:, None] * self.horizontal_axes
            + c.vertical_exit[:, None] * self.vertical_axis
        )

    @property
    def unit_vectors(self) -> Array:
        """u_i (m, 3): the cable's tangent at the anchor, the direction of its pull."""
        return self.anchor_forces / self.catenary.tension_anchor[:, None]

    @property
    def wrench_matrix(self) -> Array:
        """W (6, m) with columns [u_i ; (R b_i) × u_i] from the tangents at the anchors: the
        platform wrench of the cables is W τ_B (τ_B = ``catenary.tension_anchor``)."""
        u = self.unit_vectors
        b = self.anchors
        W = np.empty((6, u.shape[0]))
        W[:3] = u.T
        W[3] = b[:, 1] * u[:, 2] - b[:, 2] * u[:, 1]  # (R b_i) × u_i, written out
        W[4] = b[:, 2] * u[:, 0] - b[:, 0] * u[:, 2]
        W[5] = b[:, 0] * u[:, 1] - b[:, 1] * u[:, 0]
        return W

    @property
    def unstrained_lengths(self) -> Array:
        """Unstrained total lengths (m,) [m]: catenary + sheave wrap + dead length, the two last
        straight at the exit tension: what the winch has paid out."""
        c = self.catenary
        straight = (self.wrap_lengths + self.dead_lengths) / (
            1.0 + c.tension_exit / c.axial_rigidity
        )
        return c.unstrained_length + straight


@dataclass(frozen=True, eq=False)
class CablePlanes:
    """Each cable's vertical plane at one pose, and its material: what the catenaries of
    every tension share (computed once per pose). span, height (m,) [m]; horizontal_axes
    (m, 3); vertical_axis (3,); anchors (m, 3) [m]; wrap_lengths, dead_lengths (m,) [m];
    weight (m,) [N/m]; axial_rigidity (m,) [N]."""

    span: Array
    height: Array
    horizontal_axes: Array
    vertical_axis: Array
    anchors: Array
    wrap_lengths: Array
    dead_lengths: Array
    weight: Array
    axial_rigidity: Array

    def catenaries(self, tensions: Array, start: CableCatenaries | None = None) -> CableCatenaries:
        """The catenaries with anchor tensions (m,) [N] (Newton from ``start`` if given)."""
        t = np.asarray(tensions, dtype=float)
        if t.shape != self.span.shape or not np.all(np.isfinite(t)) or np.any(t <= 0):
            raise InvalidInputError(
                f"expected {self.span.size} finite tensions > 0", field="tensions"
            )
        c = _tension_core(
            self.span,
            self.height,
            t,
            self.weight,
            self.axial_rigidity,
            None if start is None else start.catenary,
        )
        return CableCatenaries(
            c,
            self.horizontal_axes,
            self.vertical_axis,
            self.anchors,
            self.wrap_lengths,
            self.dead_lengths,
        )


def cable_planes(
    robot: Robot,
    pose: npt.ArrayLike,
    model: GeometricModel = "I",
    geometry: CableGeometry | None = None,
) -> CablePlanes:
    """:class:`CablePlanes` of a sagging robot at one pose (6,) (model I or II); ``geometry``
    the straight cables' :func:`models.kinematics.cable_geometry` at that pose and model, when
    the caller has it already."""
    _check_sagging(robot)
    span, height, e_h, e_z, anchors, wrap = _planes(robot, pose, model, geometry)
    span = np.maximum(span, 1e-9 * np.hypot(span, height) + 1e-12)  # as _inputs does
    return CablePlanes(
        span,
        height,
        e_h,
        e_z,
        anchors,
        wrap,
        np.asarray(robot.dead_lengths, dtype=float),
        robot.cable_weight,
        robot.stiffness_coefficients,
    )


def _planes(
    robot: Robot, pose: npt.ArrayLike, model: GeometricModel, geometry: CableGeometry | None = None
) -> tuple[Array, Array, Array, Array, Array, Array]:
    """(span, height, e_h, e_z, anchors, wrap) of each cable's vertical plane at one pose."""

    X = as_robot_poses(robot, pose)
    if X.shape != (6,):
        raise InvalidInputError(f"expected a single pose (6,), got {X.shape}", field="pose")
    geom = cable_geometry(robot, X, model) if geometry is None else geometry
    B = X[:3] + geom.anchors
    g = np.asarray(robot.gravity, dtype=float)
    e_z = -g / float(np.linalg.norm(g))
    d = geom.exit_points - B
    height = d @ e_z
    d_h = d - height[:, None] * e_z
    span = np.linalg.norm(d_h, axis=1)
    fallback = np.cross(e_z, [1.0, 0.0, 0.0] if abs(e_z[0]) < 0.9 else [0.0, 1.0, 0.0])
    fallback /= np.linalg.norm(fallback)
    ok = span > 1e-12 * (np.abs(height) + 1.0)
    e_h = np.where(ok[:, None], d_h / np.where(ok, span, 1.0)[:, None], fallback)
    return span, height, e_h, e_z, np.asarray(geom.anchors), np.asarray(geom.wrap_lengths)


def _check_sagging(robot: Robot) -> None:
    if robot.planar:
        raise UnsupportedError(
            "the catenary model is for cables hanging in gravity: not for a planar robot",
            field="cable_model",
        )
    if np.any(robot.linear_mass <= 0):
        raise UnsupportedError(
            "the catenary model needs a linear mass > 0 for every cable",
            field="cable_material.linear_mass",
        )


def cable_catenaries(
    robot: Robot, pose: npt.ArrayLike, tensions: npt.ArrayLike, model: GeometricModel = "I"
) -> CableCatenaries:
    """The catenaries at one pose (6,) whose anchor tensions are ``tensions`` τ_B (m,) [N] > 0
    (:func:`solve_from_tension`), from the exit points (model I) or the sheaves' tangent
    points (model II, placed as for a straight cable: the catenary's tangent there differs
    from the chord by ``chord_tangent_angle``-sized angles, which moves the tangent point by
    about r_p times that angle)."""
    _check_sagging(robot)
    t = np.asarray(tensions, dtype=float)
    if t.shape != (robot.m,):
        raise InvalidInputError(
            f"expected {robot.m} tensions, got shape {t.shape}", field="tensions"
        )
    return cable_planes(robot, pose, model).catenaries(t)


def cable_catenaries_from_lengths(
    robot: Robot,
    pose: npt.ArrayLike,
    unstrained_lengths: npt.ArrayLike,
    model: GeometricModel = "I",
) -> CableCatenaries:
    """The catenaries at one pose (6,) of cables with unstrained total lengths (m,) [m] (as
    :attr:`CableCatenaries.unstrained_lengths`: the sheave wrap and dead length are taken
    at the exit tension, by a few fixed-point passes on that small correction)."""
    _check_sagging(robot)
    Lt = np.asarray(unstrained_lengths, dtype=float)
    if Lt.shape != (robot.m,) or not np.all(np.isfinite(Lt)):
        raise InvalidInputError(
            f"expected {robot.m} finite lengths, got shape {Lt.shape}", field="unstrained_lengths"
        )
    span, height, e_h, e_z, anchors, wrap = _planes(robot, pose, model)
    straight = wrap + robot.dead_lengths
    EA, w = robot.stiffness_coefficients, robot.cable_weight
    L = Lt - straight
    c = solve_from_length(span, height, np.maximum(L, 1e-9), w, EA)
    for _ in range(20):
        if not np.any(straight):
            break
        L_new = Lt - straight / (1.0 + c.tension_exit / EA)
        c = solve_from_length(span, height, np.maximum(L_new, 1e-9), w, EA)
        if np.all(np.abs(L_new - L) <= 1e-15 * (np.abs(Lt) + 1.0)):
            break
        L = L_new
    if np.any(L <= 0):
        raise InvalidInputError(
            "an unstrained length is shorter than the sheave wrap and dead length",
            field="unstrained_lengths",
        )
    return CableCatenaries(c, e_h, e_z, anchors, wrap, np.asarray(robot.dead_lengths))


def warmup() -> None:
    """Compile or load (from numba's cache) the per-cable kernels: one cable of each solve."""
    c = solve_from_tension(
        np.array([3.0]), np.array([1.0]), np.array([100.0]), np.array([0.5]), np.array([1e6])
    )
    solve_from_length(c.span, c.height, c.unstrained_length, c.weight, c.axial_rigidity)
    _ = c.sag
    minimum_tension(c.span, c.height, c.weight)


__all__ = [
    "MAX_ITERATIONS",
    "POSITION_TOL",
    "CableCatenaries",
    "CablePlanes",
    "Catenary",
    "cable_catenaries",
    "cable_planes",
    "cable_catenaries_from_lengths",
    "flexibility",
    "minimum_tension",
    "solve_from_length",
    "solve_from_tension",
    "warmup",
]
