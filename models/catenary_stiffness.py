"""Platform stiffness with sagging cables (elastic catenaries at fixed unstrained lengths).

The winches hold each cable's unstrained total length L_t,i fixed; a small twist
δX = [δp, δθ] (δθ the rotation vector in F_b) of the platform moves every anchor B_i (and,
model II, the sheave's tangent point A'_i and the wrap l_p,i), each catenary re-shapes, and
the cables' wrench on the platform changes. The stiffness is, as for straight cables
(``models.stiffness``),

    K = −∂(Σ_i [F_B,i ; b_i × F_B,i] + w_g)/∂X   (6, 6) [N/m, N, N·m/rad],  b_i = R b_i^p.

**One cable's end stiffness.** With d = A' − B = x e_h + z e_z (the cable's plane, e_h
horizontal from B towards A', e_z up) the anchor force is F_B = H e_h + V_B e_z with (H, V_B)
functions of (x, z) and of the catenary's own unstrained length L. A displacement δd

* changes the span and rise, δx = e_hᵀ δd, δz = e_zᵀ δd: (δH, δV_B) = K₂ (δx, δz) with K₂
  the in-plane stiffness;
* turns the plane about the vertical through B: only the component along e_n = e_z × e_h
  turns e_h, δe_h = e_n (e_nᵀ δd) / x, and at constant H it changes F_B by (H / x) e_n e_nᵀ δd
  (a straight cable's transverse stiffness τ / l is the limit w → 0, H / x = τ cos θ / (l cos θ)).

So ∂F_B/∂d = C = E K₂ Eᵀ + (H / x) e_n e_nᵀ (3, 3) with E = [e_h, e_z] (3, 2), symmetric.

**The straight parts.** Of L_t, the sheave wrap and the dead length s = l_p + l_dead are
straight at the exit tension τ_A (``CableCatenaries.unstrained_lengths``), so the catenary's
own length is L = L_t − s / (1 + τ_A / E S) and changes with τ_A: δL = c δτ_A − q δs,
c = s / (E S (1 + τ_A / E S)²), q = 1 / (1 + τ_A / E S). With the flexibility F = ∂(x, z)/
∂(H, V_B) at fixed L (``models.catenary.flexibility``), ∂(x, z)/∂L = (1/E S + 1/τ_A)(H, V_A)
= g, a = (H, V_A) / τ_A and δτ_A = aᵀ (δH, δV_B) + (w V_A / τ_A) δL:

    δL = c' aᵀ (δH, δV_B) − e δs,   c' = c / D,  e = q / D,  D = 1 − c w V_A / τ_A,
    K₂ = (F + c' g aᵀ)⁻¹,   ∂(H, V_B)/∂s = K₂ e g      (g aᵀ = (1 + τ_A / E S) a aᵀ).

For w → 0 the axial flexibility is (L + s)/E S: the series spring E S / L_t of the whole
unstrained length (the exact derivative of Hooke's law on L_t; ``models.stiffness`` uses
E S / l_total with the strained length, which differs by the strain τ / E S).

**The platform.** δd_i = D_i δX, δs_i = S_i δX with D_i = [−I, [b_i]ₓ] and S_i = 0 for point
exits (model I); for swivel pulleys (model II) D_i and S_i are central differences of the
geometry alone (``models.kinematics.cable_geometry``, as ``models.stiffness`` takes dW/dX).
The moment b × F turns with the platform, δ(b × F) = [F]ₓ[b]ₓ δθ + [b]ₓ δF, so

    K = Σ_i K_c,i + K_r + K_g,
    K_c,i = −[I ; [b_i]ₓ] (C_i D_i + h_i S_i)   (the cables' end stiffness, h_i = ∂F_B/∂s),
    K_r = −Σ_i [[0, 0], [0, [F_B,i]ₓ[b_i]ₓ]]      (the anchors' rotation),

K_g the gravity stiffness (``models.dynamics.gravity_stiffness``, non-zero with an offset
CoM). Tests check K against central differences of the equilibrium wrench with every
catenary re-solved from its unstrained length (``cable_catenaries_from_lengths``) and the
w → 0 limit against the straight elastic cables (``models.elastostatics``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from models.catenary import (
    CableCatenaries,
    CablePlanes,
    cable_catenaries,
    cable_planes,
    flexibility,
    solve_from_tension,
)
from models.dynamics import gravity_stiffness
from models.errors import InvalidInputError
from models.kinematics import GeometricModel, as_robot_poses, cable_geometry
from models.robot import Robot
from models.rotation import perturb_pose, skew

Array = npt.NDArray[np.float64]

#: twist step of the model-II geometry's central differences [m, rad]
GEOMETRY_STEP = 1e-6


@dataclass(frozen=True, eq=False)
class SagStiffness:
    """Platform stiffness with catenary cables at one pose (module doc).

    K (6, 6) = K_c + K_r + K_g [N/m, N, N·m/rad]; K_c (6, 6) the cables' end stiffness,
    K_r (6, 6) the anchors' rotation, K_g (6, 6) gravity's (zero with the CoM at P);
    end_stiffness (m, 3, 3) C_i = ∂F_B,i/∂(A'_i − B_i) [N/m]; axial_stiffness (m,) u_iᵀ C_i u_i
    along the anchor tangent u_i [N/m]; cables the catenaries; rows the twist components the
    cables hold (``robot.wrench_rows``).
    """

    K: Array
    K_c: Array
    K_r: Array
    K_g: Array
    end_stiffness: Array
    axial_stiffness: Array
    cables: CableCatenaries
    rows: npt.NDArray[np.intp] = field(default_factory=lambda: np.arange(6))

    @property
    def block(self) -> Array:
        """K restricted to ``rows`` (dof, dof) (the translational 3×3 block of a point mass)."""
        return self.K[np.ix_(self.rows, self.rows)]

    def displacement(self, wrench: npt.ArrayLike) -> Array:
        """δX (6,) = K⁻¹ δw on ``rows`` (zero elsewhere) for a small wrench δw (6,) [N, N·m]."""
        w = np.asarray(wrench, dtype=float)
        out = np.zeros(6)
        out[self.rows] = np.linalg.solve(self.block, w[self.rows])
        return out


@dataclass(frozen=True, eq=False)
class CableMotion:
    """How the cables' ends move with the twist at one pose (the same for every tension):
    D (m, 3, 6) = ∂(A' − B)/∂X [-, m], S (m, 6) = ∂(l_p + l_dead)/∂X [-, m]."""

    D: Array
    S: Array


def cable_motion(
    robot: Robot, pose: npt.ArrayLike, anchors: Array, model: GeometricModel
) -> CableMotion:
    """:class:`CableMotion` at one pose (6,); ``anchors`` R b_i (m, 3) [m] at that pose."""
    X = np.asarray(pose, dtype=float)
    m = robot.m
    if model == "I" or not robot.has_pulleys:
        D = np.zeros((m, 3, 6))
        D[:, :, :3] = -np.eye(3)
        D[:, :, 3:] = skew(anchors)  # δB = δp + δθ × b = δp − [b]ₓ δθ
        return CableMotion(D, np.zeros((m, 6)))
    D = np.empty((m, 3, 6))
    S = np.empty((m, 6))
    h = GEOMETRY_STEP
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        ends = []
        for sign in (1.0, -1.0):
            Xs = perturb_pose(X, sign * e)
            g = cable_geometry(robot, Xs, "II")
            ends.append((g.exit_points - (Xs[:3] + g.anchors), g.wrap_lengths))
        D[:, :, j] = (ends[0][0] - ends[1][0]) / (2.0 * h)
        S[:, j] = (ends[0][1] - ends[1][1]) / (2.0 * h)
    return CableMotion(D, S)


def end_stiffness(cc: CableCatenaries) -> tuple[Array, Array]:
    """(C (m, 3, 3) [N/m], h (m, 3) [N/m]): ∂F_B/∂(A' − B) and ∂F_B/∂s of every cable at
    fixed unstrained total length, s its straight part (sheave wrap + dead length)."""
    c = cc.catenary
    H, VB, L, w, EA = (
        c.horizontal,
        c.vertical_anchor,
        c.unstrained_length,
        c.weight,
        c.axial_rigidity,
    )
    VA = c.vertical_exit
    tA = c.tension_exit
    s = cc.wrap_lengths + cc.dead_lengths
    q = 1.0 / (1.0 + tA / EA)
    cc_len = s * q * q / EA  # ∂L/∂τ_A
    D = 1.0 - cc_len * w * VA / tA
    c1, e = cc_len / D, q / D
    a = np.stack([H, VA], axis=-1) / tA[:, None]  # (m, 2)
    g = (1.0 / EA + 1.0 / tA)[:, None] * np.stack([H, VA], axis=-1)
    Fx = flexibility(H, VB, L, w, EA) + c1[:, None, None] * g[:, :, None] * a[:, None, :]
    K2 = np.linalg.inv(Fx)  # (m, 2, 2)
    E = np.stack([cc.horizontal_axes, np.broadcast_to(cc.vertical_axis, cc.anchors.shape)], -1)
    e_n = np.cross(cc.vertical_axis, cc.horizontal_axes)
    C = E @ K2 @ np.swapaxes(E, 1, 2) + (H / c.span)[:, None, None] * (
        e_n[:, :, None] * e_n[:, None, :]
    )
    h = (E @ (K2 @ (e[:, None] * g)[:, :, None]))[:, :, 0]
    return C, h


def catenary_stiffness(
    robot: Robot,
    pose: npt.ArrayLike,
    cables: CableCatenaries,
    model: GeometricModel | None = None,
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> SagStiffness:
    """K (module doc) at one pose (6,) of the catenaries ``cables`` (e.g. a sagging
    distribution's ``SagDistribution.cables``), at their unstrained lengths."""
    X = as_robot_poses(robot, pose)
    if X.shape != (6,):
        raise InvalidInputError(f"expected a single pose (6,), got {X.shape}", field="pose")
    geo: GeometricModel = robot.own_model if model is None else model
    motion = cable_motion(robot, X, cables.anchors, geo)
    C, h = end_stiffness(cables)
    dF = C @ motion.D + h[:, :, None] * motion.S[:, None, :]  # (m, 3, 6): ∂F_B,i/∂X
    B = skew(cables.anchors)  # (m, 3, 3)
    K_c = -np.concatenate([dF.sum(axis=0), (B @ dF).sum(axis=0)], axis=0)
    F = cables.anchor_forces
    K_r = np.zeros((6, 6))
    K_r[3:, 3:] = -(skew(F) @ B).sum(axis=0)
    K_g = np.zeros((6, 6))
    if gravity and robot.motion != "point_mass":
        K_g = np.asarray(gravity_stiffness(robot, X, mass, com), dtype=float)
    u = cables.unit_vectors
    axial = np.einsum("mi,mij,mj->m", u, C, u)
    return SagStiffness(
        K=K_c + K_r + K_g,
        K_c=K_c,
        K_r=K_r,
        K_g=K_g,
        end_stiffness=C,
        axial_stiffness=axial,
        cables=cables,
        rows=np.array(robot.wrench_rows),
    )


def sag_stiffness_matrix(
    robot: Robot,
    pose: npt.ArrayLike,
    tensions: npt.ArrayLike,
    model: GeometricModel | None = None,
    *,
    gravity: bool = True,
    mass: float | None = None,
    com: npt.ArrayLike | None = None,
) -> SagStiffness | None:
    """K at one pose (6,) for anchor tensions τ_B (m,) [N] > 0: the catenaries with those
    tensions fix the unstrained lengths (:func:`models.catenary.cable_catenaries`); None
    when some cable cannot hang between its ends with its tension (no catenary)."""
    geo: GeometricModel = robot.own_model if model is None else model
    cc = cable_catenaries(robot, pose, tensions, geo)
    if not cc.converged:
        return None
    return catenary_stiffness(robot, pose, cc, geo, gravity=gravity, mass=mass, com=com)


@dataclass(frozen=True, eq=False)
class TensionLinearisation:
    """K(τ) ≈ constant + Σ_i τ_i per_tension[i] (d × d on ``robot.wrench_rows``) about the
    anchor tensions τ₀: exact at τ₀, first order in τ − τ₀ (each cable's contribution
    depends on its own tension only at a fixed pose). constant (d, d), per_tension (m, d, d)."""

    constant: Array
    per_tension: Array


def tension_linearisation(
    robot: Robot,
    pose: npt.ArrayLike,
    cables: CableCatenaries,
    model: GeometricModel | None = None,
    relative_step: float = 1e-4,
    *,
    planes: CablePlanes | None = None,
    motion: CableMotion | None = None,
    straight_convention: bool = False,
) -> TensionLinearisation | None:
    """The stiffness K(τ) at one pose as an affine function of the anchor tensions about
    ``cables``' own (:class:`TensionLinearisation`): each cable's contribution K_c,i + K_r,i
    is differentiated in its tension by central differences (every cable at once: two more
    sets of catenaries); None when a perturbed catenary does not exist. ``planes`` and
    ``motion`` (the pose's, independent of the tensions) may be given by a caller that
    linearises at many tensions of one pose.

    ``straight_convention``: each cable's catenary at tension τ_i is taken with the axial
    rigidity E S − τ_i. The straight model's K_p = W diag(E S / l_total) Wᵀ (l_total the
    strained length, independent of t) is the exact stiffness of cables of rigidity E S − t
    (Hooke on the unstrained length: k = (E S' + t) / l_total); with this convention the
    linearisation leaves out the same strain stiffening (τ / E S of K: 1e-3 on ROMP) and
    tends to the straight methods' K(t) = K_p + K_a(t) + K_g as the linear mass → 0, while
    the sag's own dependence on the tension is kept. None also when E S ≤ τ."""
    X = as_robot_poses(robot, pose)
    geo: GeometricModel = robot.own_model if model is None else model
    tau = cables.catenary.tension_anchor
    planes = cable_planes(robot, X, geo) if planes is None else planes
    step = relative_step * np.maximum(tau, 1.0)
    motion = cable_motion(robot, X, cables.anchors, geo) if motion is None else motion
    EA = planes.axial_rigidity
    if straight_convention and np.any(tau + step >= EA):
        return None
    parts = []
    for t in (tau + step, tau - step, tau):
        if straight_convention:
            cc = replace(planes, axial_rigidity=EA - t).catenaries(t, cables)
        else:
            cc = cables if t is tau else planes.catenaries(t, cables)
        if not cc.converged:
            return None
        parts.append(_per_cable(motion, cc))
    rows = np.asarray(robot.wrench_rows)
    G = (parts[0] - parts[1]) / (2.0 * step)[:, None, None]
    K0 = parts[2]
    K_g = (
        np.asarray(gravity_stiffness(robot, X), dtype=float)
        if robot.motion != "point_mass"
        else np.zeros((6, 6))
    )
    const = K_g + (K0 - tau[:, None, None] * G).sum(axis=0)
    ix = np.ix_(rows, rows)
    return TensionLinearisation(
        np.ascontiguousarray(const[ix]), np.ascontiguousarray(G[:, rows][:, :, rows])
    )


def stiffness_at_tensions(
    robot: Robot,
    pose: npt.ArrayLike,
    planes: CablePlanes,
    motion: CableMotion,
    tensions: npt.ArrayLike,
    *,
    straight_convention: bool = False,
) -> tuple[Array, npt.NDArray[np.bool_]]:
    """K on the robot's rows (n, d, d) at one pose for n sets of anchor tensions (n, m) [N]
    (each set's catenaries solved at once: n·m catenaries), and (n,) whether every catenary of
    the set exists (K is NaN where not). ``planes`` and ``motion``: the pose's
    (:func:`models.catenary.cable_planes`, :func:`cable_motion`); ``straight_convention``
    as :func:`tension_linearisation` (rigidity E S − τ_i)."""
    X = as_robot_poses(robot, pose)
    T = np.atleast_2d(np.asarray(tensions, dtype=float))
    n, m = T.shape
    tile = lambda a: np.tile(a, (n,) + (1,) * (np.ndim(a) - 1))  # noqa: E731
    EA = tile(planes.axial_rigidity)
    if straight_convention:
        EA = EA - T.ravel()
    ok_in = np.all(np.isfinite(T), axis=1) & np.all(T > 0, axis=1)
    ok_in &= np.all(EA.reshape(n, m) > 0, axis=1)
    t = np.where(np.repeat(ok_in, m), T.ravel(), 1.0)
    EA = np.where(np.repeat(ok_in, m), EA, 1.0)
    c = solve_from_tension(tile(planes.span), tile(planes.height), t, tile(planes.weight), EA)
    cc = CableCatenaries(
        c,
        tile(planes.horizontal_axes),
        planes.vertical_axis,
        tile(planes.anchors),
        tile(planes.wrap_lengths),
        tile(planes.dead_lengths),
    )
    per = _per_cable(CableMotion(tile(motion.D), tile(motion.S)), cc).reshape(n, m, 6, 6)
    K_g = (
        np.asarray(gravity_stiffness(robot, X), dtype=float)
        if robot.motion != "point_mass"
        else np.zeros((6, 6))
    )
    rows = np.asarray(robot.wrench_rows)
    K = (per.sum(axis=1) + K_g)[:, rows][:, :, rows]
    ok = ok_in & c.converged.reshape(n, m).all(axis=1)
    K[~ok] = np.nan
    return K, ok


def _per_cable(motion: CableMotion, cc: CableCatenaries) -> Array:
    """K_c,i + K_r,i (m, 6, 6): each cable's part of K."""
    C, h = end_stiffness(cc)
    dF = C @ motion.D + h[:, :, None] * motion.S[:, None, :]
    B = skew(cc.anchors)
    out = np.zeros((dF.shape[0], 6, 6))
    out[:, :3] = -dF
    out[:, 3:] = -(B @ dF)
    out[:, 3:, 3:] -= skew(cc.anchor_forces) @ B
    return out


__all__ = [
    "GEOMETRY_STEP",
    "CableMotion",
    "SagStiffness",
    "TensionLinearisation",
    "cable_motion",
    "catenary_stiffness",
    "end_stiffness",
    "sag_stiffness_matrix",
    "stiffness_at_tensions",
    "tension_linearisation",
]
