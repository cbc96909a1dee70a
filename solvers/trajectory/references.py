"""The thesis' two reference paths (§1.4.1, §1.4.2) with documented choices.

ROMP pick-and-place (§1.4.1): A→B 200 mm up; B→C arc with +300 mm z, +300 mm x, +1400 mm y;
C→D arc with −300 mm z, +300 mm x, +1400 mm y; D→E 200 mm down; then back along the same path;
30 s each way. Choices (not in the thesis):
    A = [−0.3, −1.4, 1.0] m, zero orientation, so B = [−0.3, −1.4, 1.2], C = [0, 0, 1.5],
    D = [0.3, 1.4, 1.2], E = [0.3, 1.4, 1.0]: symmetric about the frame centre, C on the
    vertical through the frame centre (near the home pose [0, −0.12, 1.5175]).
    BC and CD are the two halves of one circular arc in the vertical plane through B, C, D
    (radius (h² + 0.3²)/(2·0.3) ≈ 3.57 m with h = √(0.3² + 1.4²)), C its apex, so the
    motion is smooth through C; B and D are corners (vertical line meets the 23.7°-inclined
    arc), where the platform stops, as do the thesis' per-section s-curves.
    Limits ``ROMP_LIMITS``: 0.5 m/s (poster), 0.3 m/s², 1 m/s³; the speed is then scaled down so
    each way takes 30 s.

ROWC line (§1.4.2): straight line along x at constant height through the reference pose
[1.5, 0.35, 0.59] at 0.1 m/s and 0.2 m/s², written as G-code (G1 … F6000 = 0.1 m/s).
Choice: x from 1.0 m to 2.0 m and back (centred on the reference pose); jerk 1 m/s³
(the B&R CNC jerk is not given).
"""

from __future__ import annotations

import numpy as np

from models.errors import InvalidInputError
from solvers.trajectory.path import Arc, Line, Path, parse_gcode
from solvers.trajectory.types import Limits

ROMP_A = np.array([-0.3, -1.4, 1.0])
ROMP_LIMITS = Limits.uniform(
    0.5, 0.3, 1.0, max_angular_velocity=0.1, max_angular_acceleration=0.1, max_angular_jerk=1.0
)
ROMP_DURATION_EACH_WAY = 30.0  # [s]

ROWC_REFERENCE = np.array([1.5, 0.35, 0.59])
ROWC_LIMITS = Limits.uniform(
    0.1, 0.2, 1.0, max_angular_velocity=0.1, max_angular_acceleration=0.1, max_angular_jerk=1.0
)
ROWC_GCODE = """; ROWC test line (thesis 1.4.2): along x at constant height, 0.1 m/s
G21 G90
G0 X1000 Y350 Z590
G1 X2000 F6000
G1 X1000
"""

REFERENCE_NAMES = ("romp_pick_and_place", "romp_pick_and_place_one_way", "rowc_line")


def romp_points(start: np.ndarray = ROMP_A) -> dict[str, np.ndarray]:
    """The five ROMP points A..E (3,) [m] for a start point A."""
    A = np.asarray(start, dtype=float)
    B = A + [0.0, 0.0, 0.2]
    C = B + [0.3, 1.4, 0.3]
    D = C + [0.3, 1.4, -0.3]
    E = D + [0.0, 0.0, -0.2]
    return {"A": A, "B": B, "C": C, "D": D, "E": E}


def _romp_one_way(start: np.ndarray = ROMP_A) -> Path:
    P = romp_points(start)
    phi = np.zeros(3)
    whole = Arc.through(P["B"], P["C"], P["D"], phi)
    half = whole.angle / 2.0
    th = half
    e1c = np.cos(th) * whole.e1 + np.sin(th) * whole.e2
    e2c = -np.sin(th) * whole.e1 + np.cos(th) * whole.e2
    bc = Arc(whole.center, whole.radius, whole.e1, whole.e2, half, phi)
    cd = Arc(whole.center, whole.radius, e1c, e2c, whole.angle - half, phi)
    segs = (
        Line(np.r_[P["A"], phi], np.r_[P["B"], phi]),
        bc,
        cd,
        Line(np.r_[P["D"], phi], np.r_[P["E"], phi]),
    )
    return Path(segs, name="romp_pick_and_place_one_way")


def reference_path(name: str) -> Path:
    """'romp_pick_and_place' (A→E→A), 'romp_pick_and_place_one_way' (A→E), 'rowc_line'."""
    if name == "romp_pick_and_place_one_way":
        return _romp_one_way()
    if name == "romp_pick_and_place":
        one = _romp_one_way()
        back = one.reversed()
        return Path(one.segments + back.segments, name="romp_pick_and_place")
    if name == "rowc_line":
        p = parse_gcode(ROWC_GCODE)
        return Path(p.segments, name="rowc_line")
    raise InvalidInputError(
        f"unknown reference path '{name}', expected one of {REFERENCE_NAMES}", field="name"
    )


def reference_limits(name: str) -> tuple[Limits, float | None]:
    """(limits, duration or None) used for a reference path."""
    if name == "romp_pick_and_place":
        return ROMP_LIMITS, 2 * ROMP_DURATION_EACH_WAY
    if name == "romp_pick_and_place_one_way":
        return ROMP_LIMITS, ROMP_DURATION_EACH_WAY
    if name == "rowc_line":
        return ROWC_LIMITS, None
    raise InvalidInputError(f"unknown reference path '{name}'", field="name")
