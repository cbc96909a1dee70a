"""Checks of a robot definition beyond field syntax: planar geometry and home-pose warnings.

Planar robots (``motion: planar``, models.robot) must really be planar: exit points in one
horizontal plane z = z0, anchor points in the platform's plane (b_z = 0), swivel-pulley axes in
the plane (then the sheave plane is the motion plane), reference poses on the plane
(z = z0, φx = φy = 0). A violation is a :class:`DefinitionError` naming the field.

Home-pose warnings (:func:`home_pose_warnings`) are what the loader accepts but an engineer
should look at, most often an exit point paired with the wrong platform point (the natural
"cable i ↔ point i" pairing of two separately listed tables silently gives a wrong W):

- two cables cross (their segments A_i–B_i and A_j–B_j meet, or pass within
  ``CROSSING_TOL`` × the robot's size, away from their ends), unless the file declares the pair
  in ``crossing_cables`` (crossed by design, e.g. ROWC's four pairs);
- W is nearly rank-deficient (rank-deficient is already an error);
- no tensions within [t_min, t_max] hold the platform's weight at the home pose
  (an LP, scipy HiGHS).

Each warning is one sentence naming the cables; they are returned in ``Robot.warnings``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from models.errors import DefinitionError
from models.kinematics import cable_geometry, wrench_from_geometry
from models.robot import Robot
from models.statics import controlled_wrench, gravity_wrench

Array = npt.NDArray[np.float64]

#: how far out of the plane a planar robot's geometry may be [m, rad] (times max(1, |z0|))
PLANAR_TOL = 1e-9
#: two cables closer than this × the robot's size (largest exit-point span) count as crossing
CROSSING_TOL = 1e-3
#: a crossing within this fraction of a cable's length from one of its ends is not reported
#: (cables sharing an exit point or a platform point meet there by design)
END_FRACTION = 0.02
#: W at home with smallest/largest singular value below this is reported as nearly singular
CONDITION_TOL = 1e-6


def check_planar_geometry(A: Array, B: Array, radius: Array, axis: Array, listed: bool) -> None:
    """Planar robot: exit points A (m, 3) at one height, anchor points B (m, 3) with b_z = 0,
    pulley axes (m, 3) in the plane where radius (m,) > 0; ``listed`` says whether B came from
    the top-level ``platform_points`` (for the field name)."""
    z0 = float(A[0, 2])
    tol = PLANAR_TOL * max(1.0, abs(z0))
    for i in range(A.shape[0]):
        if abs(float(A[i, 2]) - z0) > tol:
            raise DefinitionError(
                f"a planar robot's exit points lie in one horizontal plane: z = {z0:g} m "
                f"(cable 1), got {float(A[i, 2]):g}",
                field=f"cables[{i}].exit_point",
            )
        if abs(float(B[i, 2])) > PLANAR_TOL:
            fld = "platform_points" if listed else f"cables[{i}].anchor_point"
            raise DefinitionError(
                f"a planar robot's platform points lie in the platform plane "
                f"(z = 0 in F_p); cable {i + 1} has z = {float(B[i, 2]):g}",
                field=fld,
            )
        if radius[i] > 0 and abs(float(axis[i, 2])) > PLANAR_TOL:
            raise DefinitionError(
                "a planar robot's pulley axis must lie in the plane (z "
                "component 0) so the sheave turns in the plane of motion",
                field=f"cables[{i}].pulley.axis",
            )


def check_planar_pose(pose: Array, z0: float, field: str) -> None:
    """A planar robot's reference pose (6,) must be [x, y, z0, 0, 0, θ]."""
    off = np.abs(np.asarray(pose[2:5], dtype=float) - [z0, 0.0, 0.0])
    if np.any(off > PLANAR_TOL * np.array([max(1.0, abs(z0)), 1.0, 1.0])):
        raise DefinitionError(
            f"a planar robot's poses lie on its plane: z = {z0:g} m (the "
            "exit points' height) and φx = φy = 0",
            field=field,
        )


