"""Compiled hot path for the redundancy-2 polygon methods (barycenter, sotda_corners,
intermediate with the corner form), wrapping :mod:`solvers.tension._kernel`.

:func:`polygon_fast` returns the same :class:`Distribution` as the reference path in
``api._polygon_method`` (same parametrisation, clipping order, tolerances and details keys;
tests check agreement to rounding), or None when the reference path must decide (the 6×6
partition W_B is ill-conditioned at this pose: the reference then uses the SVD; or a wrench
beyond ±MAX_MAGNITUDE, only possible for a dynamic or combined wrench).

Model I (or robots without pulleys): W, lengths, K_p, K_a and K_g are all computed in the
kernel from the pose. Model II: W and lengths by the ``models.fastpath`` model II formulas,
compiled (:func:`_kernel.wrench_pulleys`), and for SOTDA K_a(c) = −Σ_j (∂W/∂X_j) c with
∂W/∂X_j by central differences of the same compiled W (12 evaluations, h = 1e-6 as
``models.stiffness``; the rotation step is exp(±h [e_j]x) R, as ``models.rotation.perturb_pose``).
Poses with an anchor on a swivel axis go to the reference path.

The kernel checks every cable length it computes against the length tolerance of
``models.kinematics`` (SINGULAR: an anchor on its exit point, answered with t_min and
``emergency_stop``, no linear algebra on an undefined W), picks the SOTDA corner among the
elastically stable ones (Cholesky of sym K) and tests the result the same way (UNSTABLE
when no stable choice exists; the smallest eigenvalue of sym K at the result, a diagnostic in
``details``, is computed from the record's K when the details are read,
:func:`record_stability`); statuses come from
``solvers.tension.verdict``, the same rule as the reference path (compiled in the kernel).

The kernel's inputs and outputs are the records of :mod:`solvers.tension.kernel_records`:
:class:`KernelData` holds the robot record (built once per context) and the bounds / probe
arrays; :func:`kernel_polygon` and :func:`kernel_details` read the output record.

:func:`warmup` compiles (or loads from the ``__pycache__`` cache) every kernel signature.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, cast

import numba
import numpy as np
import numpy.typing as npt

from models.robot import GRAVITY, Robot
from models.rotation import rotation_vector_to_matrix
from solvers.tension import _kernel as K
from solvers.tension import kernel_records as R
from solvers.tension.continuity import DistributionContext, apply_continuity
from solvers.tension.finish import finish
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION, AffineStiffness, unit_direction
from solvers.tension.verdict import VERDICT_ACTIONS, VERDICTS, has_fixed_cable

Array = npt.NDArray[np.float64]

FD_STEP = 1e-6  # [m, rad], as models.stiffness._geometric_stiffness_fd

#: kernel selection mode of each kernel method (the one table; stream_solver imports it)
MODES = {Method.BARYCENTER: K.MODE_BM, Method.SOTDA_CORNERS: K.MODE_SO,
         Method.INTERMEDIATE: K.MODE_IS}
UNSTABLE_MESSAGE = ("no elastically stable choice: the symmetric part of K is not positive "
                    "definite at any polygon corner or at the selected tensions")
_EMPTY_MESSAGE = "feasible polygon is empty: no tensions balance this wrench"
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


_NO_DIRECTION = object()  # KernelData._last_dir before any tuple direction


class KernelData:
    """Per-robot kernel inputs kept on the DistributionContext: the robot record
    (``kernel_records.pack_robot``), the output layout, and cached bounds / probe arrays."""

    def __init__(self, robot: Robot, free: tuple[tuple[int, int], npt.NDArray[np.int64]]):
        m = robot.m
        self.m = m
        self.torque = np.array(robot.winch_radius / robot.gear_ratio, dtype=float)
        # rotations exp([±h e_j]x) for the model II finite differences (F_b, left product)
        fd_rotations = np.array([rotation_vector_to_matrix(s * FD_STEP * np.eye(3)[j])
                                 for s in (1.0, -1.0) for j in range(3)])
        self.robot = R.pack_robot(
            robot.exit_points, robot.anchor_points, robot.stiffness_coefficients,
            robot.dead_lengths, self.torque,
            robot.platform.mass * np.asarray(robot.platform.com, dtype=float),
            robot.pulley_axis, robot.pulley_radius, fd_rotations,
            float(robot.platform.mass * GRAVITY), GRAVITY, FD_STEP,
            (int(free[0][0]), int(free[0][1])), free[1])
        self.layout = R.output_layout(m)
        self.point = not robot.has_pulleys
        self._dirs: dict[tuple[float, ...], Array] = {}
        self._last_dir: object = _NO_DIRECTION  # the last tuple direction and its probe
        self._last_probe: Array | None = None
        self._bounds: tuple[Array, Array, Array, int] | None = None
        self.default_probe = self.probe(DEFAULT_DIRECTION)
        self._entries = (K.cycle_pulleys, K.cycle_point)  # by point model
        self._request = np.zeros(R.REQUEST_SIZE)  # reused by every call (one control loop)
        self._request6, self.request12 = self._request[:6], self._request[:12]
        # the request's parts as views (``view[...] = x`` is the cheapest copy numpy has)
        self.parts = (self._request[0:6], self._request[6:12], self._request[12:18])
        lay = self.layout
        self.size = lay.size
        #: the result's arrays in the output record: tensions, motor torques, wrench
        self.fields = (slice(lay.tensions, lay.tensions + m),
                       slice(lay.torques, lay.torques + m), slice(lay.wrench, lay.wrench + 6))
        #: the compiled entry points call_own takes, by point model (None until its first call)
        self.direct: list[Any] = [None, None]
        #: (method, model) -> (Method, kernel mode, kernel point model) or None
        #: (``hot_path.lean_plan``)
        self.plans: dict[tuple[Any, Any], tuple[Method, int, bool] | None] = {}

    def fill_request(self, pose: Any, wrench: Any, controller_force: Any) -> Array | None:
        """The request record pose | wrench | controller force (``kernel_records``; absent
        trailing parts left off) in this context's buffer, reused by the next call; None when
        a part is not 6 numbers (the caller's full validation decides)."""
        pose_part, wrench_part, force_part = self.parts
        try:
            if len(pose) != 6:
                return None
            pose_part[...] = pose
            if controller_force is None:
                if wrench is None:
                    return self._request6
                if len(wrench) != 6:
                    return None
                wrench_part[...] = wrench
                return self.request12
            if wrench is None:
                wrench_part[...] = 0.0
            elif len(wrench) == 6:
                wrench_part[...] = wrench
            else:
                return None
            if len(controller_force) != 6:
                return None
            force_part[...] = controller_force
        except (TypeError, ValueError):
            return None
        return self._request

    def probe(self, direction: Any) -> Array:
        """probe_d (2, 6): the probe wrench δw and its unit vector d (``unit_direction``),
        cached for tuple / list directions (raises InvalidInputError for a bad direction)."""
        if direction is self._last_dir:  # a tuple cannot change: its identity is its value
            return self._last_probe  # type: ignore[return-value]
        key = tuple(direction) if isinstance(direction, tuple | list) else None
        if key is not None:
            try:
                hit = self._dirs.get(key)  # type: ignore[arg-type]
            except TypeError:  # an unhashable entry: unit_direction names it
                return np.array(unit_direction(direction), dtype=np.float64)
            if hit is None:
                hit = np.array(unit_direction(direction), dtype=np.float64)
                if len(self._dirs) < 64:
                    self._dirs[key] = hit  # type: ignore[index]
            if type(direction) is tuple:
                self._last_dir, self._last_probe = direction, hit
            return hit
        return np.array(unit_direction(direction), dtype=np.float64)

    def bounds(self, lo: Array, hi: Array) -> tuple[Array, int]:
        """(bounds (2, m) = [t_min, t_max], fixed: 1 if a cable has t_min = t_max within the
        verdict band), kept for the last (lo, hi) pair of arrays (the context's own)."""
        cached = self._bounds
        if cached is None or cached[0] is not lo or cached[1] is not hi:
            cached = (lo, hi, np.array([lo, hi], dtype=np.float64), int(has_fixed_cable(lo, hi)))
            self._bounds = cached
        return cached[2], cached[3]

    def call(self, point_model: bool, request: Array, bounds: Array, probe_d: Array,
             mode: int, nu: float, gravity: int, fixed: int) -> tuple[Array, int]:
        """One kernel cycle into a fresh output record: (out, code)."""
        out = np.empty(self.size)
        entry = self._entries[point_model or self.point]
        return out, entry(self.robot, request, bounds, probe_d, mode, nu, gravity, fixed, out)

    def call_own(self, point_model: bool, request: Array, bounds: Array, probe_d: Array,
                 mode: int, nu: float, gravity: int, fixed: int) -> tuple[Array, int]:
        """:meth:`call` for arguments of fixed types only: request this context's buffer
        (``fill_request``), bounds and probe_d from :meth:`bounds` / :meth:`probe`, mode,
        gravity and fixed ints, nu a float. The compiled entry point of that signature is
        called directly (numba's dispatcher would find the same one from the argument types
        on every call); the dispatcher makes the first call (compiling or loading it)."""
        out = np.empty(self.size)
        point = point_model or self.point
        direct = self.direct[point]
        if direct is not None:
            return out, direct(self.robot, request, bounds, probe_d, mode, nu, gravity, fixed,
                               out)
        entry = self._entries[point]
        args = (self.robot, request, bounds, probe_d, mode, nu, gravity, fixed, out)
        code = entry(*args)
        compiled = cast(Any, entry).overloads.get(tuple(numba.typeof(a) for a in args))
        if compiled is not None:
            self.direct[point] = compiled.entry_point
        return out, code


def kernel_data(ctx: DistributionContext) -> KernelData | None:
    """The context's KernelData (built on first use), None unless dof 6 and redundancy 2."""
    kd = ctx._kernel_data
    if kd is None:
        fp = ctx.free_pair() if ctx.robot.dof == 6 else None
        if fp is None:
            return None
        kd = KernelData(ctx.robot, fp)
        ctx._kernel_data = kd
    assert isinstance(kd, KernelData)
    return kd


def kernel_polygon(out: Array, lay: R.OutputLayout, m: int) -> Polygon:
    """The feasible polygon from a kernel output record with code OK or UNSTABLE."""
    nv = int(out[R.O_NV])
    return Polygon(out[lay.vertices:lay.vertices + 2 * nv].reshape(nv, 2),
                   out[lay.vertex_tensions:lay.vertex_tensions + nv * m].reshape(nv, m),
                   out[lay.active:lay.active + 2 * nv].reshape(nv, 2).astype(np.int64),
                   float(out[R.O_AREA]), out[lay.barycenter:lay.barycenter + 2],
                   out[lay.barycenter_tensions:lay.barycenter_tensions + m],
                   out[lay.particular:lay.particular + m],
                   out[lay.null_basis:lay.null_basis + 2 * m].reshape(m, 2),
                   K.KINDS[int(out[R.O_KIND])])  # type: ignore[arg-type]


def record_stability(out: Array, lay: R.OutputLayout, l1: float, l2: float) -> float:
    """Smallest eigenvalue of sym K(λ) [N/m, N·m/rad] from the record's K(λ) = K[0] + λ1 K[1]
    + λ2 K[2] (summed in the order of the kernel's ``is_stable``; NaN if not finite). The kernel
    decides stability by Cholesky (``O_STABLE_AT``); this value is the diagnostic."""
    Ks = out[lay.stiffness:lay.corner_values].reshape(3, 6, 6)
    K0, K1, K2 = Ks[0], Ks[1], Ks[2]
    S = 0.5 * (K0 + l1 * K1 + l2 * K2 + K0.T + l1 * K1.T + l2 * K2.T)
    if not np.all(np.isfinite(S)):
        return float("nan")
    return float(np.linalg.eigvalsh(S)[0])


def kernel_details(out: Array, lay: R.OutputLayout, m: int, mode: int,
                   nu: float) -> dict[str, Any]:
    """``Distribution.details`` of a kernel result with code OK or UNSTABLE, without rate
    limiting (keys and order as ``api._polygon_method``; "lambda" last)."""
    poly = kernel_polygon(out, lay, m)
    details: dict[str, Any] = {"polygon": poly, "bm_lambda": poly.barycenter}
    lam = out[lay.lam:lay.lam + 2]
    if mode != K.MODE_BM:
        so = out[lay.so_lambda:lay.so_lambda + 2]
        so_stable = bool(out[R.O_STABLE] != 0.0)
        details.update(so_lambda=so, so_displacement=float(out[R.O_SO_VALUE]),
                       so_evaluations=int(out[R.O_NV]), so_form="corners", so_stable=so_stable,
                       nu=nu if mode == K.MODE_IS else 1.0,
                       stable=so_stable and bool(out[R.O_STABLE_AT] != 0.0),
                       stability_eigenvalue=record_stability(out, lay, float(lam[0]),
                                                             float(lam[1])),
                       bm_displacement=float(out[R.O_BM_VALUE]),
                       displacement=float(out[R.O_DISPLACEMENT]))
        if mode == K.MODE_SO:
            lam = so
    details["lambda"] = lam
    return details


class KernelDistribution(Distribution):
    """A :class:`Distribution` over the kernel's output record: a control loop reads the
    tensions, status and action, set when the call returns; the other fields (motor torques,
    residuals, margins, wrench) are read from the record on first access of any of them, and
    ``details`` (the polygon, λ, the SOTDA values) on its first access. Same fields and
    values as any Distribution (made by :func:`kernel_distribution`; the golden tests compare
    them bit for bit). Copy it with ``dataclasses.replace``, which reads every field: its
    ``__dict__`` holds only the fields read so far (the record is kept in a slot)."""

    __slots__ = ("_record",)  # (output record, KernelData, mode, ν)

    def __getattr__(self, name: str) -> Any:  # only called for a field not read yet
        if name != "details" and name not in _RECORD_FIELDS:
            raise AttributeError(name)
        out, kd, mode, nu = self._record
        fields = self.__dict__
        if name == "details":
            fields["details"] = kernel_details(out, kd.layout, kd.m, mode, nu)
        else:
            _, torques, wrench = kd.fields
            head = out[:_N_HEADER].tolist()
            residual = head[_O_RESIDUAL]
            fields["motor_torques"] = out[torques]
            fields["residual"] = residual
            fields["scaled_residual"] = residual / head[_O_SCALE]
            fields["margin_min"] = head[_O_MARGIN_MIN]
            fields["margin_max"] = head[_O_MARGIN_MAX]
            fields["wrench"] = out[wrench]
        return fields[name]

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickled and copied as the plain Distribution of its field values (the record's
        KernelData holds compiled entry points)."""
        return Distribution, tuple(getattr(self, name) for name in _FIELD_NAMES)


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Distribution))
#: the fields KernelDistribution reads from its record on first access
_RECORD_FIELDS = frozenset(("motor_torques", "residual", "scaled_residual", "margin_min",
                            "margin_max", "wrench"))


def kernel_distribution(ctx: DistributionContext, kd: KernelData, meth: Method, out: Array,
                        code: int, details: dict[str, Any] | None, mode: int,
                        nu: float) -> KernelDistribution:
    """``finish.finish`` from a kernel output record with code OK, UNSTABLE or EMPTY (its t,
    residual, margins, torques and verdict: the same rule on the same numbers); ``details``
    None: built on first access."""
    if code == _OK:
        status, action = _BY_VERDICT[int(out.item(_O_VERDICT))]
        message = ""
    elif code == _UNSTABLE:
        status, action, message = Status.UNSTABLE, "emergency_stop", UNSTABLE_MESSAGE
    else:
        status, action, message = Status.INFEASIBLE, "emergency_stop", _EMPTY_MESSAGE
    t = out[kd.fields[0]]
    if action == "none":
        ctx.previous = t
    d = _new(KernelDistribution)  # the fields, without the frozen __init__'s cost
    fields = d.__dict__
    fields["tensions"] = t
    fields["status"] = status
    fields["action"] = action
    fields["method"] = meth
    if message:  # else the class default ""
        fields["message"] = message
    if details is not None:
        fields["details"] = details
    _set_record(d, (out, kd, mode, nu))
    return d


_new = object.__new__
_N_HEADER, _O_VERDICT, _O_RESIDUAL, _O_SCALE = R.N_HEADER, R.O_VERDICT, R.O_RESIDUAL, R.O_SCALE
_O_MARGIN_MIN, _O_MARGIN_MAX, _OK, _UNSTABLE = R.O_MARGIN_MIN, R.O_MARGIN_MAX, K.OK, K.UNSTABLE
_BY_VERDICT = tuple(zip(VERDICTS, VERDICT_ACTIONS, strict=True))  # verdict code -> both
_RECORD_SLOT = KernelDistribution._record  # type: ignore[attr-defined]  # the slot descriptor
_set_record = _RECORD_SLOT.__set__


def kernel_request(pose: Array, wrench: Array | None = None,
                   controller_force: Array | None = None) -> Array:
    """The request record (``kernel_records``): pose (6,), wrench (6,) and controller force
    (6,) [m, rad, N, N·m], absent parts zero (or left off at the end)."""
    parts = [pose]
    if wrench is not None or controller_force is not None:
        parts.append(np.zeros(6) if wrench is None else wrench)
    if controller_force is not None:
        parts.append(controller_force)
    return np.concatenate(parts).astype(np.float64, copy=False)


def singular_distribution(robot: Robot, ctx: DistributionContext, kd: KernelData, meth: Method,
                          out: Array, lo: Array, hi: Array) -> Distribution:
    """The answer to a kernel output record with code SINGULAR (a cable of ~zero length: its
    direction is undefined): t_min as the tensions, status SINGULAR, ``emergency_stop``."""
    m, lay = kd.m, kd.layout
    W = out[lay.W:lay.W + 6 * m].reshape(6, m)
    return finish(robot, ctx, meth, W, out[lay.wrench:lay.wrench + 6], lo.copy(), lo, hi,
                  status=Status.SINGULAR, details={"rank": None}, message=_SINGULAR_MESSAGE)


def polygon_fast(
    robot: Robot, ctx: DistributionContext, meth: Method, request: Array, lo: Array,
    hi: Array, nu: float, direction: Any, point_model: bool, gravity: bool = False,
) -> Distribution | None:
    """Kernel version of ``api._polygon_method`` (None: use the reference path).

    request: pose | wrench | controller force (:func:`kernel_request`); the wrench balanced is
    wrench − controller force, plus the gravity wrench (computed in the kernel, same
    expression as ``DistributionContext.gravity``) if ``gravity``."""
    mode = MODES.get(meth)
    if mode is None or (meth is Method.INTERMEDIATE and ctx.so_form != "corners"):
        return None
    kd = kernel_data(ctx)
    if kd is None:
        return None
    probe_d = kd.default_probe if mode == K.MODE_BM else kd.probe(direction)
    lo, hi = kernel_array(lo), kernel_array(hi)
    bounds, fixed = kd.bounds(lo, hi)
    nu = float(nu)
    out, code = kd.call(point_model, kernel_array(request), bounds, probe_d, mode, nu,
                        int(gravity), fixed)
    if code == K.FALLBACK or code == K.INVALID:
        return None
    m, lay = kd.m, kd.layout
    if code == K.SINGULAR:
        return singular_distribution(robot, ctx, kd, meth, out, lo, hi)
    if code == K.EMPTY:
        tp = out[lay.particular:lay.particular + m]
        poly = Polygon(np.zeros((0, 2)), np.zeros((0, m)), np.zeros((0, 2), dtype=np.int64), 0.0,
                       np.full(2, np.nan), np.full(m, np.nan), tp,
                       out[lay.null_basis:lay.null_basis + 2 * m].reshape(m, 2), "empty")
        return kernel_distribution(ctx, kd, meth, out, code, {"polygon": poly}, mode, nu)
    if ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None):
        return _rate_limited(robot, ctx, kd, meth, out, lo, hi, mode, nu, probe_d)
    return kernel_distribution(ctx, kd, meth, out, code, None, mode, nu)


def _rate_limited(
    robot: Robot, ctx: DistributionContext, kd: KernelData, meth: Method, out: Array,
    lo: Array, hi: Array, mode: int, nu: float, probe_d: Array,
) -> Distribution:
    """The kernel's polygon and stiffness, λ moved by the context's rate limit
    (``continuity.apply_continuity``), the displacement and stability redone at that λ."""
    m, lay = kd.m, kd.layout
    details = kernel_details(out, lay, m, mode, nu)
    lam = details.pop("lambda")  # re-added last, after the continuity keys
    details.pop("bm_displacement", None)
    details.pop("displacement", None)
    poly = details["polygon"]
    status = Status.UNSTABLE if int(out[R.O_CODE]) == K.UNSTABLE else None
    message = UNSTABLE_MESSAGE if status is Status.UNSTABLE else ""
    lam, _ = apply_continuity(poly, lam, ctx, details)
    t = poly.tensions_at(lam)
    if mode != K.MODE_BM:
        Ks = out[lay.stiffness:lay.corner_values].reshape(3, 6, 6)
        stiff = AffineStiffness(Ks[0], Ks[1], Ks[2], probe_d[0], probe_d[1])
        details["bm_displacement"] = float(out[R.O_BM_VALUE])
        details["displacement"] = float(stiff.displacement_one(lam))
        eig = float(stiff.stability(lam))
        details["stable"] = bool(details["so_stable"]) and eig > 0.0
        details["stability_eigenvalue"] = eig
        if not details["stable"]:
            status, message = Status.UNSTABLE, UNSTABLE_MESSAGE
    details["lambda"] = lam
    W = out[lay.W:lay.W + 6 * m].reshape(6, m)
    return finish(robot, ctx, meth, W, out[lay.wrench:lay.wrench + 6], t, lo, hi,
                  status=status, details=details, message=message,
                  degenerate=poly.kind != "polygon")


def batch(
    robot: Robot, poses: Array, ws: Array, meth: Method, lo: Array, hi: Array, nu: float,
    direction: Any, parallel: bool = False, point_model: bool = True,
    context: DistributionContext | None = None,
) -> tuple[Array, Array] | None:
    """Kernel batch (model I, or model II for a robot with pulleys unless ``point_model``):
    (T (N, m), headers (N, N_HEADER): each pose's output-record header, ``kernel_records.O_*``
    slots), or None (not applicable). ``distribute_batch`` uses model I only; ``context``
    (for ``robot``) saves building one."""
    mode = MODES.get(meth)
    if mode is None:
        return None
    kd = kernel_data(context if context is not None else DistributionContext(robot))
    if kd is None:
        return None
    n = poses.shape[0]
    T = np.empty((n, kd.m))
    headers = np.empty((n, R.N_HEADER))
    lo, hi = kernel_array(lo), kernel_array(hi)
    bounds, fixed = kd.bounds(lo, hi)
    fn = K.batch_parallel if parallel else K.batch_serial
    fn(kernel_array(poses), kernel_array(ws), kd.robot, bounds, kd.probe(direction), mode,
       float(nu), fixed, int(not (point_model or kd.point)), T, headers)
    return T, headers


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
    t0 = time.perf_counter()
    for meth in (Method.BARYCENTER, Method.INTERMEDIATE):
        polygon_fast(robot, ctx, meth, X, ctx.t_min, ctx.t_max, 0.5, DEFAULT_DIRECTION, True,
                     True)
    _WARM["cycle_point"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    romp = preset("romp")
    rctx = DistributionContext(romp)
    Xr = romp.home_pose.astype(float)
    for meth in (Method.BARYCENTER, Method.INTERMEDIATE):
        polygon_fast(romp, rctx, meth, Xr, rctx.t_min, rctx.t_max, 0.5, DEFAULT_DIRECTION,
                     False, True)
    _WARM["cycle_pulleys"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    P = np.tile(X, (2, 1))
    w = np.tile(ctx.gravity(X), (2, 1))
    batch(robot, P, w, Method.INTERMEDIATE, ctx.t_min, ctx.t_max, 0.5, DEFAULT_DIRECTION)
    _WARM["batch_serial"] = time.perf_counter() - t0
    if parallel:
        t0 = time.perf_counter()
        batch(robot, P, w, Method.INTERMEDIATE, ctx.t_min, ctx.t_max, 0.5, DEFAULT_DIRECTION,
              parallel=True)
        _WARM["batch_parallel"] = time.perf_counter() - t0
    return dict(_WARM)


__all__ = ["MODES", "UNSTABLE_MESSAGE", "KernelData", "KernelDistribution", "batch",
           "kernel_array", "kernel_data", "kernel_details", "kernel_distribution",
           "record_stability", "singular_distribution",
           "kernel_polygon", "kernel_request", "polygon_fast", "warmup"]
