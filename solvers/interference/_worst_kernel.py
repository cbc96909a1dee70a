"""Compiled (numba) worst clearance per pose by branch and bound, the whole batch in one call.

:func:`worst_clearances` gives, per pose, the smallest clearance over every pair of
``clearance.pair_table`` and its pair, without computing every pair exactly:

1. the geometry at the pose (R = Rz·Ry·Rx, anchors B_i = p + R b_i; model II the swivel
   pulley's tangent point A'_i by the angle-sum formulas of the workspace kernel's W columns,
   no trigonometric call), the platform's parts and their facet planes in F_b;
2. every cable pair exactly (closed form, cheap): the running minimum ``best``;
3. a cheap lower bound L for every other pair: a cable against an obstacle (or the platform
   against one), the distance of the bounding spheres; a cable against the platform, the
   segment's largest distance to one of a part's facet half-spaces (a convex polytope lies in
   each of its half-spaces, a segment's distance to a half-space is that of its nearer end);
4. exact GJK (``_kernel.gjk_ws``) only for the pairs whose bound could still decide:
   ascending L, stopping once L exceeds ``min(best, far)``; GJK itself stops once its own lower
   bound (the separating plane v·w / ‖v‖) exceeds that threshold.

A pair is never computed exactly when its bound exceeds ``best`` (it cannot be the minimum);
with ``far`` finite a bound above ``far`` stands for its pair. Hence: **worst ≤ far ⇒ worst is
exact** and its pair the exact worst pair (ties: the lowest pair index); worst > far ⇒ a lower
bound of the exact worst. ``far = inf``: always exact. ``verdict`` mode (for verdict-only maps)
also stops at the first exact value below ``margin`` (the pose interferes): the remaining
candidates then contribute their bounds (or, when a cable pair or a cable through the platform
decided it before the bounds, the robot's floor: the smallest −(sum of the ball radii) of any
pair), so worst stays a lower bound of the exact worst but is no longer exact below the
margin.

A pose whose geometry this kernel does not reproduce (model II with an anchor on a swivel axis
or on its sheave, anything non-finite) is flagged (``flag[n] = True``) for the reference path.
All functions are ``@njit(cache=True, nogil=True)`` with IEEE semantics.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from solvers.interference._kernel import (
    GAP_REL,
    MAX_ITERATIONS,
    _cable_ends,
    _closest_on_simplex,
    _point_segment,
    _support,
    jit,
    pair_exclusion,
    segment_params,
    segment_segment,
)

#: model II: an anchor within this distance [m] of its swivel axis goes to the reference path
AXIS_TOL = 1e-12
#: kinds of a GJK candidate
_CABLE_PLATFORM, _CABLE_OBSTACLE, _PLATFORM_OBSTACLE = 0, 1, 2


@jit
def gjk_until(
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
    ia: int,
    ib: int,
    stop: float,
    below: float,
    w3: Any,
    w1: Any,
    idx: Any,
    info: Any,
) -> float:
    """Core distance [m] of A = conv(va[sa:ea]) ⊕ disc_a and B (``_kernel.gjk_ws``: the same
    iteration and stopping rules; between polytopes the simplex step looks at the faces that
    hold the newest support point only, with a disc at every face as there), started from the
    vertices ia of A and ib of B, that also ends early: once a separating plane proves the
    distance above ``stop`` (returns that lower bound, info[0] = 1), or once the current
    simplex point is closer than ``below`` (returns that upper bound, info[0] = 2).
    info[0] = 0: the exact distance. stop < 0: returns 0 at once (info[0] = 1)."""
    info[0] = 0
    if stop < 0.0:
        info[0] = 1
        return 0.0
    Y = w3[0:4]
    a = w3[12]
    b = w3[13]
    v = w3[14]
    G = w3[15:18]
    lam = w1[10:14]
    for i in range(4):
        lam[i] = 0.0
    for d in range(3):
        Y[0, d] = va[ia, d] - vb[ib, d]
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
    curved = disc_a > 0.0 or disc_b > 0.0
    stop2 = stop * stop
    below2 = below * below if below > 0.0 else -1.0
    for _ in range(MAX_ITERATIONS):
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if vv <= touch:
            break
        if vv < below2:
            info[0] = 2
            return math.sqrt(vv)
        _support(va, sa, ea, disc_a, axis_a, -v[0], -v[1], -v[2], a)
        _support(vb, sb, eb, disc_b, axis_b, v[0], v[1], v[2], b)
        wx, wy, wz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
        vw = v[0] * wx + v[1] * wy + v[2] * wz
        if vw > 0.0 and vw * vw > stop2 * vv:  # v·w / |v| > stop: separated beyond stop
            info[0] = 1
            return vw / math.sqrt(vv)
        if vv - vw <= GAP_REL * vv:
            break
        repeated = False
        for i in range(n):
            if Y[i, 0] == wx and Y[i, 1] == wy and Y[i, 2] == wz:
                repeated = True
        if repeated:
            break
        Y[n, 0], Y[n, 1], Y[n, 2] = wx, wy, wz
        n += 1
        if curved:  # a disc: GJK's slow approach of a curved surface needs every face
            mask = _closest_on_simplex(Y, n, lam, G, w1, idx)
        else:
            mask = _closest_on_simplex(Y, n, lam, G, w1, idx, 1 << (n - 1))
        k = 0
        for i in range(n):
            if mask & (1 << i):
                for d in range(3):
                    Y[k, d] = Y[i, d]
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
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@jit
def _start_vertex(verts: Any, s: int, e: int, x: Any) -> int:
    """Index in [s, e) of the vertex nearest to point x (3,): a GJK start near the answer."""
    best = np.inf
    kb = s
    for k in range(s, e):
        dx, dy, dz = verts[k, 0] - x[0], verts[k, 1] - x[1], verts[k, 2] - x[2]
        dd = dx * dx + dy * dy + dz * dz
        if dd < best:
            best = dd
            kb = k
    return kb


@jit
def _geometry(
    X: Any,
    n: int,
    A: Any,
    axes: Any,
    prad: Any,
    pulleys: bool,
    b: Any,
    R: Any,
    E: Any,
    B: Any,
) -> bool:
    """Pose n of X (N, 6): R (3, 3), anchors B (1, m, 3) and cable exit ends E (1, m, 3) in
    F_b [m]. False: a geometry the reference path must decide (module doc)."""
    cx, sx = math.cos(X[n, 3]), math.sin(X[n, 3])
    cy, sy = math.cos(X[n, 4]), math.sin(X[n, 4])
    cz, sz = math.cos(X[n, 5]), math.sin(X[n, 5])
    R[0, 0] = cz * cy
    R[0, 1] = cz * sy * sx - sz * cx
    R[0, 2] = cz * sy * cx + sz * sx
    R[1, 0] = sz * cy
    R[1, 1] = sz * sy * sx + cz * cx
    R[1, 2] = sz * sy * cx - cz * sx
    R[2, 0] = -sy
    R[2, 1] = cy * sx
    R[2, 2] = cy * cx
    m = A.shape[0]
    for i in range(m):
        for d in range(3):
            B[0, i, d] = X[n, d] + (R[d, 0] * b[i, 0] + R[d, 1] * b[i, 1] + R[d, 2] * b[i, 2])
            E[0, i, d] = A[i, d]
        r = prad[i]
        if pulleys and r > 0.0:
            w0, w1, w2 = axes[i, 0], axes[i, 1], axes[i, 2]
            d0, d1, d2 = B[0, i, 0] - A[i, 0], B[0, i, 1] - A[i, 1], B[0, i, 2] - A[i, 2]
            dw = d0 * w0 + d1 * w1 + d2 * w2
            q0, q1, q2 = d0 - dw * w0, d1 - dw * w1, d2 - dw * w2
            h = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if not h > AXIS_TOL:
                return False
            x0, x1, x2 = q0 / h, q1 / h, q2 / h
            du = h - r
            D2 = du * du + dw * dw
            if not D2 - r * r > 0.0:  # B on or inside the sheave
                return False
            free = math.sqrt(D2 - r * r)
            # φ = atan2(d_w, d_u) + arccos(r / D): cos φ, sin φ by the angle sum
            cphi = (du * r - dw * free) / D2
            sphi = (dw * r + du * free) / D2
            E[0, i, 0] = (A[i, 0] + r * x0) + r * (cphi * x0 + sphi * w0)
            E[0, i, 1] = (A[i, 1] + r * x1) + r * (cphi * x1 + sphi * w1)
            E[0, i, 2] = (A[i, 2] + r * x2) + r * (cphi * x2 + sphi * w2)
        for d in range(3):
            if not (math.isfinite(E[0, i, d]) and math.isfinite(B[0, i, d])):
                return False
    return True


@jit
def _seg_seg(
    p0x: float,
    p0y: float,
    p0z: float,
    p1x: float,
    p1y: float,
    p1z: float,
    q0x: float,
    q0y: float,
    q0z: float,
    q1x: float,
    q1y: float,
    q1z: float,
) -> float:
    """``_kernel.segment_segment`` on scalars (the same ``segment_params``, so the same value to
    the bit), without the witness points."""
    s, t = segment_params(p0x, p0y, p0z, p1x, p1y, p1z, q0x, q0y, q0z, q1x, q1y, q1z)
    gx = (p0x + s * (p1x - p0x)) - (q0x + t * (q1x - q0x))
    gy = (p0y + s * (p1y - p0y)) - (q0y + t * (q1y - q0y))
    gz = (p0z + s * (p1z - p0z)) - (q0z + t * (q1z - q0z))
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@jit
def _halfspace_bound(seg: Any, planes: Any, s: int, e: int) -> float:
    """Lower bound [m] of the distance of segment seg (2, 3) from the polytope inside the
    planes[s:e] (n, h) rows (n·x ≤ h, |n| = 1, in F_b): max over planes of the nearer end's
    signed distance, at least 0 — and −1.0 when the segment meets the polytope (its clip by
    every half-space, Cyrus–Beck, is not empty: the core distance is 0, to the planes' 1e-12
    slack). 0 without planes (nothing known)."""
    if e <= s:
        return 0.0
    best = 0.0
    lo = 0.0
    hi = 1.0
    for f in range(s, e):
        a0 = planes[f, 0] * seg[0, 0] + planes[f, 1] * seg[0, 1] + planes[f, 2] * seg[0, 2]
        a1 = planes[f, 0] * seg[1, 0] + planes[f, 1] * seg[1, 1] + planes[f, 2] * seg[1, 2]
        h = planes[f, 3]
        v = min(a0, a1) - h
        if v > best:
            best = v
        # the part of the segment inside this half-space: a0 + t (a1 − a0) ≤ h
        if a0 > h and a1 > h:
            hi = -1.0
        elif a0 > h:
            lo = max(lo, (a0 - h) / (a0 - a1))
        elif a1 > h:
            hi = min(hi, (h - a0) / (a1 - a0))
    if lo <= hi:
        return -1.0
    return best


@jit
def worst_clearances(
    X: Any,
    A: Any,
    axes: Any,
    prad: Any,
    pulleys: bool,
    b: Any,
    radius: Any,
    shared: Any,
    excl: float,
    pp_verts: Any,
    pp_start: Any,
    pp_planes: Any,
    pl_start: Any,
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
    margin: float,
    verdict: bool,
    floor: float,
    worst: Any,
    pair: Any,
    flag: Any,
) -> None:
    """Worst clearance per pose (module doc) at poses X (N, 6) [m, rad].

    Robot: A (m, 3) exit points, axes (m, 3) swivel axes, prad (m,) sheave radii [m], pulleys
    (model II), b (m, 3) anchors in F_p; radius (m,) cable radii; shared (m, m) and excl as
    ``_kernel.pose_clearances``; platform parts in F_p: pp_verts (k, 3), pp_start (q + 1,),
    facet planes pp_planes (f, 4) rows (n, h) with n·x ≤ h and pl_start (q + 1,); obstacles
    and bounding spheres as ``_kernel.pose_clearances``. far [m]: bounds above it stand for
    their pair; margin [m] and verdict: stop at the first exact value below margin.
    Output: worst (N,) [m] (+inf with no pair), pair (N,) int64 (−1 none), flag (N,) bool."""
    N = X.shape[0]
    m = A.shape[0]
    n_parts = pp_start.shape[0] - 1
    K = ob_start.shape[0] - 1
    n_cc = m * (m - 1) // 2
    base_cp = n_cc
    base_co = n_cc + (m if n_parts > 0 else 0)
    base_po = base_co + m * K
    n_cand = (m if n_parts > 0 else 0) + m * K + (K if n_parts > 0 else 0)
    R = np.empty((3, 3))
    E = np.empty((1, m, 3))
    B = np.empty((1, m, 3))
    seg = np.empty((2, 3))
    seg2 = np.empty((2, 3))
    w = np.empty((2, 3))
    zaxis = np.zeros(3)
    zaxis[2] = 1.0
    parts = np.empty((pp_verts.shape[0], 3))
    planes = np.empty((pp_planes.shape[0], 4))
    w3 = np.empty((18, 3))
    w1 = np.empty(14)
    idx = np.empty(4, dtype=np.int64)
    pc = np.empty(3)
    c_low = np.empty(n_cand)
    c_kind = np.empty(n_cand, dtype=np.int64)
    c_i = np.empty(n_cand, dtype=np.int64)
    c_k = np.empty(n_cand, dtype=np.int64)
    info = np.zeros(1, dtype=np.int64)
    for n in range(N):
        flag[n] = False
        if not _geometry(X, n, A, axes, prad, pulleys, b, R, E, B):
            flag[n] = True
            worst[n] = np.nan
            pair[n] = -1
            continue
        best = np.inf
        best_pair = -1
        # 2. cable pairs, exact
        c = 0
        for i in range(m):
            for j in range(i + 1, m):
                if shared[i, j] == 0:
                    dist = _seg_seg(
                        E[0, i, 0], E[0, i, 1], E[0, i, 2], B[0, i, 0], B[0, i, 1], B[0, i, 2],
                        E[0, j, 0], E[0, j, 1], E[0, j, 2], B[0, j, 0], B[0, j, 1], B[0, j, 2],
                    )  # fmt: skip
                else:
                    cut = pair_exclusion(E, B, 0, i, j, shared[i, j], excl, radius[i] + radius[j])
                    _cable_ends(E, B, 0, i, shared[i, j], cut, seg)
                    _cable_ends(E, B, 0, j, shared[i, j], cut, seg2)
                    dist = segment_segment(seg[0], seg[1], seg2[0], seg2[1], w)
                v = dist - radius[i] - radius[j]
                if v < best:
                    best = v
                    best_pair = c
                c += 1
        if verdict and best < margin:  # decided: the floor bounds every other pair
            worst[n] = min(best, floor)
            pair[n] = best_pair
            continue
        # 3. bounds of the other pairs (candidates for GJK)
        nc = 0
        if n_parts > 0:
            for d in range(3):
                pc[d] = X[n, d] + (
                    R[d, 0] * pp_centre[0] + R[d, 1] * pp_centre[1] + R[d, 2] * pp_centre[2]
                )
            for f in range(pp_planes.shape[0]):
                n0 = (
                    R[0, 0] * pp_planes[f, 0]
                    + R[0, 1] * pp_planes[f, 1]
                    + R[0, 2] * pp_planes[f, 2]
                )
                n1 = (
                    R[1, 0] * pp_planes[f, 0]
                    + R[1, 1] * pp_planes[f, 1]
                    + R[1, 2] * pp_planes[f, 2]
                )
                n2 = (
                    R[2, 0] * pp_planes[f, 0]
                    + R[2, 1] * pp_planes[f, 1]
                    + R[2, 2] * pp_planes[f, 2]
                )
                planes[f, 0] = n0
                planes[f, 1] = n1
                planes[f, 2] = n2
                planes[f, 3] = pp_planes[f, 3] + n0 * X[n, 0] + n1 * X[n, 1] + n2 * X[n, 2]
            for i in range(m):
                _cable_ends(E, B, 0, i, 2, excl, seg)
                low = np.inf
                for q in range(n_parts):
                    low = min(low, _halfspace_bound(seg, planes, pl_start[q], pl_start[q + 1]))
                if low < 0.0:  # the cable meets a part: exact, the floor −r
                    if -radius[i] < best or (-radius[i] == best and base_cp + i < best_pair):
                        best = -radius[i]
                        best_pair = base_cp + i
                    continue
                c_low[nc] = low - radius[i]
                c_kind[nc] = _CABLE_PLATFORM
                c_i[nc] = i
                c_k[nc] = 0
                nc += 1
            if verdict and best < margin:  # a cable through the platform decided it
                worst[n] = min(best, floor)
                pair[n] = best_pair
                continue
        for i in range(m):
            for d in range(3):
                seg[0, d] = E[0, i, d]
                seg[1, d] = B[0, i, d]
            for k in range(K):
                c_low[nc] = _point_segment(ob_centre[k], seg) - ob_bound[k] - radius[i]
                c_kind[nc] = _CABLE_OBSTACLE
                c_i[nc] = i
                c_k[nc] = k
                nc += 1
        if n_parts > 0:
            for k in range(K):
                gx = pc[0] - ob_centre[k, 0]
                gy = pc[1] - ob_centre[k, 1]
                gz = pc[2] - ob_centre[k, 2]
                c_low[nc] = math.sqrt(gx * gx + gy * gy + gz * gz) - pp_bound - ob_bound[k]
                c_kind[nc] = _PLATFORM_OBSTACLE
                c_i[nc] = -1
                c_k[nc] = k
                nc += 1
        # keep the candidates that could decide, in ascending bound (insertion sort: few)
        cut = min(best, far)
        kept = 0
        for t in range(nc):
            if c_low[t] <= cut:
                low, kind, ci, ck = c_low[t], c_kind[t], c_i[t], c_k[t]
                s = kept
                while s > 0 and c_low[s - 1] > low:
                    c_low[s] = c_low[s - 1]
                    c_kind[s] = c_kind[s - 1]
                    c_i[s] = c_i[s - 1]
                    c_k[s] = c_k[s - 1]
                    s -= 1
                c_low[s] = low
                c_kind[s] = kind
                c_i[s] = ci
                c_k[s] = ck
                kept += 1
            elif c_low[t] < best:  # a bound above far stands for its pair
                best = c_low[t]
                best_pair = _pair_index(c_kind[t], c_i[t], c_k[t], K, base_cp, base_co, base_po)
        # 4. exact values where they can decide
        placed = False
        proven = False
        for t in range(kept):
            cut = min(best, far)
            if c_low[t] > cut or proven or (verdict and best < margin):
                if c_low[t] < best:  # the remaining candidates' smallest bound
                    best = c_low[t]
                    best_pair = _pair_index(c_kind[t], c_i[t], c_k[t], K, base_cp, base_co, base_po)
                break
            kind, i, k = c_kind[t], c_i[t], c_k[t]
            if kind == _CABLE_PLATFORM:
                _cable_ends(E, B, 0, i, 2, excl, seg)
                if not placed:
                    _place(X, n, R, pp_verts, parts)
                    placed = True
                balls = radius[i]
                p_idx = base_cp + i
            elif kind == _CABLE_OBSTACLE:
                for d in range(3):
                    seg[0, d] = E[0, i, d]
                    seg[1, d] = B[0, i, d]
                balls = radius[i] + ob_radius[k]
                p_idx = base_co + i * K + k
            else:
                if not placed:
                    _place(X, n, R, pp_verts, parts)
                    placed = True
                balls = ob_radius[k]
                p_idx = base_po + k
            below = margin + balls if verdict else -1.0
            core = np.inf
            state = 1
            if kind == _CABLE_OBSTACLE:
                ia = 0 if _sq(seg, 0, ob_centre[k]) <= _sq(seg, 1, ob_centre[k]) else 1
                ib = _start_vertex(ob_verts, ob_start[k], ob_start[k + 1], seg[ia])
                core = gjk_until(
                    seg, 0, 2, 0.0, zaxis, ob_verts, ob_start[k], ob_start[k + 1], ob_disc[k],
                    ob_axis[k], ia, ib, cut + balls, below, w3, w1, idx, info,
                )  # fmt: skip
                state = info[0]
            else:
                for q in range(n_parts):
                    s0, s1 = pp_start[q], pp_start[q + 1]
                    if kind == _CABLE_PLATFORM:  # from the anchor end and its nearest vertex
                        ib = _start_vertex(parts, s0, s1, seg[1])
                        dist = gjk_until(
                            seg, 0, 2, 0.0, zaxis, parts, s0, s1, 0.0, zaxis, 1, ib,
                            cut + balls, below, w3, w1, idx, info,
                        )  # fmt: skip
                    else:
                        ia = _start_vertex(parts, s0, s1, ob_centre[k])
                        ib = _start_vertex(ob_verts, ob_start[k], ob_start[k + 1], pc)
                        dist = gjk_until(
                            parts, s0, s1, 0.0, zaxis, ob_verts, ob_start[k], ob_start[k + 1],
                            ob_disc[k], ob_axis[k], ia, ib, cut + balls, below, w3, w1, idx, info,
                        )  # fmt: skip
                    if info[0] == 2:  # closer than the margin: interference proven
                        core = dist
                        state = 2
                        break
                    if dist < core:
                        core = dist
                        state = info[0]
            v = core - balls
            if state == 2:  # verdict mode: a lower bound below the margin stands for the pair
                v = min(c_low[t], v)
                proven = True
            if v < best or (v == best and p_idx < best_pair):
                best = v
                best_pair = p_idx
        worst[n] = best
        pair[n] = best_pair


@jit
def _pair_index(kind: int, i: int, k: int, K: int, base_cp: int, base_co: int, base_po: int) -> int:
    """The pair_table index of a candidate."""
    if kind == _CABLE_PLATFORM:
        return base_cp + i
    if kind == _CABLE_OBSTACLE:
        return base_co + i * K + k
    return base_po + k


@jit
def _place(X: Any, n: int, R: Any, pp_verts: Any, parts: Any) -> None:
    """The platform's vertices in F_b at pose n -> parts (k, 3), as ``_kernel.pose_clearances``."""
    for q in range(pp_verts.shape[0]):
        for d in range(3):
            parts[q, d] = (
                X[n, d]
                + R[d, 0] * pp_verts[q, 0]
                + R[d, 1] * pp_verts[q, 1]
                + R[d, 2] * pp_verts[q, 2]
            )


@jit
def _sq(seg: Any, e: int, x: Any) -> float:
    """Squared distance of segment end e of seg (2, 3) from point x (3,)."""
    dx, dy, dz = seg[e, 0] - x[0], seg[e, 1] - x[1], seg[e, 2] - x[2]
    return dx * dx + dy * dy + dz * dz