def segment_distance(p0: Array, p1: Array, q0: Array, q1: Array) -> tuple[float, float, float]:
    """Closest approach of segments p0–p1 and q0–q1 (3,) [m]: (distance [m], s, t) with the
    closest points p0 + s (p1 − p0) and q0 + t (q1 − q0), s, t ∈ [0, 1] (Ericson 2005, §5.1.9)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = float(d1 @ d1), float(d2 @ d2), float(d2 @ r)
    c, b = float(d1 @ r), float(d1 @ d2)
    denom = a * e - b * b
    s = float(np.clip((b * f - c * e) / denom, 0.0, 1.0)) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, float(np.clip(-c / a, 0.0, 1.0))
    elif t > 1.0:
        t, s = 1.0, float(np.clip((b - c) / a, 0.0, 1.0))
    gap = (p0 + s * d1) - (q0 + t * d2)
    return float(np.sqrt(gap @ gap)), s, float(t)


def parse_crossings(value: object, m: int) -> tuple[tuple[int, int], ...]:
    """The ``crossing_cables`` field: pairs [i, j] of cable indices (0-based, as in
    ``cables[i]``) that cross by design, sorted (i < j); DefinitionError naming the entry."""
    if not isinstance(value, list):
        raise DefinitionError(
            "expected a list of [i, j] cable index pairs", field="crossing_cables"
        )
    pairs = []
    for k, pair in enumerate(value):
        fld = f"crossing_cables[{k}]"
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < m for v in pair)
            or pair[0] == pair[1]
        ):
            raise DefinitionError(f"expected two different cable indices 0..{m - 1}", fld)
        pairs.append((min(pair), max(pair)))
    return tuple(sorted(set(pairs)))


def crossing_cables(
    exit_points: Array, platform_points: Array, size: float
) -> list[tuple[int, int, float]]:
    """Pairs (i, j, distance [m]) of cables whose segments exit point (m, 3) → platform point
    (m, 3) in F_b meet or nearly do (``CROSSING_TOL`` × size [m]) away from their ends."""
    tol = CROSSING_TOL * max(size, 1e-3)
    out = []
    m = exit_points.shape[0]
    for i in range(m):
        for j in range(i + 1, m):
            dist, s, t = segment_distance(
                exit_points[i], platform_points[i], exit_points[j], platform_points[j]
            )
            interior = min(s, 1 - s, t, 1 - t) > END_FRACTION
            if dist < tol and interior:
                out.append((i, j, dist))
    return out


def home_pose_warnings(robot: Robot) -> tuple[str, ...]:
    """The warnings of a validated robot at its home pose (module doc), each one sentence."""
    pose = robot.home_pose
    geom = cable_geometry(robot, pose, model="I")
    out: list[str] = []
    size = float(np.ptp(robot.exit_points, axis=0).max())
    for i, j, dist in crossing_cables(robot.exit_points, pose[:3] + geom.anchors, size):
        if (i, j) not in robot.crossing_cables:
            out.append(
                f"cables[{i}] and cables[{j}] cross at the home pose (closest approach "
                f"{dist * 1e3:.2f} mm): check the pairing of exit points and platform "
                "points (platform_point_index), or declare the pair in crossing_cables "
                "if it crosses by design"
            )
    W = robot.rows_of(wrench_from_geometry(geom), axis=-2)
    U, sv, _ = np.linalg.svd(W)
    if sv[-1] < CONDITION_TOL * sv[0]:
        out.append(
            f"the wrench matrix is nearly singular at the home pose (singular values "
            f"{np.array2string(sv, precision=3)}; the cables hardly produce the wrench "
            f"{weak_direction(U[:, -1], robot.wrench_rows)}): check the cable pairing"
        )
    angle = sag_angle_estimate(robot, geom.unit_vectors, geom.lengths)
    if not robot.sags and np.any(angle > SAG_ANGLE_TOL):
        k = int(np.argmax(angle))
        out.append(
            f"cables[{k}] sags at the home pose: at t_min its tangent leaves the chord by "
            f"about {np.degrees(angle[k]):.2g}° (w x / 2 t_min), so straight cables err by "
            "that order in directions and tensions: consider cable_model: catenary"
        )
    w = controlled_wrench(robot, gravity_wrench(robot, pose))
    if not _holds(W, w, robot.t_min, robot.t_max):
        out.append(
            "no tensions within tension_limits hold the platform at the home pose "
            f"{np.round(pose, 4).tolist()}: check the cable pairing, the limits and the "
            "mass"
        )
    return tuple(out)


#: a straight robot whose cables' chord–tangent angle at t_min exceeds this [rad] (0.57°) is
#: warned: the straight model's directions, and so its tensions, err by about that fraction
SAG_ANGLE_TOL = 1e-2


def sag_angle_estimate(robot: Robot, unit_vectors: Array, lengths: Array) -> Array:
    """The chord–tangent angle (m,) [rad] of each cable at its lowest tension t_min, from the
    small-sag parabola: w x / (2 t_min), x the horizontal span (w = μ |g|; 0 without linear
    mass). The rule behind the sag warning (docs/catenary.md)."""
    g = np.asarray(robot.gravity, dtype=float)
    up = -g / float(np.linalg.norm(g))
    span = lengths * np.sqrt(np.maximum(1.0 - (unit_vectors @ up) ** 2, 0.0))
    return np.asarray(robot.cable_weight * span / (2.0 * robot.t_min), dtype=float)


WRENCH_NAMES = ("fx", "fy", "fz", "mx", "my", "mz")


def weak_direction(v: Array, rows: npt.ArrayLike) -> str:
    """A unit wrench direction v (dof,) in the rows ``rows`` of [fx fy fz mx my mz], written
    out (e.g. "0.707 fx - 0.707 mz"); components below 0.01 omitted."""
    v = v if v[np.argmax(np.abs(v))] > 0 else -v
    text = ""
    for c, r in zip(v.tolist(), np.asarray(rows).tolist(), strict=True):
        if abs(c) < 0.01:
            continue
        sign = ("-" if c < 0 else "") if not text else (" - " if c < 0 else " + ")
        text += f"{sign}{abs(c):.3g} {WRENCH_NAMES[r]}"
    return text


def _holds(W: Array, w: Array, t_min: Array, t_max: Array) -> bool:
    """Whether some t with t_min ≤ t ≤ t_max solves W t = −w (LP feasibility, HiGHS)."""
    from scipy.optimize import linprog  # noqa: PLC0415 - optional or heavy, loaded on first use

    res = linprog(
        np.zeros(W.shape[1]),
        A_eq=W,
        b_eq=-w,
        bounds=list(zip(t_min.tolist(), t_max.tolist(), strict=True)),
        method="highs",
    )
    return bool(res.status != 2)


__all__ = [
    "check_planar_geometry",
    "check_planar_pose",
    "crossing_cables",
    "home_pose_warnings",
    "parse_crossings",
    "segment_distance",
    "weak_direction",
]
