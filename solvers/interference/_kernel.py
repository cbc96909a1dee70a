"""Compiled (numba) distance kernels: segment–segment in closed form, GJK for convex shapes.

Shapes are ``conv(vertices) ⊕ disc(d ⊥ axis)`` (``models.collision.ConvexShape`` without its
ball radius, which the caller subtracts): a vertex range [s, e) of a (k, 3) buffer, a disc
radius and a unit axis. The distance between two such cores is found by GJK (Gilbert, Johnson,
Keerthi 1988) with the closest point of the current simplex (≤ 4 points of the Minkowski
difference) taken as the best of its faces' affine projections whose barycentric coordinates
are all ≥ 0 (an enumeration of at most 15 faces, Johnson's sub-algorithm written out). It
stops when the duality gap ‖v‖² − v·w is below ``GAP_REL`` ‖v‖² (polytopes: exactly, a vertex
repeats), so the distance is exact to rounding for polytopes and to a relative 1e-13 for a
cylinder's disc. Cores that meet have distance 0.

:func:`pose_clearances` evaluates every pair of one robot at N poses in the fixed order of
``solvers.interference.clearance.pair_table``. All functions are
``@njit(cache=True, nogil=True)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., Any])

#: GJK stops when ‖v‖² − v·w ≤ GAP_REL ‖v‖² (relative duality gap on the squared distance)
GAP_REL = 1e-13
#: at most this many GJK iterations (polytopes converge in a few; a disc in ~20–40)
MAX_ITERATIONS = 128


def jit(fn: F) -> F:
    return numba.njit(cache=True, fastmath=False, nogil=True)(fn)  # type: ignore[return-value]


@jit
def segment_params(
    p0x: float, p0y: float, p0z: float, p1x: float, p1y: float, p1z: float,
    q0x: float, q0y: float, q0z: float, q1x: float, q1y: float, q1z: float,
) -> tuple[float, float]:  # fmt: skip
    """The parameters (s, t) ∈ [0, 1]² of the closest points p0 + s (p1 − p0) and
    q0 + t (q1 − q0) of two segments, in closed form (Ericson 2005, §5.1.9, with degenerate
    segments handled); shared by :func:`segment_segment` and the worst-clearance kernel's
    scalar twin, so both give the same bits."""
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    d2x, d2y, d2z = q1x - q0x, q1y - q0y, q1z - q0z
    rx, ry, rz = p0x - q0x, p0y - q0y, p0z - q0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    tiny = 1e-300
    if a <= tiny and e <= tiny:
        s = 0.0
        t = 0.0
    elif a <= tiny:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= tiny:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-14 * a * e else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    return s, t


@jit
def segment_segment(p0: Any, p1: Any, q0: Any, q1: Any, wit: Any) -> float:
    """Distance [m] of segments p0–p1 and q0–q1 (3,) (:func:`segment_params`); the closest
    points go to wit (2, 3)."""
    s, t = segment_params(
        p0[0], p0[1], p0[2], p1[0], p1[1], p1[2], q0[0], q0[1], q0[2], q1[0], q1[1], q1[2]
    )
    for k in range(3):
        wit[0, k] = p0[k] + s * (p1[k] - p0[k])
        wit[1, k] = q0[k] + t * (q1[k] - q0[k])
    gx, gy, gz = wit[0, 0] - wit[1, 0], wit[0, 1] - wit[1, 1], wit[0, 2] - wit[1, 2]
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@jit
def _support(
    verts: Any, s: int, e: int, disc: float, axis: Any, dx: float, dy: float, dz: float, out: Any
) -> None:
    """Support point of conv(verts[s:e]) ⊕ disc(disc ⊥ axis) in direction d -> out (3,)."""
    best = -np.inf
    kb = s
    for k in range(s, e):
        val = verts[k, 0] * dx + verts[k, 1] * dy + verts[k, 2] * dz
        if val > best:
            best = val
            kb = k
    out[0] = verts[kb, 0]
    out[1] = verts[kb, 1]
    out[2] = verts[kb, 2]
    if disc > 0.0:
        # d's part perpendicular to the axis, projected twice: once is not enough when d is
        # nearly along the axis (the rounding of the first projection then tilts q/|q| out of
        # the disc's plane, and the support point leaves the cylinder)
        dot = dx * axis[0] + dy * axis[1] + dz * axis[2]
        qx, qy, qz = dx - dot * axis[0], dy - dot * axis[1], dz - dot * axis[2]
        dot = qx * axis[0] + qy * axis[1] + qz * axis[2]
        qx, qy, qz = qx - dot * axis[0], qy - dot * axis[1], qz - dot * axis[2]
        nq = math.sqrt(qx * qx + qy * qy + qz * qz)
        dn = math.sqrt(dx * dx + dy * dy + dz * dz)
        if nq > 1e-12 * dn:  # else d is along the axis: every disc point supports (error
            # ≤ 1e-12 disc |d| in the support value)
            out[0] += disc * qx / nq
            out[1] += disc * qy / nq
            out[2] += disc * qz / nq


@jit
def _closest_on_simplex(
    Y: Any, n: int, lam: Any, G: Any, w1: Any, idx: Any, holding: int = 0
) -> int:
    """Barycentric coordinates lam (4,) of the point of conv(Y[:n]) closest to the origin
    (faces enumerated, module doc); returns the bit mask of the face used. ``holding`` a bit
    mask: the faces holding one of those points first (GJK's newest support point lies on
    the closest face of the grown simplex: half the faces), every face when none of them is
    admissible (rounding); 0: every face. Scratch: G (3, 3), w1 (10,), idx (4,) int."""
    best = np.inf
    best_mask = 1
    rhs = w1[0:3]
    mu = w1[3:6]
    trial = w1[6:10]
    for i in range(4):
        lam[i] = 0.0
    lam[0] = 1.0
    found = False
    for attempt in range(2):  # the faces holding ``holding``; then every face
        if attempt == 1 and (found or not holding):
            break
        for mask in range(1, 1 << n):
            if attempt == 0 and holding and not (mask & holding):
                continue
            k = 0
            for i in range(n):
                if mask & (1 << i):
                    idx[k] = i
                    k += 1
            i0 = idx[0]
            q = k - 1
            ok = True
            if q > 0:
                scale = 0.0
                for r in range(q):
                    for c in range(q):
                        acc = 0.0
                        for d in range(3):
                            acc += (Y[idx[r + 1], d] - Y[i0, d]) * (Y[idx[c + 1], d] - Y[i0, d])
                        G[r, c] = acc
                    scale = max(scale, G[r, r])
                    acc = 0.0
                    for d in range(3):
                        acc -= (Y[idx[r + 1], d] - Y[i0, d]) * Y[i0, d]
                    rhs[r] = acc
                # Gaussian elimination with partial pivoting on the q x q system
                for col in range(q):
                    piv = col
                    for r in range(col + 1, q):
                        if abs(G[r, col]) > abs(G[piv, col]):
                            piv = r
                    if abs(G[piv, col]) <= 1e-12 * scale or scale <= 0.0:
                        ok = False
                        break
                    if piv != col:
                        for c in range(q):
                            tmp = G[col, c]
                            G[col, c] = G[piv, c]
                            G[piv, c] = tmp
                        tmp = rhs[col]
                        rhs[col] = rhs[piv]
                        rhs[piv] = tmp
                    for r in range(col + 1, q):
                        fct = G[r, col] / G[col, col]
                        for c in range(col, q):
                            G[r, c] -= fct * G[col, c]
                        rhs[r] -= fct * rhs[col]
                if not ok:
                    continue
                for r in range(q - 1, -1, -1):
                    acc = rhs[r]
                    for c in range(r + 1, q):
                        acc -= G[r, c] * mu[c]
                    mu[r] = acc / G[r, r]
            l0 = 1.0
            for r in range(q):
                l0 -= mu[r]
            if l0 < 0.0:
                continue
            for r in range(q):
                if mu[r] < 0.0:
                    ok = False
            if not ok:
                continue
            for i in range(4):
                trial[i] = 0.0
            trial[i0] = l0
            for r in range(q):
                trial[idx[r + 1]] = mu[r]
            vx = 0.0
            vy = 0.0
            vz = 0.0
            for i in range(n):
                vx += trial[i] * Y[i, 0]
                vy += trial[i] * Y[i, 1]
                vz += trial[i] * Y[i, 2]
            nv = vx * vx + vy * vy + vz * vz
            if nv < best:
                best = nv
                best_mask = mask
                found = True
                for i in range(4):
                    lam[i] = trial[i]
    return best_mask


@jit
def gjk(
    va: Any,
    sa: int,
    ea: int,
    disc_a: float,
    axis_a: Any,
    vb: Any,
    sb: int,
    eb: int,
    disc_b: float,
    axis_b: Any,
    wit: Any,
) -> float:
    """Distance [m] between the cores A = conv(va[sa:ea]) ⊕ disc_a and B (module doc); the
    closest points go to wit (2, 3) (A's, B's). 0 when the cores meet."""
    return gjk_ws(
        va,
        sa,
        ea,
        disc_a,
        axis_a,
        vb,
        sb,
        eb,
        disc_b,
        axis_b,
        wit,
        np.empty((18, 3)),
        np.empty(14),
        np.empty(4, dtype=np.int64),
    )


@jit
def gjk_ws(
    va: Any,
    sa: int,
    ea: int,
    disc_a: float,
    axis_a: Any,
    vb: Any,
    sb: int,
    eb: int,
    disc_b: float,
    axis_b: Any,
    wit: Any,
    w3: Any,
    w1: Any,
    idx: Any,
) -> float:
    """:func:`gjk` with caller-owned scratch: w3 (18, 3), w1 (14,), idx (4,) int."""
    Y = w3[0:4]
    PA = w3[4:8]
    PB = w3[8:12]
    a = w3[12]
    b = w3[13]
    v = w3[14]
    G = w3[15:18]
    lam = w1[10:14]
    for i in range(4):
        lam[i] = 0.0
    for d in range(3):
        PA[0, d] = va[sa, d]
        PB[0, d] = vb[sb, d]
        Y[0, d] = va[sa, d] - vb[sb, d]
    n = 1
    lam[0] = 1.0
    for d in range(3):
        v[d] = Y[0, d]
    scale = 0.0
    for k in range(sa, ea):
        for d in range(3):
            scale = max(scale, abs(va[k, d]))
    for k in range(sb, eb):
        for d in range(3):
            scale = max(scale, abs(vb[k, d]))
    scale = max(scale + disc_a + disc_b, 1e-300)
    touch = (1e-15 * scale) ** 2
    for _ in range(MAX_ITERATIONS):
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if vv <= touch:
            break
        _support(va, sa, ea, disc_a, axis_a, -v[0], -v[1], -v[2], a)
        _support(vb, sb, eb, disc_b, axis_b, v[0], v[1], v[2], b)
        wx, wy, wz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
        vw = v[0] * wx + v[1] * wy + v[2] * wz
        if vv - vw <= GAP_REL * vv:
            break
        repeated = False
        for i in range(n):
            if Y[i, 0] == wx and Y[i, 1] == wy and Y[i, 2] == wz:
                repeated = True
        if repeated:
            break
        Y[n, 0], Y[n, 1], Y[n, 2] = wx, wy, wz
        for d in range(3):
            PA[n, d] = a[d]
            PB[n, d] = b[d]
        n += 1
        mask = _closest_on_simplex(Y, n, lam, G, w1, idx)
        # keep the face's points only
        k = 0
        for i in range(n):
            if mask & (1 << i):
                for d in range(3):
                    Y[k, d] = Y[i, d]
                    PA[k, d] = PA[i, d]
                    PB[k, d] = PB[i, d]
                lam[k] = lam[i]
                k += 1
        n = k
        for d in range(3):
            acc = 0.0
            for i in range(n):
                acc += lam[i] * Y[i, d]
            v[d] = acc
        nv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if n == 4 or nv >= vv:  # origin enclosed, or no progress (rounding): done
            if nv >= vv:
                break
            v[0] = 0.0
            v[1] = 0.0
            v[2] = 0.0
            break
    for d in range(3):
        acc_a = 0.0
        acc_b = 0.0
        for i in range(n):
            acc_a += lam[i] * PA[i, d]
            acc_b += lam[i] * PB[i, d]
        wit[0, d] = acc_a
        wit[1, d] = acc_b
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@jit
def pose_clearances(
    E: Any,
    Bw: Any,
    R: Any,
    P: Any,
    radius: Any,
    shared: Any,
    excl: float,
    pp_verts: Any,
    pp_start: Any,
    ob_verts: Any,
    ob_start: Any,
    ob_radius: Any,
    ob_disc: Any,
    ob_axis: Any,
    ob_centre: Any,
    ob_bound: Any,
    pp_centre: Any,
    pp_bound: float,
    far: float,
    out: Any,
    wit: Any,
) -> None:
    """Clearances [m] of every pair at N poses (order: ``clearance.pair_table``).

    E (N, m, 3) cable exit points A'_i and Bw (N, m, 3) anchors B_i in F_b [m]; R (N, 3, 3),
    P (N, 3) the platform poses; radius (m,) cable radii [m]; shared (m, m) int: 1 the pair
    shares its exit point, 2 its anchor, 0 neither; excl the end exclusion [m]; platform parts
    in F_p: pp_verts (k, 3), pp_start (n_parts + 1,); obstacles in F_b: ob_verts, ob_start
    (K + 1,), ob_radius (K,) ball radii, ob_disc (K,) disc radii, ob_axis (K, 3).
    Bounding spheres: ob_centre (K, 3), ob_bound (K,) (ball radius included) of the
    obstacles; pp_centre (3,) in F_p, pp_bound of all platform parts. A pair with an obstacle
    whose bounding-sphere lower bound exceeds ``far`` [m] gets that lower bound instead of its
    exact clearance (witness points zero); far = inf: every value exact.
    Output: out (N, n_pairs) [m], wit (N, n_pairs, 2, 3) closest points."""
    N = E.shape[0]
    m = E.shape[1]
    n_parts = pp_start.shape[0] - 1
    K = ob_start.shape[0] - 1
    seg = np.empty((2, 3))
    seg2 = np.empty((2, 3))
    w = np.empty((2, 3))
    zaxis = np.zeros(3)
    zaxis[2] = 1.0
    parts = np.empty((pp_verts.shape[0], 3))
    w3 = np.empty((18, 3))
    w1 = np.empty(14)
    idx = np.empty(4, dtype=np.int64)
    pc = np.empty(3)
    for n in range(N):
        for d in range(3):
            pc[d] = (
                P[n, d]
                + R[n, d, 0] * pp_centre[0]
                + R[n, d, 1] * pp_centre[1]
                + R[n, d, 2] * pp_centre[2]
            )
        # platform parts in F_b
        for k in range(pp_verts.shape[0]):
            for d in range(3):
                parts[k, d] = (
                    P[n, d]
                    + R[n, d, 0] * pp_verts[k, 0]
                    + R[n, d, 1] * pp_verts[k, 1]
                    + R[n, d, 2] * pp_verts[k, 2]
                )
        c = 0
        for i in range(m):
            for j in range(i + 1, m):
                cut = pair_exclusion(E, Bw, n, i, j, shared[i, j], excl, radius[i] + radius[j])
                _cable_ends(E, Bw, n, i, shared[i, j], cut, seg)
                _cable_ends(E, Bw, n, j, shared[i, j], cut, seg2)
                dist = segment_segment(seg[0], seg[1], seg2[0], seg2[1], w)
                out[n, c] = dist - radius[i] - radius[j]
                wit[n, c] = w
                c += 1
        if n_parts > 0:
            for i in range(m):
                _cable_ends(E, Bw, n, i, 2, excl, seg)
                best = np.inf
                for q in range(n_parts):
                    dist = gjk_ws(
                        seg,
                        0,
                        2,
                        0.0,
                        zaxis,
                        parts,
                        pp_start[q],
                        pp_start[q + 1],
                        0.0,
                        zaxis,
                        w,
                        w3,
                        w1,
                        idx,
                    )
                    if dist < best:
                        best = dist
                        wit[n, c] = w
                out[n, c] = best - radius[i]
                c += 1
        for i in range(m):
            for d in range(3):
                seg[0, d] = E[n, i, d]
                seg[1, d] = Bw[n, i, d]
            for k in range(K):
                lower = _point_segment(ob_centre[k], seg) - ob_bound[k] - radius[i]
                if lower > far:
                    out[n, c] = lower
                    wit[n, c] = 0.0
                    c += 1
                    continue
                dist = gjk_ws(
                    seg,
                    0,
                    2,
                    0.0,
                    zaxis,
                    ob_verts,
                    ob_start[k],
                    ob_start[k + 1],
                    ob_disc[k],
                    ob_axis[k],
                    w,
                    w3,
                    w1,
                    idx,
                )
                out[n, c] = dist - radius[i] - ob_radius[k]
                wit[n, c] = w
                c += 1
        if n_parts > 0:
            for k in range(K):
                gx = pc[0] - ob_centre[k, 0]
                gy = pc[1] - ob_centre[k, 1]
                gz = pc[2] - ob_centre[k, 2]
                lower = math.sqrt(gx * gx + gy * gy + gz * gz) - pp_bound - ob_bound[k]
                if lower > far:
                    out[n, c] = lower
                    wit[n, c] = 0.0
                    c += 1
                    continue
                best = np.inf
                for q in range(n_parts):
                    dist = gjk_ws(
                        parts,
                        pp_start[q],
                        pp_start[q + 1],
                        0.0,
                        zaxis,
                        ob_verts,
                        ob_start[k],
                        ob_start[k + 1],
                        ob_disc[k],
                        ob_axis[k],
                        w,
                        w3,
                        w1,
                        idx,
                    )
                    if dist < best:
                        best = dist
                        wit[n, c] = w
                out[n, c] = best - ob_radius[k]
                c += 1


@jit
def _point_segment(x: Any, seg: Any) -> float:
    """Distance [m] of point x (3,) from the segment seg (2, 3)."""
    dx, dy, dz = seg[1, 0] - seg[0, 0], seg[1, 1] - seg[0, 1], seg[1, 2] - seg[0, 2]
    rx, ry, rz = x[0] - seg[0, 0], x[1] - seg[0, 1], x[2] - seg[0, 2]
    dd = dx * dx + dy * dy + dz * dz
    t = min(max((rx * dx + ry * dy + rz * dz) / dd, 0.0), 1.0) if dd > 0.0 else 0.0
    ex, ey, ez = rx - t * dx, ry - t * dy, rz - t * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@jit
def pair_exclusion(
    E: Any, Bw: Any, n: int, i: int, j: int, shared: int, excl: float, rsum: float
) -> float:
    """The length [m] of cables i and j not compared with each other from their shared end
    (``models.collision``'s rule): ``excl`` beyond the convergence zone, where two straight
    cables tied at one point overlap by construction: out to s* = (r_i + r_j) / (2 sin(θ/2))
    along each (θ the angle between them at that point; the chord between the points at s* is
    r_i + r_j). When s* + excl reaches the shorter cable's length the cables lie along each
    other, and they are compared from ``excl`` (an interference). 0 when no end is shared."""
    if shared == 0:
        return 0.0
    if shared == 1:  # the exit point is shared: directions towards the anchors
        ux, uy, uz = Bw[n, i, 0] - E[n, i, 0], Bw[n, i, 1] - E[n, i, 1], Bw[n, i, 2] - E[n, i, 2]
        vx, vy, vz = Bw[n, j, 0] - E[n, j, 0], Bw[n, j, 1] - E[n, j, 1], Bw[n, j, 2] - E[n, j, 2]
    else:  # the anchor is shared: directions towards the exits
        ux, uy, uz = E[n, i, 0] - Bw[n, i, 0], E[n, i, 1] - Bw[n, i, 1], E[n, i, 2] - Bw[n, i, 2]
        vx, vy, vz = E[n, j, 0] - Bw[n, j, 0], E[n, j, 1] - Bw[n, j, 1], E[n, j, 2] - Bw[n, j, 2]
    li = math.sqrt(ux * ux + uy * uy + uz * uz)
    lj = math.sqrt(vx * vx + vy * vy + vz * vz)
    if li == 0.0 or lj == 0.0:
        return excl
    # sin(θ/2) = |u/|u| − v/|v|| / 2, without the cancellation of (1 − cos θ) / 2
    dx, dy, dz = ux / li - vx / lj, uy / li - vy / lj, uz / li - vz / lj
    half_sin = 0.5 * math.sqrt(dx * dx + dy * dy + dz * dz)
    if half_sin == 0.0:
        return excl
    cut = excl + rsum / (2.0 * half_sin)
    return cut if cut < min(li, lj) else excl


@jit
def _cable_ends(E: Any, Bw: Any, n: int, i: int, shared: int, excl: float, seg: Any) -> None:
    """Cable i's checked segment at pose n -> seg (2, 3) = [exit end, anchor end]: the whole
    cable, less ``excl`` metres at its exit (shared == 1) or anchor (shared == 2) end."""
    dx = E[n, i, 0] - Bw[n, i, 0]
    dy = E[n, i, 1] - Bw[n, i, 1]
    dz = E[n, i, 2] - Bw[n, i, 2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    frac = min(excl / length, 1.0) if length > 0.0 else 1.0
    for d in range(3):
        seg[0, d] = E[n, i, d]
        seg[1, d] = Bw[n, i, d]
    if shared == 1:
        for d in range(3):
            seg[0, d] = E[n, i, d] - frac * (E[n, i, d] - Bw[n, i, d])
    elif shared == 2:
        for d in range(3):
            seg[1, d] = Bw[n, i, d] + frac * (E[n, i, d] - Bw[n, i, d])
