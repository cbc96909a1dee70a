"""Compiled hot path for the redundancy-2 polygon methods (barycenter, sotda_corners,
intermediate with the corner form), wrapping :mod:`solvers.tension._kernel`.

:func:`polygon_fast` returns the same :class:`Distribution` as the reference path in
``api._polygon_method`` (same parametrisation, clipping order, tolerances and details keys;
tests check agreement to rounding), or None when the reference path must decide (the 6×6
partition W_B is ill-conditioned at this pose: the reference then uses the SVD).

Model I (or robots without pulleys): W, lengths, K_p, K_a and K_g are all computed in the
kernel from the pose. Model II: W and lengths by the ``models.fastpath`` model II formulas,
compiled (:func:`_kernel.wrench_pulleys`), and for SOTDA K_a(c) = −Σ_j (∂W/∂X_j) c with
∂W/∂X_j by central differences of the same compiled W (12 evaluations, h = 1e-6 as
``models.stiffness``; the rotation step is exp(±h [e_j]x) R, as ``models.rotation.perturb_pose``).
Poses with an anchor on a swivel axis go to the reference path.

The kernel checks every cable length it computes against the length tolerance of
``models.kinematics`` (SINGULAR: an anchor on its exit point, answered with t_min and
``emergency_stop``, no linear algebra on an undefined W), picks the SOTDA corner among the
elastically stable ones (Cholesky of sym K) and reports the smallest eigenvalue of sym K at
the result (UNSTABLE when no stable choice exists); statuses come from
``solvers.tension.verdict``, the same rule as the reference path.

:func:`warmup` compiles (or loads from the ``__pycache__`` cache) every kernel signature.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import numpy.typing as npt

from models.robot import GRAVITY, Robot
from models.rotation import rotation_vector_to_matrix
from solvers.tension import _kernel as K
from solvers.tension.continuity import DistributionContext, apply_continuity
from solvers.tension.finish import bounds_summary, finish
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION, AffineStiffness, unit_direction
from solvers.tension.verdict import action_for, has_fixed_cable, verdict

Array = npt.NDArray[np.float64]

FD_STEP = 1e-6  # [m, rad], as models.stiffness._geometric_stiffness_fd

#: kernel selection mode of each kernel method (the one table; stream_solver imports it)
MODES = {Method.BARYCENTER: K.MODE_BM, Method.SOTDA_CORNERS: K.MODE_SO,
         Method.INTERMEDIATE: K.MODE_IS}
_UNSTABLE_MESSAGE = ("no elastically stable choice: the symmetric part of K is not positive "
                     "definite at any polygon corner or at the selected tensions")
_SINGULAR_MESSAGE = ("singular pose: a cable is shorter than the length tolerance (an anchor "
                     "on its exit point): its direction is undefined")


def kernel_array(a: Any) -> Array:
    """a as a writable, C-contiguous float64 array (a itself when it already is one).

    numba compiles one specialisation per argument type, and a read-only array (every array
    of a frozen Robot, e.g. ``robot.home_pose``) is another type than a writable one: passing
    one would compile the kernel again (tens of seconds) in the middle of a control loop."""
    if (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous
            and a.flags.writeable):
        return a
    return np.array(a, dtype=np.float64)


class KernelData:
    """Per-robot constant arrays for the kernel (kept on the DistributionContext)."""

    def __init__(self, robot: Robot, free: tuple[tuple[int, int], npt.NDArray[np.int64]]):
        m = robot.m
        self.m = m
        self.A = np.array(robot.exit_points, dtype=float)
        self.Bp = np.array(robot.anchor_points, dtype=float)
        self.ES = np.array(robot.stiffness_coefficients, dtype=float)
        self.dead = np.array(robot.dead_lengths, dtype=float)
        self.torque = np.array(robot.winch_radius / robot.gear_ratio, dtype=float)
        self.mcom = np.array(robot.platform.mass * np.asarray(robot.platform.com,
                                                                          dtype=float))
        self.mg = float(robot.platform.mass * GRAVITY)
        self.j1, self.j2 = int(free[0][0]), int(free[0][1])
        self.basic = np.array(free[1], dtype=np.int64)
        lay = K.layout(m)
        (self.oW, self.ol, self.otp, self.oN, self.oV, self.oVT, self.obc, self.obt,
         self.oso, self.olam, self.ot, self.otq, self.oK, self.ocv, self.size) = lay
        self.isize = K.N_ISCALARS + 2 * (2 * m + 4)
        self.point = not robot.has_pulleys
        self._dirs: dict[tuple[float, ...], tuple[Array, Array]] = {}
        self.axis = np.array(robot.pulley_axis, dtype=float)
        self.radius = np.array(robot.pulley_radius, dtype=float)
        # rotations exp([±h e_j]x) for the model II finite differences (F_b, left product)
        self.Rh = np.ascontiguousarray([rotation_vector_to_matrix(s * FD_STEP * np.eye(3)[j])
                                        for s in (1.0, -1.0) for j in range(3)])

    def direction(self, direction: Any) -> tuple[Array, Array]:
        key = tuple(direction) if isinstance(direction, tuple | list) else None
        if key is not None:
            hit = self._dirs.get(key)  # type: ignore[arg-type]
            if hit is not None:
                return hit
        probe, d = unit_direction(direction)
        pd = (kernel_array(probe), kernel_array(d))
        if key is not None and len(self._dirs) < 64:
            self._dirs[key] = pd  # type: ignore[index]
        return pd


def kernel_data(ctx: DistributionContext) -> KernelData | None:
    kd = getattr(ctx, "_kernel_data", None)
    if kd is None:
        fp = ctx.free_pair()
        if fp is None:
            return None
        kd = KernelData(ctx.robot, fp)
        ctx._kernel_data = kd  # type: ignore[attr-defined]
    assert isinstance(kd, KernelData)
    return kd


def polygon_fast(
    robot: Robot, X: Array, ctx: DistributionContext, meth: Method, w: Array, lo: Array,
    hi: Array, nu: float, direction: Any, point_model: bool, gravity: bool = False,
) -> Distribution | None:
    """Kernel version of ``api._polygon_method`` (None: use the reference path).

    w: the wrench to balance (6,), plus the gravity wrench (computed in the kernel, same
    expression as ``DistributionContext.gravity``) if ``gravity``."""
    mode = MODES.get(meth)
    if mode is None or (meth is Method.INTERMEDIATE and ctx.so_form != "corners"):
        return None
    kd = kernel_data(ctx)
    if kd is None:
        return None
    probe, d = kd.direction(DEFAULT_DIRECTION if mode == K.MODE_BM else direction)
    out = np.empty(kd.size)
    iout = np.empty(kd.isize, dtype=np.int64)
    # exact dtypes / C layout: any other argument type would trigger a new compilation
    X, w, lo, hi = kernel_array(X), kernel_array(w), kernel_array(lo), kernel_array(hi)
    nu = float(nu)
    if point_model:
        code = K.cycle_point(X, w, gravity, kd.mg, kd.A, kd.Bp, kd.ES, kd.dead, lo, hi, kd.j1,
                             kd.j2, kd.basic, mode, nu, probe, d, kd.mcom, GRAVITY, kd.torque,
                             out, iout)
    else:
        code = K.cycle_pulleys(X, w, gravity, kd.mg, kd.A, kd.Bp, kd.axis, kd.radius, kd.Rh,
                               FD_STEP, kd.ES, kd.dead, lo, hi, kd.j1, kd.j2, kd.basic, mode,
                               nu, probe, d, kd.mcom, GRAVITY, kd.torque, out, iout)
    if code == K.FALLBACK:
        return None
    m = kd.m
    w = out[K.OW:K.OW + 6]
    if code == K.SINGULAR:
        W = out[kd.oW:kd.oW + 6 * m].reshape(6, m)
        return finish(robot, ctx, meth, W, w, lo.copy(), lo, hi, status=Status.SINGULAR,
                      details={"rank": None}, message=_SINGULAR_MESSAGE)
    tp = out[kd.otp:kd.otp + m]
    N = out[kd.oN:kd.oN + 2 * m].reshape(m, 2)
    nv = int(iout[K.I_NV])
    if code == K.EMPTY:
        poly = Polygon(np.zeros((0, 2)), np.zeros((0, m)), np.zeros((0, 2), dtype=np.int64), 0.0,
                       np.full(2, np.nan), np.full(m, np.nan), tp, N, "empty")
        return _finish(robot, ctx, kd, meth, out, w, tp, lo, hi, Status.INFEASIBLE,
                       {"polygon": poly}, "feasible polygon is empty: no tensions balance "
                       "this wrench", False)
    kind = K.KINDS[int(iout[K.I_KIND])]
    bc = out[kd.obc:kd.obc + 2]
    poly = Polygon(out[kd.oV:kd.oV + 2 * nv].reshape(nv, 2),
                   out[kd.oVT:kd.oVT + nv * m].reshape(nv, m),
                   iout[K.N_ISCALARS:K.N_ISCALARS + 2 * nv].reshape(nv, 2),
                   float(out[K.O_AREA]), bc,
                   out[kd.obt:kd.obt + m], tp, N, kind)  # type: ignore[arg-type]
    details: dict[str, Any] = {"polygon": poly, "bm_lambda": bc}
    lam = out[kd.olam:kd.olam + 2]
    status: Status | None = None
    message = ""
    if mode != K.MODE_BM:
        so = out[kd.oso:kd.oso + 2]
        so_stable = bool(iout[K.I_STABLE])
        details.update(so_lambda=so, so_displacement=float(out[K.O_SO_VALUE]), so_evaluations=nv,
                       so_form="corners", so_stable=so_stable)
        details["nu"] = nu if mode == K.MODE_IS else 1.0
        if mode == K.MODE_SO:
            lam = so
        eig = float(out[K.O_STABILITY])
        details["stable"] = so_stable and eig > 0.0
        details["stability_eigenvalue"] = eig
        if code == K.UNSTABLE:
            status, message = Status.UNSTABLE, _UNSTABLE_MESSAGE
    t = out[kd.ot:kd.ot + m]
    degenerate = kind != "polygon"
    if ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None):
        lam, limited = apply_continuity(poly, lam, ctx, details)
        if limited:
            t = poly.tensions_at(lam)
            if mode != K.MODE_BM:
                Ks = out[kd.oK:kd.oK + 108].reshape(3, 6, 6)
                stiff = AffineStiffness(Ks[0], Ks[1], Ks[2], probe, d)
                out[K.O_DISPLACEMENT] = stiff.displacement_one(lam)
                details["bm_displacement"] = float(out[K.O_BM_VALUE])
                details["displacement"] = float(out[K.O_DISPLACEMENT])
                eig = float(stiff.stability(lam))
                details["stable"] = bool(details["so_stable"]) and eig > 0.0
                details["stability_eigenvalue"] = eig
                if not details["stable"]:
                    status, message = Status.UNSTABLE, _UNSTABLE_MESSAGE
            details["lambda"] = lam
            W = out[kd.oW:kd.oW + 6 * m].reshape(6, m)
            return finish(robot, ctx, meth, W, w, t, lo, hi, status=status, details=details,
                          message=message, degenerate=degenerate)
    if mode != K.MODE_BM:
        details["bm_displacement"] = float(out[K.O_BM_VALUE])
        details["displacement"] = float(out[K.O_DISPLACEMENT])
    details["lambda"] = lam
    return _finish(robot, ctx, kd, meth, out, w, t, lo, hi, status, details, message,
                   degenerate)


def _finish(
    robot: Robot, ctx: DistributionContext, kd: KernelData, meth: Method, out: Array, w: Array,
    t: Array, lo: Array, hi: Array, status: Status | None, details: dict[str, Any],
    message: str, degenerate: bool,
) -> Distribution:
    """``finish.finish`` from the kernel's residual / margins (t is the kernel's t unless
    empty): the same verdict rule on the same numbers."""
    residual, scale = float(out[K.O_RESIDUAL]), float(out[K.O_SCALE])
    mmin, mmax = float(out[K.O_MARGIN_MIN]), float(out[K.O_MARGIN_MAX])
    if status is None:
        hi_max, fixed = bounds_summary(ctx, lo, hi)
        status = verdict(residual, scale, mmin, mmax, hi_max, degenerate=degenerate or fixed)
    action = action_for(status)
    if action == "none":
        ctx.previous = t
    tq = out[kd.otq:kd.otq + kd.m]  # the kernel's torques of its t (= t here)
    return Distribution(t, tq, status, action, residual, residual / scale, mmin, mmax, w, meth,
                        details, message)


def batch(
    robot: Robot, poses: Array, ws: Array, meth: Method, lo: Array, hi: Array, nu: float,
    direction: Any, parallel: bool = False,
) -> tuple[Array, npt.NDArray[np.int64], npt.NDArray[np.int64], Array, Array,
           npt.NDArray[np.int64]] | None:
    """Model I batch: (T (N, m), kernel codes, kinds, residual, margin, verdict codes (-1
    unless the kernel code is OK)), or None (not applicable)."""
    mode = MODES.get(meth)
    if mode is None:
        return None
    ctx = DistributionContext(robot)
    kd = kernel_data(ctx)
    if kd is None:
        return None
    probe, d = kd.direction(direction)
    n, m = poses.shape[0], robot.m
    T = np.empty((n, m))
    codes = np.empty(n, dtype=np.int64)
    kinds = np.empty(n, dtype=np.int64)
    res = np.empty(n)
    mar = np.empty(n)
    verdicts = np.empty(n, dtype=np.int64)
    lo, hi = kernel_array(lo), kernel_array(hi)
    fn = K.batch_parallel if parallel else K.batch_serial
    fn(kernel_array(poses), kernel_array(ws), kd.A,
       kd.Bp, kd.ES, kd.dead, lo, hi, has_fixed_cable(lo, hi), kd.j1, kd.j2, kd.basic, mode,
       float(nu), probe, d, kd.mcom, GRAVITY, kd.torque, T, codes, kinds, res, mar, verdicts)
    return T, codes, kinds, res, mar, verdicts


_WARM: dict[str, float] = {}


def warmup(parallel: bool = False) -> dict[str, float]:
    """Compile (or load from the on-disk cache) the kernels; returns seconds per step.

    Idempotent and cheap after the first call; the service calls it at start-up so the first
    control cycle does not pay the compile time (≈ 10–40 s uncached by machine, < 1 s cached)."""
    if _WARM and (not parallel or "batch_parallel" in _WARM):
        return dict(_WARM)
    from models.presets import preset  # start-up: preset files only when warming up

    robot = preset("rowc")
    ctx = DistributionContext(robot)
    X = robot.home_pose.astype(float)
    w = ctx.gravity(X)
    t0 = time.perf_counter()
    for meth in (Method.BARYCENTER, Method.INTERMEDIATE):
        polygon_fast(robot, X, ctx, meth, w, ctx.t_min, ctx.t_max, 0.5, DEFAULT_DIRECTION,
                     True, True)
    _WARM["cycle_point"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    romp = preset("romp")
    rctx = DistributionContext(romp)
    Xr = romp.home_pose.astype(float)
    for meth in (Method.BARYCENTER, Method.INTERMEDIATE):
        polygon_fast(romp, Xr, rctx, meth, np.zeros(6), rctx.t_min, rctx.t_max, 0.5,
                     DEFAULT_DIRECTION, False, True)
    _WARM["cycle_pulleys"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    P = np.tile(X, (2, 1))
    batch(robot, P, np.tile(w, (2, 1)), Method.INTERMEDIATE, ctx.t_min, ctx.t_max, 0.5,
          DEFAULT_DIRECTION)
    _WARM["batch_serial"] = time.perf_counter() - t0
    if parallel:
        t0 = time.perf_counter()
        batch(robot, P, np.tile(w, (2, 1)), Method.INTERMEDIATE, ctx.t_min, ctx.t_max, 0.5,
              DEFAULT_DIRECTION, parallel=True)
        _WARM["batch_parallel"] = time.perf_counter() - t0
    return dict(_WARM)


__all__ = ["MODES", "KernelData", "batch", "kernel_array", "kernel_data", "polygon_fast",
           "warmup"]
