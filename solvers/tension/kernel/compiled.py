"""Compiled (numba) hot path for redundancy-2 polygon methods (barycenter, SOTDA corners, IS).

Same method as the Python reference path (:mod:`solvers.tension.polygon`, ``sotda.corners``,
``stiffness_affine``), step for step, so results agree to rounding:

1. W (6, m) and lengths from the pose (model I: point exit points, from the differences
   A − p − R b; a cable shorter than the length tolerance gives ``SINGULAR`` before any
   division; model II: swivel pulleys, ``models.fastpath`` formulas);
2. partition parametrisation t = t_p + N λ with λ = (t_j1, t_j2) of the context's free pair:
   one 6×6 LU with partial pivoting of W_B (basic cables), three right-hand sides
   (ill-conditioned → ``FALLBACK``, the caller uses the reference path, which falls back to
   the SVD);
3. Sutherland–Hodgman clipping of the box of the free cables' bounds by the other 2(m − 2)
   half-planes, deepest cut first (same order, tolerance and labels as the reference), then
   the consecutive-duplicate merge and the shoelace area centroid (``polygon.centroid``,
   compiled);
4. SOTDA corners: K(λ) = K_0 + λ_1 K_1 + λ_2 K_2 with K_0 = K_p + K_g + K_a(t_p),
   K_j = K_a(N[:, j]) (model I: the per-cable closed form as sums over the cables,
   :func:`stiffness_point`; model II K_a(c) = −Σ_j (∂W/∂X_j) c with ∂W/∂X_j analytic,
   :func:`pulley_derivatives`), one 6×6 solve per corner and at the barycenter, four (or a
   last three) side by side (:func:`solve_lanes`; the bits of the pivoting solver, which
   multiplies by its pivots' reciprocals); only corners where sym K(λ)
   is positive definite (Cholesky) are eligible, tested in order of displacement until one
   is, and the result is tested the same way (``UNSTABLE`` when no stable choice exists; its
   smallest eigenvalue, a LAPACK call, is computed from the record's K by the reader:
   ``kernel.polygon.record_stability``);
5. λ = BM, SO or BM + ν (SO − BM), t, ‖W t + w‖∞, the bound margins and the verdict
   (``solvers.tension.verdict``, compiled) — the ``finish`` fields.

The barycenter (area centroid) is affine invariant, so its tensions do not depend on the
basis; corners are the same set in any basis.

Calling convention (:mod:`solvers.tension.kernel.records`): the two entries
:func:`cycle_point` (model I) and :func:`cycle_pulleys` (model II) take

    (robot record, request, bounds (2, m), probe_d (2, 6), mode, nu, gravity, fixed, out)

— the per-robot constants in one record, the per-call inputs in one request (pose | wrench |
controller force), scalars mode / ν / gravity (1: add the gravity wrench) / fixed (1: a cable
with t_min = t_max) — and fill one output record, read by its named slots, returning the code.
Model I works on flat row-major arrays (W (6 m,), R b_i (3 m,), N (2 m,), indexed by
arithmetic: a ``reshape`` is a call into numba's C helper, a 1-D slice costs next to nothing)
and forms W, the lengths, the wrench, t_p and N in the output record's own slots.

All functions are ``@njit(cache=True, fastmath=False, nogil=True, error_model="numpy")`` (IEEE
division: no zero test before each division, which also lets the compiler vectorise the
branch-free loops; every division of the kernel is guarded by its own test, and a non-finite
result is caught by the finiteness checks); compiled code is cached in
``__pycache__`` (see :func:`solvers.tension.warmup`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt

from models.kinematics import short_cable_tolerance as _short_cable_tolerance
from models.rotation import rotation_tuple as _rotation_tuple
from solvers.tension.kernel import records
from solvers.tension.kernel.records import (
    IN_CONTROLLER,
    IN_POSE,
    IN_WRENCH,
    MAX_MAGNITUDE,
    N_HEADER,
    O_AREA,
    O_BM_VALUE,
    O_CODE,
    O_CORNER,
    O_DISPLACEMENT,
    O_KIND,
    O_MARGIN_MAX,
    O_MARGIN_MIN,
    O_NV,
    O_RESIDUAL,
    O_SCALE,
    O_SO_VALUE,
    O_STABLE,
    O_STABLE_AT,
    O_VERDICT,
    R_BASIC,
    R_GRAVITY,
    R_J1,
    R_J2,
    R_M,
    R_WEIGHT,
    OutputLayout,
    RobotLayout,
)
from solvers.tension.polygon import centroid as _centroid
from solvers.tension.verdict import DEGENERATE as V_DEGENERATE
from solvers.tension.verdict import FEASIBLE as V_FEASIBLE
from solvers.tension.verdict import verdict_code as _verdict_code

Array = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
#: a rotation matrix R (3, 3) as its nine entries, row-major (``models.rotation.rotation_tuple``)
Rotation = tuple[float, ...]
#: K_g's entries (3, 3), (3, 5), (4, 4), (4, 5), the only ones a gravity wrench gives
GravityStiffness = tuple[float, float, float, float]
F = TypeVar("F", bound=Callable[..., Any])

BOX_LABEL = 1 << 30
#: result codes: OK; EMPTY polygon; FALLBACK (ill-conditioned, the reference path decides);
#: SINGULAR (a cable of ~zero length: W undefined); UNSTABLE (SO modes: no elastically
#: stable corner, or the selected point is not stable); INVALID (a request entry is not
#: finite or beyond MAX_MAGNITUDE: the caller's input validation decides)
OK, EMPTY, FALLBACK, SINGULAR, UNSTABLE, INVALID = 0, 1, 2, 3, 4, 5
#: selection modes
MODE_BM, MODE_SO, MODE_IS = 0, 1, 2
#: polygon kinds, indexed by the KIND_* codes
KINDS = ("empty", "point", "segment", "polygon")
#: polygon kinds (index into KINDS) as the kernel reports them
KIND_EMPTY, KIND_POINT, KIND_SEGMENT, KIND_POLYGON = range(4)


def jit(fn: F) -> F:
    return numba.njit(
        cache=True,
        fastmath=False,
        nogil=True,  # type: ignore[return-value]
        error_model="numpy",
    )(fn)


def jit_inline(fn: F) -> F:
    """:func:`jit`, inlined into its callers before compilation (a step called with constant
    arguments is compiled as straight-line code with constant indices)."""
    return numba.njit(
        cache=True,
        fastmath=False,
        nogil=True,  # type: ignore[return-value]
        error_model="numpy",
        inline="always",
    )(fn)


#: compiled copies of the one rule / formula / layout (tests check them against the reference)
short_cable_tolerance = numba.njit(cache=True, error_model="numpy")(_short_cable_tolerance)
verdict_code = numba.njit(cache=True, error_model="numpy")(_verdict_code)
centroid = cast(
    Callable[[Array, Array], tuple[float, float, float]],  # the reference's
    numba.njit(cache=True, error_model="numpy")(_centroid),
)  # lists, for arrays
robot_layout = numba.njit(cache=True, error_model="numpy")(records.robot_layout)
output_layout = numba.njit(cache=True, error_model="numpy")(records.output_layout)


@jit
def robot_arrays(robot: Array) -> tuple[RobotLayout, Array, Array]:
    """(layout, exit points A (m, 3), anchors b_i (m, 3)) of the robot record (views)."""
    m = int(robot[R_M])
    rl = robot_layout(m)
    A = robot[rl.exit_points : rl.exit_points + 3 * m].reshape((m, 3))
    Bp = robot[rl.anchors : rl.anchors + 3 * m].reshape((m, 3))
    return rl, A, Bp


@jit
def request_ok(request: Array) -> bool:
    """Every request entry finite and within ±MAX_MAGNITUDE."""
    for i in range(request.shape[0]):  # noqa: SIM110 (numba: a loop, not all(generator))
        if not abs(request[i]) <= MAX_MAGNITUDE:  # also False for NaN
            return False
    return True


# --- geometry -------------------------------------------------------------------------------
_rotation9 = numba.njit(cache=True, error_model="numpy")(_rotation_tuple)


@jit
def rotation_into(ax: float, ay: float, az: float, R: Array) -> None:
    """R = Rz·Ry·Rx (3, 3) into R (compiled ``models.rotation.rotation_tuple``)."""
    r = _rotation9(ax, ay, az)
    R[0, 0], R[0, 1], R[0, 2] = r[0], r[1], r[2]
    R[1, 0], R[1, 1], R[1, 2] = r[3], r[4], r[5]
    R[2, 0], R[2, 1], R[2, 2] = r[6], r[7], r[8]


@jit
def rotation(ax: float, ay: float, az: float) -> Array:
    """R = Rz·Ry·Rx (3, 3) (:func:`rotation_into` into a new array)."""
    R = np.empty((3, 3))
    rotation_into(ax, ay, az, R)
    return R


@jit
def length_tolerance(pose: Array, A: Array) -> float:
    """``models.kinematics.short_cable_tolerance`` for exit points A (m, 3) at pose (6,)."""
    ext = 0.0
    for i in range(A.shape[0]):
        for c in range(3):
            ext = max(ext, abs(A[i, c]))
    return short_cable_tolerance(ext, max(abs(pose[0]), abs(pose[1]), abs(pose[2])))


@jit
def wrench_point(pose: Array, A: Array, Bp: Array) -> tuple[Array, Array, Array, bool]:
    """(W (6, m), lengths (m,), b = R b_i (m, 3), ok) for point exit points (model I)
    (:func:`point_columns` on a robot record of A and Bp alone, into new arrays)."""
    m = A.shape[0]
    rec = np.empty(6 * m)
    for i in range(m):
        for c in range(3):
            rec[3 * i + c] = A[i, c]
            rec[3 * m + 3 * i + c] = Bp[i, c]
    W = np.empty((6, m))
    ln = np.empty(m)
    b = np.empty((m, 3))
    r = _rotation9(pose[3], pose[4], pose[5])
    ok = point_columns(rec, 0, 3 * m, m, pose, r, W.ravel(), ln, b.ravel())
    return W, ln, b, ok


@jit
def point_columns(
    robot: Array,
    ea: int,
    eb: int,
    m: int,
    pose: Array,
    r: Rotation,
    W: Array,
    ln: Array,
    b: Array,
) -> bool:
    """W (6 m,), lengths (m,) and b = R b_i (3 m,) into W, ln, b for point exit points (model
    I) at the pose (6,) with rotation r (R row-major, :func:`rotation_into`'s tuple), from the
    differences A_i − p − R b_i; False (W undefined: its short columns 0) if a cable is
    shorter than :func:`length_tolerance`. A (m, 3) and b_i (m, 3) are read row-major from
    ``robot`` at offsets ea and eb; W is row-major (6, m) (W[r m + i]), b row-major (m, 3)."""
    ext = 0.0
    for k in range(3 * m):
        ext = max(ext, abs(robot[ea + k]))
    tol = short_cable_tolerance(ext, max(abs(pose[0]), abs(pose[1]), abs(pose[2])))
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    p0, p1, p2 = pose[0], pose[1], pose[2]
    ok = True
    for i in range(m):
        qa, qb = ea + 3 * i, eb + 3 * i
        B0, B1, B2 = robot[qb], robot[qb + 1], robot[qb + 2]
        b0 = r00 * B0 + r01 * B1 + r02 * B2
        b1 = r10 * B0 + r11 * B1 + r12 * B2
        b2 = r20 * B0 + r21 * B1 + r22 * B2
        b[3 * i], b[3 * i + 1], b[3 * i + 2] = b0, b1, b2
        n0 = robot[qa] - p0 - b0
        n1 = robot[qa + 1] - p1 - b1
        n2 = robot[qa + 2] - p2 - b2
        li = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        ln[i] = li
        if not li > tol:
            ok = False
            for q in range(6):
                W[q * m + i] = 0.0
            continue
        u0, u1, u2 = n0 / li, n1 / li, n2 / li
        W[i] = u0
        W[m + i] = u1
        W[2 * m + i] = u2
        W[3 * m + i] = b1 * u2 - b2 * u1
        W[4 * m + i] = b2 * u0 - b0 * u2
        W[5 * m + i] = b0 * u1 - b1 * u0
    return ok


@jit
def lu_solve(A: Array, B: Array) -> bool:
    """Solve A X = B in place (A (n, n) overwritten by its LU, B (n, k) by X); False if singular.

    Gaussian elimination with partial pivoting (row order as LAPACK dgetrf: first max |a|)."""
    n = A.shape[0]
    k = B.shape[1]
    for c in range(n):
        p = c
        big = abs(A[c, c])
        for r in range(c + 1, n):
            v = abs(A[r, c])
            if v > big:
                big = v
                p = r
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[p, j]
                A[p, j] = tmp
            for j in range(k):
                tmp = B[c, j]
                B[c, j] = B[p, j]
                B[p, j] = tmp
        piv = A[c, c]
        for r in range(c + 1, n):
            f = A[r, c] / piv
            if f != 0.0:
                for j in range(c + 1, n):
                    A[r, j] -= f * A[c, j]
                for j in range(k):
                    B[r, j] -= f * B[c, j]
    for c in range(n - 1, -1, -1):
        piv = A[c, c]
        for j in range(k):
            s = B[c, j]
            for q in range(c + 1, n):
                s -= A[c, q] * B[q, j]
            B[c, j] = s / piv
    return True


@jit
def lu_solve63(a: Array, x: Array) -> bool:
    """:func:`lu_solve` for a 6×6 system with three right-hand sides stored flat: a (36,)
    row-major overwritten by its LU, x (18,) (row-major (6, 3)) by the solution; False if
    singular. The same operations in the same order (so the same bits), at a size the
    compiler unrolls."""
    for c in range(6):
        p = c
        big = abs(a[7 * c])
        for r in range(c + 1, 6):
            v = abs(a[6 * r + c])
            if v > big:
                big = v
                p = r
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != c:
            for j in range(6):
                tmp = a[6 * c + j]
                a[6 * c + j] = a[6 * p + j]
                a[6 * p + j] = tmp
            for j in range(3):
                tmp = x[3 * c + j]
                x[3 * c + j] = x[3 * p + j]
                x[3 * p + j] = tmp
        piv = a[7 * c]
        for r in range(c + 1, 6):
            f = a[6 * r + c] / piv
            if f != 0.0:
                for j in range(c + 1, 6):
                    a[6 * r + j] -= f * a[6 * c + j]
                for j in range(3):
                    x[3 * r + j] -= f * x[3 * c + j]
    for c in range(5, -1, -1):
        piv = a[7 * c]
        for j in range(3):
            s = x[3 * c + j]
            for q in range(c + 1, 6):
                s -= a[6 * c + q] * x[3 * q + j]
            x[3 * c + j] = s / piv
    return True


@jit
def partition(
    W: Array,
    m: int,
    w: Array,
    j1: int,
    j2: int,
    basic: IntArray,
    tp: Array,
    N: Array,
    WB: Array,
    rhs: Array,
) -> bool:
    """t_p (m,), N (2 m,) (row-major (m, 2)) with λ = (t_j1, t_j2)
    (``polygon.partition_parametrisation``) for W (6 m,) row-major (6, m); WB (36,) and rhs
    (18,) are scratch (W_B (6, 6) and the right-hand sides (6, 3), row-major). tp and N are
    written only on success."""
    for r in range(6):
        for c in range(6):
            WB[6 * r + c] = W[r * m + basic[c]]
        rhs[3 * r] = w[r]
        rhs[3 * r + 1] = W[r * m + j1]
        rhs[3 * r + 2] = W[r * m + j2]
    if not lu_solve63(WB, rhs):
        return False
    for r in range(6):
        if not (abs(rhs[3 * r + 1]) < 1e3 and abs(rhs[3 * r + 2]) < 1e3):
            return False
    tp[:m] = 0.0
    N[: 2 * m] = 0.0
    for r in range(6):
        i = basic[r]
        tp[i] = -rhs[3 * r]
        N[2 * i] = -rhs[3 * r + 1]
        N[2 * i + 1] = -rhs[3 * r + 2]
    N[2 * j1] = 1.0
    N[2 * j2 + 1] = 1.0
    return True


# --- polygon --------------------------------------------------------------------------------
@jit
def clip_box(
    x0: float,
    x1: float,
    y0: float,
    y1: float,
    box_labels: IntArray,
    a1: Array,
    a2: Array,
    bb: Array,
    labels: IntArray,
    nc: int,
    tol: float,
    xs: Array,
    ys: Array,
    ls: IntArray,
    fw: Array,
    iw: IntArray,
) -> int:
    """``polygon.clip_polygon`` with a box start; corners into xs, ys, ls; returns their
    count. fw (5 cap,) and iw (2 cap,) are scratch (cap = xs.shape[0])."""
    cap = xs.shape[0]
    if x0 > x1 + tol or y0 > y1 + tol:
        return 0
    # two corner lists, each clip writes the other (fw[4 cap:5 cap]: the signed distances)
    cx, cy, cl = fw[0:cap], fw[cap : 2 * cap], iw[0:cap]
    nx, ny, nl = fw[2 * cap : 3 * cap], fw[3 * cap : 4 * cap], iw[cap : 2 * cap]
    s = fw[4 * cap : 5 * cap]
    cx[0], cx[1], cx[2], cx[3] = x0, x1, x1, x0
    cy[0], cy[1], cy[2], cy[3] = y0, y0, y1, y1
    for q in range(4):
        cl[q] = box_labels[q]
    n = 4
    for h in range(nc):
        if n == 0:
            break
        c1, c2, cb, lab = a1[h], a2[h], bb[h], labels[h]
        smax = -math.inf
        for q in range(n):
            sq = c1 * cx[q] + c2 * cy[q] - cb
            s[q] = sq
            smax = sq if sq > smax else smax
        if smax <= tol:
            continue
        k = 0
        # edge (q, q + 1 mod n): the current corner carried over from the previous edge
        x, y, sc = cx[0], cy[0], s[0]
        for q in range(n):
            lk = cl[q]
            qn = q + 1 if q + 1 < n else 0
            xn, yn, sn = cx[qn], cy[qn], s[qn]
            if sc <= tol:
                nx[k] = x
                ny[k] = y
                if sn > tol:
                    if sc < 0.0:
                        tau = sc / (sc - sn)
                        nl[k] = lk
                        k += 1
                        nx[k] = x + tau * (xn - x)
                        ny[k] = y + tau * (yn - y)
                    nl[k] = lab
                else:
                    nl[k] = lk
                k += 1
            elif sn < 0.0:
                tau = sc / (sc - sn)
                nx[k] = x + tau * (xn - x)
                ny[k] = y + tau * (yn - y)
                nl[k] = lk
                k += 1
            x, y, sc = xn, yn, sn
        cx, nx = nx, cx
        cy, ny = ny, cy
        cl, nl = nl, cl
        n = k
    # merge consecutive duplicates (``polygon._dedupe``)
    if n <= 1:
        for q in range(n):
            xs[q], ys[q], ls[q] = cx[q], cy[q], cl[q]
        return n
    k = 0
    for q in range(n):
        if k > 0 and abs(cx[q] - xs[k - 1]) <= tol and abs(cy[q] - ys[k - 1]) <= tol:
            ls[k - 1] = cl[q]
            continue
        xs[k], ys[k], ls[k] = cx[q], cy[q], cl[q]
        k += 1
    while k > 1 and abs(xs[0] - xs[k - 1]) <= tol and abs(ys[0] - ys[k - 1]) <= tol:
        ls[0] = ls[k - 1]
        k -= 1
    return k


@jit
def polygon_partition(
    tp: Array,
    N: Array,
    lo: Array,
    hi: Array,
    j1: int,
    j2: int,
    xs: Array,
    ys: Array,
    ls: IntArray,
    fw: Array,
    iw: IntArray,
) -> int:
    """``polygon.polygon_from_partition`` for t_p (m,), N (2 m,) (row-major (m, 2)): corners
    into xs, ys, ls; returns their count.
    fw (8 m + 5 cap,) and iw (6 m + 4 + 2 cap,) are scratch (cap = xs.shape[0])."""
    m = tp.shape[0]
    scale = 1.0
    for i in range(m):
        scale = max(scale, hi[i], abs(tp[i]))
    tol = 1e-12 * scale
    x0, x1 = lo[j1] - tp[j1], hi[j1] - tp[j1]
    y0, y1 = lo[j2] - tp[j2], hi[j2] - tp[j2]
    cut = fw[0 : 2 * m]
    a1 = fw[2 * m : 4 * m]
    a2 = fw[4 * m : 6 * m]
    bb = fw[6 * m : 8 * m]
    code = iw[0 : 2 * m]  # the half-plane: 2 i + 1 for cable i's upper bound, 2 i its lower
    labels = iw[4 * m : 6 * m]
    box = iw[6 * m : 6 * m + 4]
    nc = 0
    for i in range(m):
        if i == j1 or i == j2:  # noqa: SIM109 (two int compares, compiled)
            continue
        n1, n2 = N[2 * i], N[2 * i + 1]
        vmin = min(n1 * x0, n1 * x1) + min(n2 * y0, n2 * y1)
        vmax = max(n1 * x0, n1 * x1) + max(n2 * y0, n2 * y1)
        ch = vmax - (hi[i] - tp[i])
        cl = (lo[i] - tp[i]) - vmin
        if ch > tol:
            cut[nc], code[nc] = ch, 2 * i + 1
            nc += 1
        if cl > tol:
            cut[nc], code[nc] = cl, 2 * i
            nc += 1
    # sort descending by (cut, index, upper) like sorted(reverse=True) of the tuples; (index,
    # upper) compare as their code
    for a in range(1, nc):
        kc, kk = cut[a], code[a]
        b = a - 1
        while b >= 0 and (cut[b] < kc or (cut[b] == kc and code[b] < kk)):
            cut[b + 1], code[b + 1] = cut[b], code[b]
            b -= 1
        cut[b + 1], code[b + 1] = kc, kk
    for q in range(nc):
        i = code[q] >> 1
        if code[q] & 1:
            a1[q], a2[q], bb[q], labels[q] = N[2 * i], N[2 * i + 1], hi[i] - tp[i], -i - 1
        else:
            a1[q], a2[q], bb[q], labels[q] = -N[2 * i], -N[2 * i + 1], -(lo[i] - tp[i]), i
    box[0], box[1], box[2], box[3] = j2, -j1 - 1, -j2 - 1, j1
    return clip_box(
        x0, x1, y0, y1, box, a1, a2, bb, labels, nc, tol, xs, ys, ls, fw[8 * m :], iw[6 * m + 4 :]
    )


# --- stiffness ------------------------------------------------------------------------------
@jit
def stiffness_affine(
    W: Array,
    m: int,
    ln: Array,
    b: Array,
    kc: Array,
    tp: Array,
    N: Array,
    D: Array,
    use_d: bool,
    kg: GravityStiffness,
    K: Array,
    blk: Array,
) -> None:
    """K[0] = K_p + K_g + K_a(t_p), K[1] = K_a(N[:, 0]), K[2] = K_a(N[:, 1]) into K (108,),
    the three (6, 6) row-major one after the other, for W (6 m,) row-major (6, m), t_p (m,),
    N (2 m,) row-major (m, 2) and K_g's entries kg.

    use_d False: model I closed form (:func:`stiffness_point`), b = R b_i (3 m,) row-major
    (m, 3); use_d True: K_a(c)[:, j] = −Σ_i D[j, :, i] c_i (D (6·6·m,) the row-major (6, 6, m)
    ∂W/∂X_j, any model). blk (POINT_SCRATCH,) is scratch. Flat indices: the same sums in the
    same order as nested (3, 6, 6) loops, fewer address computations."""
    K[:108] = 0.0
    if not use_d:
        stiffness_point(W, m, ln, b, kc, tp, N, kg, K, blk)
        return
    # K_p = Σ_i k_i w_i w_iᵀ, cable by cable into all 36 entries at once (each entry's sum in
    # cable order, as a loop per entry would add it), then + K_g
    for i in range(m):
        for r in range(6):
            kr = kc[i] * W[r * m + i]
            for c in range(6):
                K[6 * r + c] += kr * W[c * m + i]
    add_gravity(K, kg)
    # K_a(c)[:, j] = −Σ_i D[j, :, i] c_i
    for j in range(6):
        for r in range(6):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            base = (6 * j + r) * m
            for i in range(m):
                dv = D[base + i]
                s0 += dv * tp[i]
                s1 += dv * N[2 * i]
                s2 += dv * N[2 * i + 1]
            K[6 * r + j] -= s0
            K[36 + 6 * r + j] -= s1
            K[72 + 6 * r + j] -= s2


@jit
def add_gravity(K: Array, kg: GravityStiffness) -> None:
    """K[:36] += K_g from its entries kg (its other entries are 0: adding them would leave
    every sum as it is)."""
    K[21] += kg[0]
    K[23] += kg[1]
    K[28] += kg[2]
    K[29] += kg[3]


#: scratch of :func:`stiffness_point`: a cable's products (42,), then their sums (3, 42)
POINT_SCRATCH = 4 * 42


@jit
def stiffness_point(
    W: Array,
    m: int,
    ln: Array,
    b: Array,
    kc: Array,
    tp: Array,
    N: Array,
    kg: GravityStiffness,
    K: Array,
    sw: Array,
) -> None:
    """Model I: K_p + K_g + K_a(t_p), K_a(N[:, 0]), K_a(N[:, 1]) added into K (108,) (zero
    on entry), from sums over the cables.

    Per cable (``stiffness_affine`` module doc) K_a(c) = Σ_i (c_i / l_i) blk_i + Σ_i c_i
    [[0, 0], [0, (u_i·b_i) I − b_i u_iᵀ]] with blk_i = G_iᵀ (I − u_i u_iᵀ) G_i, G_i =
    [I, −[b_i]x] (3, 6), = G_iᵀ G_i − w_i w_iᵀ (w_i = G_iᵀ u_i = [u_i; b_i × u_i], the column
    of W), and G_iᵀ G_i = [[I, −[b_i]x], [[b_i]x, |b_i|² I − b_i b_iᵀ]]. So each coefficient
    matrix is assembled from 42 sums over the cables: Σ α_i w_i w_iᵀ (the 21 entries of a
    symmetric matrix; α_i = −c_i / l_i, plus k_i for K[0], which holds K_p), Σ c_i / l_i
    times 1, b_i, |b_i|², b_i b_iᵀ (6), and Σ c_i times u_i·b_i, b_i u_iᵀ (9). A cable's 42
    products are formed once, then added with its three weights (contiguous loops the
    compiler vectorises). W (6 m,), b (3 m,) and N (2 m,) row-major as
    :func:`stiffness_affine`; sw (POINT_SCRATCH,) is scratch."""
    E = sw[0:42]
    acc = sw[42:168]
    acc[:] = 0.0
    for i in range(m):
        w0, w1, w2 = W[i], W[m + i], W[2 * m + i]
        w3, w4, w5 = W[3 * m + i], W[4 * m + i], W[5 * m + i]
        # w_r w_c, r ≤ c, row by row
        E[0], E[1], E[2], E[3], E[4], E[5] = w0 * w0, w0 * w1, w0 * w2, w0 * w3, w0 * w4, w0 * w5
        E[6], E[7], E[8], E[9], E[10] = w1 * w1, w1 * w2, w1 * w3, w1 * w4, w1 * w5
        E[11], E[12], E[13], E[14] = w2 * w2, w2 * w3, w2 * w4, w2 * w5
        E[15], E[16], E[17] = w3 * w3, w3 * w4, w3 * w5
        E[18], E[19], E[20] = w4 * w4, w4 * w5, w5 * w5
        il = 1.0 / ln[i]
        bx, by, bz = b[3 * i], b[3 * i + 1], b[3 * i + 2]
        E[21], E[22], E[23], E[24] = il, bx * il, by * il, bz * il
        E[25] = (bx * bx + by * by + bz * bz) * il
        E[26], E[27], E[28] = bx * bx * il, bx * by * il, bx * bz * il
        E[29], E[30], E[31] = by * by * il, by * bz * il, bz * bz * il
        E[32] = w0 * bx + w1 * by + w2 * bz
        E[33], E[34], E[35] = bx * w0, bx * w1, bx * w2
        E[36], E[37], E[38] = by * w0, by * w1, by * w2
        E[39], E[40], E[41] = bz * w0, bz * w1, bz * w2
        c0, c1, c2 = tp[i], N[2 * i], N[2 * i + 1]
        a0, a1, a2 = kc[i] - c0 * il, -c1 * il, -c2 * il
        for t in range(21):
            e = E[t]
            acc[t] += a0 * e
            acc[42 + t] += a1 * e
            acc[84 + t] += a2 * e
        for t in range(21, 42):
            e = E[t]
            acc[t] += c0 * e
            acc[42 + t] += c1 * e
            acc[84 + t] += c2 * e
    add_gravity(K, kg)
    for q in range(3):
        kq, o = 36 * q, 42 * q
        t = 0
        for r in range(6):
            for c in range(r, 6):
                K[kq + 6 * r + c] += acc[o + t]
                if c != r:
                    K[kq + 6 * c + r] += acc[o + t]
                t += 1
        S, B0, B1, B2, nb = acc[o + 21], acc[o + 22], acc[o + 23], acc[o + 24], acc[o + 25]
        # G part: S I; −[B]x upper right, [B]x lower left ([B]x = [[0, −B2, B1], [B2, 0,
        # −B0], [−B1, B0, 0]]); lower right Σ s (|b|² I − b bᵀ) + Σ c ((u·b) I − b uᵀ)
        K[kq + 0] += S
        K[kq + 7] += S
        K[kq + 14] += S
        K[kq + 4] += B2
        K[kq + 5] -= B1
        K[kq + 9] -= B2
        K[kq + 11] += B0
        K[kq + 15] += B1
        K[kq + 16] -= B0
        K[kq + 19] -= B2
        K[kq + 20] += B1
        K[kq + 24] += B2
        K[kq + 26] -= B0
        K[kq + 30] -= B1
        K[kq + 31] += B0
        d = nb + acc[o + 32]
        b00, b01, b02 = acc[o + 26], acc[o + 27], acc[o + 28]
        b11, b12, b22 = acc[o + 29], acc[o + 30], acc[o + 31]
        K[kq + 21] += d - b00 - acc[o + 33]
        K[kq + 22] += -b01 - acc[o + 34]
        K[kq + 23] += -b02 - acc[o + 35]
        K[kq + 27] += -b01 - acc[o + 36]
        K[kq + 28] += d - b11 - acc[o + 37]
        K[kq + 29] += -b12 - acc[o + 38]
        K[kq + 33] += -b02 - acc[o + 39]
        K[kq + 34] += -b12 - acc[o + 40]
        K[kq + 35] += d - b22 - acc[o + 41]


@jit
def lu_solve6(a: Array, x: Array) -> bool:
    """:func:`lu_solve` for one 6×6 system stored flat: a (36,) row-major overwritten by its
    LU (the diagonal by the pivots' reciprocals), x (6,) by the solution; False if singular.
    The row order of :func:`lu_solve`, at a size the compiler unrolls; each pivot's
    reciprocal is formed once and multiplied (one division per column instead of one per
    row: the divisions are the chain's slowest steps), so the last bits may differ from
    :func:`lu_solve`'s."""
    for c in range(6):
        p = c
        big = abs(a[7 * c])
        for r in range(c + 1, 6):
            v = abs(a[6 * r + c])
            if v > big:
                big = v
                p = r
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != c:
            for j in range(6):
                tmp = a[6 * c + j]
                a[6 * c + j] = a[6 * p + j]
                a[6 * p + j] = tmp
            tmp = x[c]
            x[c] = x[p]
            x[p] = tmp
        ip = 1.0 / a[7 * c]
        a[7 * c] = ip
        for r in range(c + 1, 6):
            f = a[6 * r + c] * ip
            if f != 0.0:
                for j in range(c + 1, 6):
                    a[6 * r + j] -= f * a[6 * c + j]
                x[r] -= f * x[c]
    for c in range(5, -1, -1):
        s = x[c]
        for q in range(c + 1, 6):
            s -= a[6 * c + q] * x[q]
        x[c] = s * a[7 * c]
    return True


@jit
def displacement(
    K: Array, l1: float, l2: float, probe: Array, d: Array, A: Array, x: Array
) -> float:
    """dᵀ K(λ)⁻¹ δw (NaN if K(λ) is singular); K (108,) the flat K[0], K[1], K[2] (6, 6)
    each; A (36,) and x (6,) are scratch."""
    for t in range(36):
        A[t] = K[t] + l1 * K[36 + t] + l2 * K[72 + t]
    for r in range(6):
        x[r] = probe[r]
    if not lu_solve6(A, x):
        return math.nan
    s = 0.0
    for r in range(6):
        s += x[r] * d[r]
    return s


#: systems solved side by side by :func:`solve_lanes`, written out lane by lane
LANES = 4
#: :func:`solve_lanes`' work array: the systems (36 LANES,) lane-minor, a[LANES t + l] entry t
#: (row-major) of system l, then at these offsets the right-hand sides (6 LANES,), the lane
#: flags, the results, λ1 and λ2 (LANES each)
_X, _FLAGS, _F, _L1, _L2 = 36 * LANES, 42 * LANES, 43 * LANES, 44 * LANES, 45 * LANES
LANE_SCRATCH = 46 * LANES


@jit_inline
def lane_eliminate(a: Array, c: int, four: bool) -> None:
    """Elimination step c of :func:`solve_lanes` in its work array a: rows c + 1..5 of the
    four systems (three if not ``four``: the fourth lane is left as it is) and right-hand
    sides less their multiple of row c, and a lane's flag set where lu_solve6 would do
    otherwise (swap rows: an entry below the pivot larger in magnitude; fail: a pivot 0 or
    not finite; skip a row: a zero multiplier). Inlined with c and ``four`` constants:
    straight-line code with constant indices. The pivots are replaced by their reciprocals
    (:func:`lu_solve6`'s)."""
    cc = 28 * c
    p0, p1, p2, p3 = a[cc], a[cc + 1], a[cc + 2], a[cc + 3]
    v0, v1, v2, v3 = abs(p0), abs(p1), abs(p2), abs(p3)
    i0, i1, i2 = 1.0 / p0, 1.0 / p1, 1.0 / p2
    a[cc], a[cc + 1], a[cc + 2] = i0, i1, i2
    i3 = 1.0 / p3 if four else 0.0
    if four:
        a[cc + 3] = i3
    f0 = not (v0 > 0.0 and v0 < math.inf)
    f1 = not (v1 > 0.0 and v1 < math.inf)
    f2 = not (v2 > 0.0 and v2 < math.inf)
    f3 = not (v3 > 0.0 and v3 < math.inf)
    for r in range(c + 1, 6):
        rc = 4 * (6 * r + c)
        f0 |= abs(a[rc]) > v0
        f1 |= abs(a[rc + 1]) > v1
        f2 |= abs(a[rc + 2]) > v2
        f3 |= abs(a[rc + 3]) > v3
        g0, g1, g2, g3 = a[rc] * i0, a[rc + 1] * i1, a[rc + 2] * i2, a[rc + 3] * i3
        f0 |= g0 == 0.0
        f1 |= g1 == 0.0
        f2 |= g2 == 0.0
        f3 |= g3 == 0.0
        for j in range(c + 1, 7):  # j = 6: the right-hand side
            rj = 4 * (6 * r + j) if j < 6 else _X + 4 * r
            cj = 4 * (6 * c + j) if j < 6 else _X + 4 * c
            a[rj] -= g0 * a[cj]
            a[rj + 1] -= g1 * a[cj + 1]
            a[rj + 2] -= g2 * a[cj + 2]
            if four:
                a[rj + 3] -= g3 * a[cj + 3]
    if f0:
        a[_FLAGS] = 1.0
    if f1:
        a[_FLAGS + 1] = 1.0
    if f2:
        a[_FLAGS + 2] = 1.0
    if f3 or not four:
        a[_FLAGS + 3] = 1.0


@jit_inline
def lane_back(a: Array, c: int, four: bool) -> None:
    """Back substitution step c of :func:`solve_lanes` (c and ``four`` constants, as
    :func:`lane_eliminate`): x_c = (y_c − Σ_{j>c} u_cj x_j) (1 / u_cc) in each of the four
    lanes (three if not ``four``; the pivot's reciprocal is on the diagonal)."""
    xc = _X + 4 * c
    s0, s1, s2, s3 = a[xc], a[xc + 1], a[xc + 2], a[xc + 3]
    for j in range(c + 1, 6):
        cj, xj = 4 * (6 * c + j), _X + 4 * j
        s0 -= a[cj] * a[xj]
        s1 -= a[cj + 1] * a[xj + 1]
        s2 -= a[cj + 2] * a[xj + 2]
        if four:
            s3 -= a[cj + 3] * a[xj + 3]
    cc = 28 * c
    a[xc], a[xc + 1], a[xc + 2] = s0 * a[cc], s1 * a[cc + 1], s2 * a[cc + 2]
    if four:
        a[xc + 3] = s3 * a[cc + 3]


@jit_inline
def lanes(K: Array, probe: Array, d: Array, a: Array, four: bool) -> None:
    """:func:`solve_lanes` on four lanes, or three if not ``four`` (a constant: inlined as
    straight-line code); the fourth lane of three is flagged and its result NaN."""
    m0, m1, m2, m3 = a[_L1], a[_L1 + 1], a[_L1 + 2], a[_L1 + 3]
    n0, n1, n2, n3 = a[_L2], a[_L2 + 1], a[_L2 + 2], a[_L2 + 3]
    for t in range(36):
        k0, k1, k2 = K[t], K[36 + t], K[72 + t]
        a[4 * t] = k0 + m0 * k1 + n0 * k2
        a[4 * t + 1] = k0 + m1 * k1 + n1 * k2
        a[4 * t + 2] = k0 + m2 * k1 + n2 * k2
        if four:
            a[4 * t + 3] = k0 + m3 * k1 + n3 * k2
    for r in range(6):
        pr = probe[r]
        a[_X + 4 * r], a[_X + 4 * r + 1], a[_X + 4 * r + 2], a[_X + 4 * r + 3] = pr, pr, pr, pr
    a[_FLAGS], a[_FLAGS + 1], a[_FLAGS + 2], a[_FLAGS + 3] = 0.0, 0.0, 0.0, 0.0
    lane_eliminate(a, 0, four)
    lane_eliminate(a, 1, four)
    lane_eliminate(a, 2, four)
    lane_eliminate(a, 3, four)
    lane_eliminate(a, 4, four)
    lane_eliminate(a, 5, four)
    lane_back(a, 5, four)
    lane_back(a, 4, four)
    lane_back(a, 3, four)
    lane_back(a, 2, four)
    lane_back(a, 1, four)
    lane_back(a, 0, four)
    for q in range(4 if four else 3):
        s = 0.0
        for r in range(6):
            s += a[_X + 4 * r + q] * d[r]
        a[_F + q] = s if a[_FLAGS + q] == 0.0 else math.nan
    if not four:
        a[_F + 3] = math.nan


@jit
def solve_lanes(K: Array, probe: Array, d: Array, a: Array) -> None:
    """dᵀ K(λ_l)⁻¹ δw for the four points λ_l = (a[_L1 + l], a[_L2 + l]) at once, into
    a[_F + l]: the operations of :func:`lu_solve6` without its row swaps, the four systems
    interleaved in the work array a (LANE_SCRATCH,), so that each step is four independent
    operations the processor overlaps (one system alone is a chain of dependent divisions).
    Where lu_solve6 would swap rows, fail or skip a row, the lane's flag a[_FLAGS + l] is 1
    and its result NaN: the caller solves that system alone (:func:`displacement`).
    Elsewhere the flag is 0 and the result has the bits of :func:`displacement` (the same
    operations in the same order). K (108,) flat as :func:`displacement`."""
    lanes(K, probe, d, a, True)


@jit
def solve_lanes3(K: Array, probe: Array, d: Array, a: Array) -> None:
    """:func:`solve_lanes` on the first three lanes (a last block of three systems); the
    fourth is flagged, its result NaN."""
    lanes(K, probe, d, a, False)


@jit
def displacements(
    K: Array,
    xs: Array,
    ys: Array,
    n: int,
    bx: float,
    by: float,
    probe: Array,
    d: Array,
    fw: Array,
    f: Array,
) -> None:
    """f[k] = dᵀ K(λ_k)⁻¹ δw for the n corners λ_k = (xs[k], ys[k]) and f[n] at (bx, by)
    (NaN where K(λ) is singular), with the bits of :func:`displacement` per system:
    :func:`solve_lanes` on LANES systems at a time (a last block of three by
    :func:`solve_lanes3`, one of one or two padded with copies of the last system), a system
    it flags solved alone by :func:`displacement`. K (108,)
    flat; fw (LANE_SCRATCH,) scratch."""
    L = LANES
    ns = n + 1
    for k0 in range(0, ns, L):
        for q in range(L):
            k = min(k0 + q, ns - 1)
            fw[_L1 + q], fw[_L2 + q] = (xs[k], ys[k]) if k < n else (bx, by)
        if ns - k0 == 3:
            solve_lanes3(K, probe, d, fw)
        else:
            solve_lanes(K, probe, d, fw)
        for q in range(min(L, ns - k0)):
            f[k0 + q] = fw[_F + q]
            if fw[_FLAGS + q] != 0.0:  # solved alone (row swaps...); fw[:42] is free now
                l1, l2 = fw[_L1 + q], fw[_L2 + q]
                f[k0 + q] = displacement(K, l1, l2, probe, d, fw[:36], fw[36:42])


@jit
def is_stable(K: Array, l1: float, l2: float, S: Array) -> bool:
    """sym K(λ) positive definite (Cholesky succeeds): elastically stable at λ; K (108,) flat
    as :func:`displacement`; S (36,) is scratch (its lower triangle is left holding the
    factor; the factorisation reads only that triangle, so only it is formed)."""
    for r in range(6):
        for c in range(r + 1):
            u, v = 6 * r + c, 6 * c + r
            S[u] = 0.5 * (
                K[u] + l1 * K[36 + u] + l2 * K[72 + u] + K[v] + l1 * K[36 + v] + l2 * K[72 + v]
            )
    for j in range(6):
        acc = S[7 * j]
        for q in range(j):
            acc -= S[6 * j + q] * S[6 * j + q]
        if not acc > 0.0:
            return False
        dj = math.sqrt(acc)
        S[7 * j] = dj
        for r in range(j + 1, 6):
            v = S[6 * r + j]
            for q in range(j):
                v -= S[6 * r + q] * S[6 * j + q]
            S[6 * r + j] = v / dj
    return True


@jit
def best_stable(K: Array, xs: Array, ys: Array, f: Array, n: int, S: Array) -> tuple[int, int]:
    """(kb, ka) of ``sotda.best_stable`` over the n corners with displacements f (n,): kb the
    corner of least |f| among the elastically stable ones (:func:`is_stable`; −1 if none),
    ka that of least |f| among all (0 if every f is NaN); ties: the first corner. The
    corners are tested in order of increasing (|f|, index) until one is stable, so usually
    one Cholesky factorisation decides. S (36,) is scratch."""
    ka = 0
    lastv, lastk = -1.0, -1
    while True:
        kc = -1
        vc = math.inf
        for k in range(n):
            v = abs(f[k])
            if v < vc and (v > lastv or (v == lastv and k > lastk)):
                vc = v
                kc = k
        if kc < 0:
            return -1, ka
        if lastk < 0:
            ka = kc
        if is_stable(K, xs[kc], ys[kc], S):
            return kc, ka
        lastv, lastk = vc, kc


# --- one pose -------------------------------------------------------------------------------
@jit
def write_geometry(W: Array, ln: Array, w: Array, out: Array) -> OutputLayout:
    """The wrench w (6,), W (6 m,) row-major (6, m) and the lengths (m,) into the output
    record (every code reports them); returns the record's layout."""
    m = ln.shape[0]
    lay = output_layout(m)
    for r in range(6):
        out[lay.wrench + r] = w[r]
    for k in range(6 * m):
        out[lay.W + k] = W[k]
    for i in range(m):
        out[lay.lengths + i] = ln[i]
    return lay


@jit
def core_scratch(m: int) -> tuple[int, int]:
    """(float, int) scratch sizes of :func:`core_into` for m cables."""
    nv = 2 * m + 4
    return 9 * m + 8 * nv + 97 + POINT_SCRATCH + LANE_SCRATCH, 6 * m + 3 * nv + 10


@jit
def cycle_scratch(m: int) -> tuple[int, int]:
    """(float, int) scratch sizes of :func:`point_cycle` and :func:`pulley_cycle` for m
    cables (:func:`core_scratch` and the cycle's own arrays; the larger, model II's)."""
    nf, ni = core_scratch(m)
    return nf + 63 * m + 60, ni


@jit
def core(
    W: Array,
    ln: Array,
    b: Array,
    w: Array,
    kc: Array,
    D: Array,
    use_d: bool,
    Kg: Array,
    robot: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    fixed: int,
    out: Array,
) -> int:
    """:func:`core_into` for W (6, m), b (m, 3) and K_g (6, 6) (its gravity entries, the
    only ones :func:`gravity_stiffness` sets), the geometry written into the record and the
    scratch allocated here."""
    m = W.shape[1]
    Wf = np.empty(6 * m)
    bf = np.empty(3 * m)
    for i in range(m):
        for r in range(6):
            Wf[r * m + i] = W[r, i]
        for c in range(3):
            bf[3 * i + c] = b[i, c]
    lay = write_geometry(Wf, ln, w, out)
    nf, ni = core_scratch(m)
    return core_into(
        out[lay.W : lay.W + 6 * m],
        out[lay.lengths : lay.lengths + m],
        bf,
        out[lay.wrench : lay.wrench + 6],
        kc,
        D,
        use_d,
        (Kg[3, 3], Kg[3, 5], Kg[4, 4], Kg[4, 5]),
        robot,
        bounds,
        probe_d,
        mode,
        nu,
        fixed,
        out,
        np.empty(nf),
        np.empty(ni, dtype=np.int64),
    )


@jit
def core_into(
    W: Array,
    ln: Array,
    b: Array,
    w: Array,
    kc: Array,
    D: Array,
    use_d: bool,
    kg: GravityStiffness,
    robot: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    fixed: int,
    out: Array,
    fw: Array,
    iw: IntArray,
) -> int:
    """Polygon + selection for a given W (6 m,) row-major (6, m), lengths (m,), b = R b_i
    (3 m,) row-major (m, 3), w (6,), cable stiffness kc (m,), ∂W/∂X D (6·6·m,) if use_d and
    K_g's entries kg; W, the lengths and w are already in the output record (they may be
    its slots). Fills the rest of the record and returns the code. t_p, N and K(λ)'s
    coefficients are formed in the record; fw and iw (:func:`core_scratch`) are the scratch
    of every other step: one allocation per cycle instead of one per temporary."""
    m = ln.shape[0]
    lay = output_layout(m)
    lo, hi = bounds[0], bounds[1]
    probe, d = probe_d[0], probe_d[1]
    j1, j2 = int(robot[R_J1]), int(robot[R_J2])
    nvmax = 2 * m + 4
    tp = out[lay.particular : lay.particular + m]
    N = out[lay.null_basis : lay.null_basis + 2 * m]  # (m, 2) row-major
    Kf = out[lay.stiffness : lay.stiffness + 108]  # K[0], K[1], K[2] (6, 6) row-major
    WB = fw[0:36]  # W_B (6, 6) row-major
    rhs = fw[36:54]  # (6, 3) row-major
    A = fw[54:90]  # scratch of every displacement / stability test (6, 6) flat
    x = fw[90:96]
    o = 96
    xs = fw[o : o + nvmax]
    ys = fw[o + nvmax : o + 2 * nvmax]
    sys_f = fw[o + 2 * nvmax : o + 3 * nvmax + 1]  # displacements at the corners and BM
    o += 3 * nvmax + 1
    t = fw[o : o + m]
    blk = fw[o + m : o + m + POINT_SCRATCH]
    o += m + POINT_SCRATCH
    lanes = fw[o : o + LANE_SCRATCH]  # solve_lanes' scratch
    fw_poly = fw[o + LANE_SCRATCH : o + LANE_SCRATCH + 8 * m + 5 * nvmax]
    basic = iw[0:6]
    ls = iw[6 : 6 + nvmax]
    iw_poly = iw[6 + nvmax :]
    for r in range(6):
        basic[r] = int(robot[R_BASIC + r])
    out[O_VERDICT] = -1.0
    if not partition(W, m, w, j1, j2, basic, tp, N, WB, rhs):
        out[O_CODE] = FALLBACK
        return FALLBACK
    nv = polygon_partition(tp, N, lo, hi, j1, j2, xs, ys, ls, fw_poly, iw_poly)
    out[O_NV] = nv
    kind = KIND_EMPTY
    if nv == 0:
        code = EMPTY
        t = tp
    else:
        code = OK
        area, bx, by = centroid(xs[:nv], ys[:nv])
        kind = KIND_POINT if nv == 1 else (KIND_SEGMENT if area == 0.0 else KIND_POLYGON)
        out[O_AREA] = area
        out[lay.barycenter] = bx
        out[lay.barycenter + 1] = by
        for k in range(nv):
            out[lay.vertices + 2 * k] = xs[k]
            out[lay.vertices + 2 * k + 1] = ys[k]
            out[lay.active + 2 * k] = ls[k - 1] if k > 0 else ls[nv - 1]
            out[lay.active + 2 * k + 1] = ls[k]
            vt = lay.vertex_tensions + k * m
            for i in range(m):
                out[vt + i] = tp[i] + N[2 * i] * xs[k] + N[2 * i + 1] * ys[k]
        for i in range(m):
            out[lay.barycenter_tensions + i] = tp[i] + N[2 * i] * bx + N[2 * i + 1] * by
        l1, l2 = bx, by
        if mode != MODE_BM:
            stiffness_affine(W, m, ln, b, kc, tp, N, D, use_d, kg, Kf, blk)
            # best stable corner (``sotda.best_stable``); none stable: best of all, UNSTABLE
            displacements(Kf, xs, ys, nv, bx, by, probe, d, lanes, sys_f)
            for k in range(nv):
                out[lay.corner_values + k] = sys_f[k]
            kb, ka = best_stable(Kf, xs, ys, sys_f, nv, A)
            stable = kb >= 0
            out[O_STABLE] = 1.0 if stable else 0.0
            if kb < 0:
                kb = ka
            out[O_CORNER] = kb
            out[O_SO_VALUE] = sys_f[kb]
            out[O_BM_VALUE] = sys_f[nv]
            out[lay.so_lambda] = xs[kb]
            out[lay.so_lambda + 1] = ys[kb]
            if mode == MODE_SO:
                l1, l2 = xs[kb], ys[kb]
                out[O_DISPLACEMENT] = sys_f[kb]
                # elastic stability at λ: known when the corner is the stable one
                stable_at = stable or is_stable(Kf, l1, l2, A)
            else:
                l1 = bx + nu * (xs[kb] - bx)
                l2 = by + nu * (ys[kb] - by)
                out[O_DISPLACEMENT] = displacement(Kf, l1, l2, probe, d, A, x)
                # elastic stability at λ: sym K(λ) positive definite (Cholesky, the corners'
                # test); its smallest eigenvalue (a LAPACK call) is left to the record's reader
                stable_at = is_stable(Kf, l1, l2, A)
            out[O_STABLE_AT] = 1.0 if stable_at else 0.0
            if not stable or not stable_at:
                code = UNSTABLE
        out[lay.lam] = l1
        out[lay.lam + 1] = l2
        for i in range(m):
            t[i] = tp[i] + N[2 * i] * l1 + N[2 * i + 1] * l2
    out[O_CODE] = code
    out[O_KIND] = kind
    # finish(): residual, scale, margins, torques, verdict; an applicable answer (feasible /
    # degenerate) is then clamped into [t_min, t_max] (``verdict.clamp_applicable``) and its
    # residual and margins are those of the clamped tensions
    rl = robot_layout(m)
    torque = robot[rl.torque : rl.torque + m]
    hmax = 0.0
    for i in range(m):
        hmax = max(hmax, hi[i])
    finish_fields(W, w, t, lo, hi, torque, m, lay, out)
    if code == OK:
        v = verdict_code(
            out[O_RESIDUAL],
            out[O_SCALE],
            out[O_MARGIN_MIN],
            out[O_MARGIN_MAX],
            hmax,
            fixed != 0 or kind != KIND_POLYGON,
            math.nan,
        )
        out[O_VERDICT] = v
        if v == V_FEASIBLE or v == V_DEGENERATE:  # noqa: SIM109 (two int compares, compiled)
            moved = False
            for i in range(m):
                c = min(max(t[i], lo[i]), hi[i])
                if c != t[i]:
                    t[i] = c
                    moved = True
            if moved:
                finish_fields(W, w, t, lo, hi, torque, m, lay, out)
    return code


@jit
def finish_fields(
    W: Array,
    w: Array,
    t: Array,
    lo: Array,
    hi: Array,
    torque: Array,
    m: int,
    lay: OutputLayout,
    out: Array,
) -> None:
    """``finish.finish``'s numbers for t (m,) and W (6 m,) row-major (6, m): tensions,
    torques, ‖W t + w‖∞, the scale 1 + ‖w‖∞ + ‖W‖∞ ‖t‖∞ and the bound margins, written into
    the output record."""
    res = 0.0
    wmax = 0.0
    tmax = 0.0
    rowmax = 0.0
    for r in range(6):
        acc = w[r]
        rs = 0.0
        for i in range(m):
            acc += W[r * m + i] * t[i]
            rs += abs(W[r * m + i])
        res = max(res, abs(acc))
        wmax = max(wmax, abs(w[r]))
        rowmax = max(rowmax, rs)
    mmin = math.inf
    mmax = math.inf
    for i in range(m):
        tmax = max(tmax, abs(t[i]))
        mmin = min(mmin, t[i] - lo[i])
        mmax = min(mmax, hi[i] - t[i])
        out[lay.tensions + i] = t[i]
        out[lay.torques + i] = t[i] * torque[i]
    out[O_RESIDUAL] = res
    out[O_SCALE] = 1.0 + wmax + rowmax * tmax
    out[O_MARGIN_MIN] = mmin
    out[O_MARGIN_MAX] = mmax


@jit
def singular(out: Array) -> int:
    """Report SINGULAR (a cable of ~zero length) in a record already holding W (short
    columns 0), the lengths and w."""
    out[O_CODE] = SINGULAR
    out[O_VERDICT] = -1.0
    out[O_NV] = 0
    out[O_KIND] = KIND_EMPTY
    return SINGULAR


@jit
def gravity_stiffness(r: Rotation, robot: Array, mcom: int, g: float) -> GravityStiffness:
    """K_g = −[g]x [MS]x (6, 6) with MS = R (m s_p) (m s_p at offset mcom of the robot
    record), g = (0, 0, −g): its entries (3, 3), (3, 5), (4, 4), (4, 5), the others 0."""
    c0, c1, c2 = robot[mcom], robot[mcom + 1], robot[mcom + 2]
    ms0 = r[0] * c0 + r[1] * c1 + r[2] * c2
    ms1 = r[3] * c0 + r[4] * c1 + r[5] * c2
    ms2 = r[6] * c0 + r[7] * c1 + r[8] * c2
    # −[g]x [MS]x with g = (0, 0, −g): [g]x = [[0, g, 0], [−g, 0, 0], [0, 0, 0]]
    return -g * ms2, g * ms0, -g * ms2, g * ms1


@jit
def total_wrench(
    request: Array, r: Rotation, gravity: int, robot: Array, mcom: int, w: Array
) -> None:
    """w (6,) = wrench − controller force (the request's parts, 0 when absent), plus the
    gravity wrench w_g = [0, 0, −m g, (R m s_p) × (0, 0, −g)] if gravity (m s_p at offset
    mcom of the robot record)."""
    n = request.shape[0]
    for q in range(6):
        w[q] = 0.0
    for q in range(6):
        if n > IN_WRENCH:
            w[q] = request[IN_WRENCH + q]
        if n > IN_CONTROLLER:
            w[q] = w[q] - request[IN_CONTROLLER + q]
    if gravity != 0:
        g = robot[R_GRAVITY]
        c0, c1, c2 = robot[mcom], robot[mcom + 1], robot[mcom + 2]
        ms0 = r[0] * c0 + r[1] * c1 + r[2] * c2
        ms1 = r[3] * c0 + r[4] * c1 + r[5] * c2
        w[2] += -robot[R_WEIGHT]
        w[3] += -g * ms1
        w[4] += g * ms0


@jit
def cycle_stiffness(
    ln: Array, robot: Array, rl: RobotLayout, r: Rotation, mode: int, kc: Array
) -> GravityStiffness:
    """k_i = E S / (l_i + dead length) (m,) into kc and K_g's entries (SO modes; the
    barycenter needs neither: kc is left unset, K_g 0)."""
    if mode == MODE_BM:  # the barycenter needs no stiffness
        return 0.0, 0.0, 0.0, 0.0
    m = ln.shape[0]
    for i in range(m):
        kc[i] = robot[rl.stiffness + i] / (ln[i] + robot[rl.dead_lengths + i])
    return gravity_stiffness(r, robot, rl.mass_com, robot[R_GRAVITY])


@jit
def point_cycle(
    robot: Array,
    request: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    gravity: int,
    fixed: int,
    out: Array,
    fw: Array,
    iw: IntArray,
) -> int:
    """Model I cycle from the pose (request unchecked): W, polygon, BM / SO corners / IS.
    W, the lengths and w are formed in the output record; fw and iw (:func:`cycle_scratch`)
    hold every other temporary of the cycle."""
    pose = request[IN_POSE : IN_POSE + 6]
    m = int(robot[R_M])
    rl = robot_layout(m)
    lay = output_layout(m)
    nf, _ = core_scratch(m)
    W = out[lay.W : lay.W + 6 * m]  # (6, m) row-major
    ln = out[lay.lengths : lay.lengths + m]
    w = out[lay.wrench : lay.wrench + 6]
    b = fw[nf : nf + 3 * m]  # R b_i (m, 3) row-major
    kc = fw[nf + 3 * m : nf + 4 * m]
    r = _rotation9(pose[3], pose[4], pose[5])
    ok = point_columns(robot, rl.exit_points, rl.anchors, m, pose, r, W, ln, b)
    total_wrench(request, r, gravity, robot, rl.mass_com, w)
    if not ok:
        return singular(out)
    kg = cycle_stiffness(ln, robot, rl, r, mode, kc)
    return core_into(
        W, ln, b, w, kc, w, False, kg, robot, bounds, probe_d, mode, nu, fixed, out, fw[:nf], iw
    )


@jit
def cycle_point(
    robot: Array,
    request: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    gravity: int,
    fixed: int,
    out: Array,
) -> int:
    """Model I (point exit points) cycle: the kernel entry (module doc); INVALID if a request
    entry is not finite or beyond MAX_MAGNITUDE."""
    if not request_ok(request):
        out[O_CODE] = INVALID
        return INVALID
    nf, ni = cycle_scratch(int(robot[R_M]))
    return point_cycle(
        robot,
        request,
        bounds,
        probe_d,
        mode,
        nu,
        gravity,
        fixed,
        out,
        np.empty(nf),
        np.empty(ni, dtype=np.int64),
    )


# --- model II (swivel pulleys) -------------------------------------------------------------
@jit
def wrench_pulleys(
    x: float,
    y: float,
    z: float,
    R: Array,
    A: Array,
    Bp: Array,
    axis: Array,
    radius: Array,
    W: Array,
    ln: Array,
    lengths: bool = True,
) -> bool:
    """W (6, m) and lengths (m,) incl. the pulley wrap (model II, ``models.fastpath`` formulas)
    into W, ln at position (x, y, z) and rotation R; False if an anchor is on a swivel axis or
    a straight cable part is shorter than the length tolerance (``models.kinematics``).
    ``lengths`` False: W only (no wrap angle)."""
    m = A.shape[0]
    P = np.empty((m, 3))
    rotate_anchors(R, Bp, P)
    return pulley_columns(x, y, z, P, A, axis, radius, exit_extent(A), W, ln, lengths)


@jit
def exit_extent(A: Array) -> float:
    """max |coordinate| of the exit points A (m, 3) [m] (``short_cable_tolerance``)."""
    ext = 0.0
    for i in range(A.shape[0]):
        for c in range(3):
            ext = max(ext, abs(A[i, c]))
    return ext


@jit
def rotate_anchors(R: Array, Bp: Array, P: Array) -> None:
    """P = R b_i (m, 3) into P for the platform anchors Bp (m, 3)."""
    for i in range(Bp.shape[0]):
        bx, by, bz = Bp[i, 0], Bp[i, 1], Bp[i, 2]
        P[i, 0] = R[0, 0] * bx + R[0, 1] * by + R[0, 2] * bz
        P[i, 1] = R[1, 0] * bx + R[1, 1] * by + R[1, 2] * bz
        P[i, 2] = R[2, 0] * bx + R[2, 1] * by + R[2, 2] * bz


@jit
def pulley_columns(
    x: float,
    y: float,
    z: float,
    P: Array,
    A: Array,
    axis: Array,
    radius: Array,
    ext: float,
    W: Array,
    ln: Array,
    lengths: bool,
) -> bool:
    """:func:`wrench_pulleys` from the rotated anchors P = R b_i (m, 3) and the exit points'
    extent ``ext`` [m] (:func:`exit_extent`), computed once per pose."""
    m = A.shape[0]
    two_pi = 2.0 * math.pi
    tol = short_cable_tolerance(ext, max(abs(x), abs(y), abs(z)))
    for i in range(m):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        dx, dy, dz = x + px - A[i, 0], y + py - A[i, 1], z + pz - A[i, 2]  # B − A
        wx, wy, wz = axis[i, 0], axis[i, 1], axis[i, 2]
        r = radius[i]
        length = 0.0
        dw = dx * wx + dy * wy + dz * wz
        qx, qy, qz = dx - dw * wx, dy - dw * wy, dz - dw * wz
        h = math.sqrt(qx * qx + qy * qy + qz * qz)
        if r <= 0.0 or h <= 1e-12:
            if r > 0.0:
                return False
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            if not length > tol:  # a cable of ~zero length: the reference path decides
                return False
            ux, uy, uz = -dx / length, -dy / length, -dz / length
        else:
            du = h - r
            D2 = du * du + dw * dw
            free = math.sqrt(max(D2 - r * r, 0.0))
            if not free > tol:  # the anchor at the sheave: the reference path decides
                return False
            cphi = (du * r - dw * free) / D2
            sphi = (dw * r + du * free) / D2
            c1 = (r * cphi - du) / (h * free)
            c2 = (r * sphi - dw) / free - c1 * dw
            ux, uy, uz = c1 * dx + c2 * wx, c1 * dy + c2 * wy, c1 * dz + c2 * wz
            if lengths:
                length = free + r * ((math.pi - math.atan2(sphi, cphi)) % two_pi)
        W[0, i] = ux
        W[1, i] = uy
        W[2, i] = uz
        W[3, i] = py * uz - pz * uy
        W[4, i] = pz * ux - px * uz
        W[5, i] = px * uy - py * ux
        if lengths:
            ln[i] = length
    return True


@jit
def pulley_directions(
    x: float,
    y: float,
    z: float,
    P: Array,
    A: Array,
    axis: Array,
    radius: Array,
    ext: float,
    W: Array,
) -> bool:
    """W (6, m) of :func:`pulley_columns` (``lengths`` False) for many nearby poses (the
    cycle's ∂W/∂X is analytic; the tests check this form against the scalar one):
    every cable first through the swivel-pulley formulas in one loop without branches (the
    compiler vectorises it across cables: the same operations per cable, so the same bits),
    then, if a cable has no pulley, an anchor on its swivel axis or a short cable,
    :func:`pulley_columns` decides for all of them."""
    m = A.shape[0]
    tol = short_cable_tolerance(ext, max(abs(x), abs(y), abs(z)))
    nbad = 0
    for i in range(m):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        dx, dy, dz = x + px - A[i, 0], y + py - A[i, 1], z + pz - A[i, 2]  # B − A
        wx, wy, wz = axis[i, 0], axis[i, 1], axis[i, 2]
        r = radius[i]
        dw = dx * wx + dy * wy + dz * wz
        qx, qy, qz = dx - dw * wx, dy - dw * wy, dz - dw * wz
        h = math.sqrt(qx * qx + qy * qy + qz * qz)
        du = h - r
        D2 = du * du + dw * dw
        free = math.sqrt(max(D2 - r * r, 0.0))
        cphi = (du * r - dw * free) / D2
        sphi = (dw * r + du * free) / D2
        c1 = (r * cphi - du) / (h * free)
        c2 = (r * sphi - dw) / free - c1 * dw
        ux, uy, uz = c1 * dx + c2 * wx, c1 * dy + c2 * wy, c1 * dz + c2 * wz
        W[0, i] = ux
        W[1, i] = uy
        W[2, i] = uz
        W[3, i] = py * uz - pz * uy
        W[4, i] = pz * ux - px * uz
        W[5, i] = px * uy - py * ux
        nbad += (r <= 0.0) | (h <= 1e-12) | (not free > tol)
    if nbad == 0:
        return True
    return pulley_columns(x, y, z, P, A, axis, radius, ext, W, W[0], False)


@jit
def pulley_derivatives(
    x: float,
    y: float,
    z: float,
    P: Array,
    A: Array,
    axis: Array,
    radius: Array,
    D: Array,
) -> None:
    """∂W/∂X_j (model II) into D (6·6·m,), the row-major (6, 6, m) D[j, r, i] = ∂W[r, i]/∂X_j
    for the twist δX = [δp, δθ] (δθ a rotation vector in the base frame, as
    ``models.rotation.perturb_pose``), analytically at position (x, y, z) with the rotated
    anchors P = R b_i (m, 3); for a pose :func:`pulley_columns` accepted.

    Per cable, with d = B − A and u(d) the unit vector of :func:`pulley_columns`,
    J = ∂u/∂d (3, 3) by the chain rule through its formulas (h, du, dw, D², the free length,
    the tangent angle's cos / sin, c1, c2: u = c1 d + c2 w, so J = c1 I + d ∇c1ᵀ + w ∇c2ᵀ;
    without a pulley u = −d / l, J = −(I − u uᵀ) / l). A translation moves d by e_j:
    ∂W_i/∂p_j = [J e_j; P × J e_j]; a rotation moves P (and d) by δP = e_j × P:
    ∂W_i/∂θ_j = [J δP; δP × u + P × J δP]."""
    m = A.shape[0]
    for i in range(m):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        dx, dy, dz = x + px - A[i, 0], y + py - A[i, 1], z + pz - A[i, 2]  # B − A
        wx, wy, wz = axis[i, 0], axis[i, 1], axis[i, 2]
        r = radius[i]
        dw = dx * wx + dy * wy + dz * wz
        qx, qy, qz = dx - dw * wx, dy - dw * wy, dz - dw * wz
        h = math.sqrt(qx * qx + qy * qy + qz * qz)
        if r <= 0.0 or h <= 1e-12:  # no pulley (pulley_columns refused an anchor on its axis)
            ln = math.sqrt(dx * dx + dy * dy + dz * dz)
            ux, uy, uz = -dx / ln, -dy / ln, -dz / ln
            s = -1.0 / ln
            J00, J01, J02 = s * (1.0 - ux * ux), -s * ux * uy, -s * ux * uz
            J10, J11, J12 = -s * uy * ux, s * (1.0 - uy * uy), -s * uy * uz
            J20, J21, J22 = -s * uz * ux, -s * uz * uy, s * (1.0 - uz * uz)
        else:
            du = h - r
            D2 = du * du + dw * dw
            free = math.sqrt(max(D2 - r * r, 0.0))
            cphi = (du * r - dw * free) / D2
            sphi = (dw * r + du * free) / D2
            hf = h * free
            c1 = (r * cphi - du) / hf
            e2 = (r * sphi - dw) / free
            c2 = e2 - c1 * dw
            ux, uy, uz = c1 * dx + c2 * wx, c1 * dy + c2 * wy, c1 * dz + c2 * wz
            # gradients with respect to d (3,): ∇h = q / h, ∇dw = w, ∇du = ∇h
            hx, hy, hz = qx / h, qy / h, qz / h
            gDx, gDy, gDz = (
                2.0 * (du * hx + dw * wx),
                2.0 * (du * hy + dw * wy),
                2.0 * (du * hz + dw * wz),
            )  # ∇D²
            fx, fy, fz = 0.5 * gDx / free, 0.5 * gDy / free, 0.5 * gDz / free  # ∇free
            # ∇cos φ, ∇sin φ
            ccx = (r * hx - free * wx - dw * fx - cphi * gDx) / D2
            ccy = (r * hy - free * wy - dw * fy - cphi * gDy) / D2
            ccz = (r * hz - free * wz - dw * fz - cphi * gDz) / D2
            ssx = (r * wx + free * hx + du * fx - sphi * gDx) / D2
            ssy = (r * wy + free * hy + du * fy - sphi * gDy) / D2
            ssz = (r * wz + free * hz + du * fz - sphi * gDz) / D2
            # ∇c1 = (r ∇cos φ − ∇h) / (h free) − c1 (∇h / h + ∇free / free)
            a1x = (r * ccx - hx) / hf - c1 * (hx / h + fx / free)
            a1y = (r * ccy - hy) / hf - c1 * (hy / h + fy / free)
            a1z = (r * ccz - hz) / hf - c1 * (hz / h + fz / free)
            # ∇c2 = (r ∇sin φ − w) / free − e2 ∇free / free − dw ∇c1 − c1 w
            a2x = (r * ssx - wx) / free - e2 * fx / free - dw * a1x - c1 * wx
            a2y = (r * ssy - wy) / free - e2 * fy / free - dw * a1y - c1 * wy
            a2z = (r * ssz - wz) / free - e2 * fz / free - dw * a1z - c1 * wz
            J00, J01, J02 = c1 + dx * a1x + wx * a2x, dx * a1y + wx * a2y, dx * a1z + wx * a2z
            J10, J11, J12 = dy * a1x + wy * a2x, c1 + dy * a1y + wy * a2y, dy * a1z + wy * a2z
            J20, J21, J22 = dz * a1x + wz * a2x, dz * a1y + wz * a2y, c1 + dz * a1z + wz * a2z
        for j in range(6):
            if j < 3:  # δd = e_j
                vx = J00 if j == 0 else (J01 if j == 1 else J02)
                vy = J10 if j == 0 else (J11 if j == 1 else J12)
                vz = J20 if j == 0 else (J21 if j == 1 else J22)
                mx = py * vz - pz * vy
                my = pz * vx - px * vz
                mz = px * vy - py * vx
            else:  # δP = δd = e_k × P
                k = j - 3
                if k == 0:
                    ex, ey, ez = 0.0, -pz, py
                elif k == 1:
                    ex, ey, ez = pz, 0.0, -px
                else:
                    ex, ey, ez = -py, px, 0.0
                vx = J00 * ex + J01 * ey + J02 * ez
                vy = J10 * ex + J11 * ey + J12 * ez
                vz = J20 * ex + J21 * ey + J22 * ez
                mx = (ey * uz - ez * uy) + (py * vz - pz * vy)
                my = (ez * ux - ex * uz) + (pz * vx - px * vz)
                mz = (ex * uy - ey * ux) + (px * vy - py * vx)
            base = 6 * j * m + i
            D[base] = vx
            D[base + m] = vy
            D[base + 2 * m] = vz
            D[base + 3 * m] = mx
            D[base + 4 * m] = my
            D[base + 5 * m] = mz


@jit
def pulley_cycle(
    robot: Array,
    request: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    gravity: int,
    fixed: int,
    out: Array,
    fw: Array,
    iw: IntArray,
) -> int:
    """Model II cycle from the pose (request unchecked). For SO modes ∂W/∂X_j analytically
    (:func:`pulley_derivatives`); FALLBACK (the reference path decides) if an anchor is on a
    swivel axis or at its sheave."""
    rl, A, Bp = robot_arrays(robot)
    m = A.shape[0]
    axis = robot[rl.pulley_axis : rl.pulley_axis + 3 * m].reshape((m, 3))
    radius = robot[rl.pulley_radius : rl.pulley_radius + m]
    pose = request[IN_POSE : IN_POSE + 6]
    nf, _ = core_scratch(m)
    o = nf  # fw: core_into's scratch, then this cycle's (the last 3 m: unused)
    Wf = fw[o : o + 6 * m]  # W (6, m) row-major
    W = Wf.reshape((6, m))
    # fw[o + 6 m:o + 18 m]: unused
    D = fw[o + 18 * m : o + 54 * m]  # ∂W/∂X_j: (6, 6, m) row-major
    P = fw[o + 54 * m : o + 57 * m].reshape((m, 3))  # R b_i, for W and its derivatives
    ln = fw[o + 57 * m : o + 58 * m]
    # fw[o + 58 m:o + 59 m]: unused
    kc = fw[o + 59 * m : o + 60 * m]
    o += 60 * m
    R = fw[o : o + 9].reshape((3, 3))
    # fw[o + 9:o + 18]: unused
    w = fw[o + 18 : o + 24]
    # fw[o + 24:o + 60]: unused
    r = _rotation9(pose[3], pose[4], pose[5])
    R[0, 0], R[0, 1], R[0, 2] = r[0], r[1], r[2]
    R[1, 0], R[1, 1], R[1, 2] = r[3], r[4], r[5]
    R[2, 0], R[2, 1], R[2, 2] = r[6], r[7], r[8]
    total_wrench(request, r, gravity, robot, rl.mass_com, w)
    ext = exit_extent(A)
    rotate_anchors(R, Bp, P)
    x0, y0, z0 = pose[0], pose[1], pose[2]
    if not pulley_columns(x0, y0, z0, P, A, axis, radius, ext, W, ln, True):
        out[O_CODE] = FALLBACK
        return FALLBACK
    if mode != MODE_BM:
        pulley_derivatives(x0, y0, z0, P, A, axis, radius, D)
    kg = cycle_stiffness(ln, robot, rl, r, mode, kc)
    write_geometry(Wf, ln, w, out)
    Pf = fw[nf + 54 * m : nf + 57 * m]  # b = R b_i: read by model I's K(λ) only (here D)
    return core_into(
        Wf, ln, Pf, w, kc, D, True, kg, robot, bounds, probe_d, mode, nu, fixed, out, fw[:nf], iw
    )


@jit
def cycle_pulleys(
    robot: Array,
    request: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    gravity: int,
    fixed: int,
    out: Array,
) -> int:
    """Model II (swivel pulleys) cycle: the kernel entry (module doc); INVALID as
    :func:`cycle_point`."""
    if not request_ok(request):
        out[O_CODE] = INVALID
        return INVALID
    nf, ni = cycle_scratch(int(robot[R_M]))
    return pulley_cycle(
        robot,
        request,
        bounds,
        probe_d,
        mode,
        nu,
        gravity,
        fixed,
        out,
        np.empty(nf),
        np.empty(ni, dtype=np.int64),
    )


# --- batch ----------------------------------------------------------------------------------
@jit
def batch_one(
    p: int,
    poses: Array,
    ws: Array,
    robot: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    fixed: int,
    pulleys: int,
    T: Array,
    headers: Array,
    out: Array,
    fw: Array,
    iw: IntArray,
) -> None:
    """Pose p (6,) of a batch balancing ws[p] (6,) (model I, or model II if pulleys):
    tensions T[p] (m,) and the output record's header headers[p] (N_HEADER,); for FALLBACK /
    SINGULAR T[p] is NaN / t_min and the residual and margins are NaN. out (output record
    size + 12: the record, then the request), fw and iw (:func:`cycle_scratch`) are scratch,
    reused from pose to pose."""
    m = int(robot[R_M])
    lay = output_layout(m)
    out[:N_HEADER] = 0.0
    request = out[lay.size :]
    for r in range(6):
        request[IN_POSE + r] = poses[p, r]
        request[IN_WRENCH + r] = ws[p, r]
    if pulleys != 0:
        code = pulley_cycle(robot, request, bounds, probe_d, mode, nu, 0, fixed, out, fw, iw)
    else:
        code = point_cycle(robot, request, bounds, probe_d, mode, nu, 0, fixed, out, fw, iw)
    failed = code in (FALLBACK, SINGULAR)
    for i in range(m):
        T[p, i] = (
            (bounds[0, i] if code == SINGULAR else math.nan) if failed else out[lay.tensions + i]
        )
    if failed:
        out[O_RESIDUAL] = math.nan
        out[O_MARGIN_MIN] = math.nan
        out[O_MARGIN_MAX] = math.nan
    for k in range(N_HEADER):
        headers[p, k] = out[k]


@jit
def batch_serial(
    poses: Array,
    ws: Array,
    robot: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    fixed: int,
    pulleys: int,
    T: Array,
    headers: Array,
) -> None:
    """All poses in order (deterministic); arguments as :func:`batch_one`, its scratch
    allocated once."""
    m = int(robot[R_M])
    nf, ni = cycle_scratch(m)
    out = np.empty(output_layout(m).size + 12)
    fw = np.empty(nf)
    iw = np.empty(ni, dtype=np.int64)
    for p in range(poses.shape[0]):
        batch_one(
            p, poses, ws, robot, bounds, probe_d, mode, nu, fixed, pulleys, T, headers, out, fw, iw
        )


def _batch_parallel(
    poses: Array,
    ws: Array,
    robot: Array,
    bounds: Array,
    probe_d: Array,
    mode: int,
    nu: float,
    fixed: int,
    pulleys: int,
    T: Array,
    headers: Array,
) -> None:
    m = int(robot[R_M])
    nf, ni = cycle_scratch(m)
    size = output_layout(m).size + 12
    for p in numba.prange(poses.shape[0]):  # each pose its own scratch
        batch_one(
            p,
            poses,
            ws,
            robot,
            bounds,
            probe_d,
            mode,
            nu,
            fixed,
            pulleys,
            T,
            headers,
            np.empty(size),
            np.empty(nf),
            np.empty(ni, dtype=np.int64),
        )


#: prange over poses (each pose independent, so results equal batch_serial's)
batch_parallel = numba.njit(
    cache=True, fastmath=False, nogil=True, parallel=True, error_model="numpy"
)(_batch_parallel)

__all__ = [
    "EMPTY",
    "FALLBACK",
    "INVALID",
    "KINDS",
    "MODE_BM",
    "MODE_IS",
    "MODE_SO",
    "OK",
    "SINGULAR",
    "UNSTABLE",
    "batch_one",
    "batch_parallel",
    "batch_serial",
    "centroid",
    "core",
    "cycle_point",
    "cycle_pulleys",
    "is_stable",
    "length_tolerance",
    "output_layout",
    "robot_layout",
    "rotation",
    "short_cable_tolerance",
    "finish_fields",
    "verdict_code",
    "wrench_point",
    "wrench_pulleys",
]
