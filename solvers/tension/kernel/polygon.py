"""The kernel's answer as a :class:`Distribution`, for the redundancy-2 polygon methods
(barycenter, sotda_corners, intermediate with the corner form).

:func:`kernel_answer` finishes a kernel output record (code OK, UNSTABLE, EMPTY, SINGULAR)
into the same :class:`Distribution` as the reference path in
``solvers.tension.methods.polygon_method`` (same parametrisation, clipping order, tolerances
and details keys; tests check agreement to rounding), or None when the reference path must
decide (FALLBACK: the 6×6 partition W_B is ill-conditioned at this pose, or a model II anchor
on a swivel axis; INVALID: an input beyond ±MAX_MAGNITUDE, which the caller's validation
names). :func:`polygon_fast` is one kernel run (:meth:`KernelData.run`) and its answer.

Model I (or robots without pulleys): W, lengths, K_p, K_a and K_g are all computed in the
kernel from the pose. Model II: W and lengths by the ``models.fastpath`` model II formulas,
compiled (``compiled.wrench_pulleys``), and for SOTDA K_a(c) = −Σ_j (∂W/∂X_j) c with ∂W/∂X_j
analytic (``compiled.pulley_derivatives``: the chain rule through the same formulas, for the
twist δX = [δp, δθ] of ``models.rotation.perturb_pose``; ``models.stiffness`` takes central
differences with h = 1e-6, which agree to their own error, ~1e-10 of ∂W/∂X).

The kernel checks every cable length it computes against the length tolerance of
``models.kinematics`` (SINGULAR: an anchor on its exit point, answered with t_min and
``emergency_stop``, no linear algebra on an undefined W), picks the SOTDA corner among the
elastically stable ones (Cholesky of sym K) and tests the result the same way (the stability
rule and its messages: ``verdict.stability_verdict``; the smallest eigenvalue of sym K at the
result, a diagnostic in ``details``, is computed from the record's K when the details are
read, :func:`record_stability`); statuses come from ``solvers.tension.verdict``, the same rule
as the reference path (compiled in the kernel).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from models.robot import Robot
from solvers.tension.continuity import DistributionContext, apply_continuity
from solvers.tension.finish import finish
from solvers.tension.kernel import compiled, records
from solvers.tension.kernel.data import KernelData, kernel_array, kernel_data
from solvers.tension.kernel.plan import KernelPlan
from solvers.tension.result import Distribution, DistributionDetails, Method, Polygon, Status
from solvers.tension.stiffness_affine import AffineStiffness
from solvers.tension.verdict import (
    VERDICT_ACTIONS,
    VERDICTS,
    stability_verdict,
    stable_eigenvalue,
)

Array = npt.NDArray[np.float64]

_EMPTY_MESSAGE = "feasible polygon is empty: no tensions balance this wrench"
_SINGULAR_MESSAGE = (
    "singular pose: a cable is shorter than the length tolerance (an anchor "
    "on its exit point): its direction is undefined"
)


def kernel_polygon(out: Array, lay: records.OutputLayout, m: int) -> Polygon:
    """The feasible polygon from a kernel output record with code OK or UNSTABLE."""
    nv = int(out[records.O_NV])
    return Polygon(
        out[lay.vertices : lay.vertices + 2 * nv].reshape(nv, 2),
        out[lay.vertex_tensions : lay.vertex_tensions + nv * m].reshape(nv, m),
        out[lay.active : lay.active + 2 * nv].reshape(nv, 2).astype(np.int64),
        float(out[records.O_AREA]),
        out[lay.barycenter : lay.barycenter + 2],
        out[lay.barycenter_tensions : lay.barycenter_tensions + m],
        out[lay.particular : lay.particular + m],
        out[lay.null_basis : lay.null_basis + 2 * m].reshape(m, 2),
        compiled.KINDS[int(out[records.O_KIND])],  # type: ignore[arg-type]
    )


def empty_polygon(out: Array, lay: records.OutputLayout, m: int) -> Polygon:
    """The (empty) polygon of a record with code EMPTY: no corners, its parametrisation."""
    return Polygon(
        np.zeros((0, 2)),
        np.zeros((0, m)),
        np.zeros((0, 2), dtype=np.int64),
        0.0,
        np.full(2, np.nan),
        np.full(m, np.nan),
        out[lay.particular : lay.particular + m],
        out[lay.null_basis : lay.null_basis + 2 * m].reshape(m, 2),
        "empty",
    )


@numba.njit("float64(float64[:, :, ::1], float64, float64)", cache=True, error_model="numpy")
def _stability(Ks: Array, l1: float, l2: float) -> float:  # pragma: no cover - compiled
    """Smallest eigenvalue of S = sym K(λ) = ½ (K(λ) + K(λ)ᵀ) from Ks (3, 6, 6); NaN if an
    entry of S is not finite. Each entry is summed in the order numpy evaluates
    ``0.5 * (K0 + l1 * K1 + l2 * K2 + K0.T + l1 * K1.T + l2 * K2.T)`` (no fused
    multiply-add, no reassociation: the same bits), and the eigenvalues come from LAPACK's
    ``dsyevd`` on S's lower triangle, as in ``np.linalg.eigvalsh``."""
    S = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            v = 0.5 * (
                Ks[0, i, j]
                + l1 * Ks[1, i, j]
                + l2 * Ks[2, i, j]
                + Ks[0, j, i]
                + l1 * Ks[1, j, i]
                + l2 * Ks[2, j, i]
            )
            if not math.isfinite(v):
                return np.nan
            S[i, j] = v
    return np.linalg.eigvalsh(S)[0]


def record_stability(out: Array, lay: records.OutputLayout, l1: float, l2: float) -> float:
    """Smallest eigenvalue of sym K(λ) [N/m, N·m/rad] from the record's K(λ) = K[0] + λ1 K[1]
    + λ2 K[2] (summed in the order of the kernel's ``is_stable``; NaN if not finite). The kernel
    decides stability by Cholesky (``O_STABLE_AT``); this value is the diagnostic.

    Compiled (:func:`_stability`), at a fraction of the cost of thirteen array operations
    and numpy's argument checks, most of all between requests, whose code evicts theirs from
    the caches. LAPACK's ``dsyevd`` comes from the build numba links (SciPy's OpenBLAS; numpy
    calls the same routine of its own build): the number ``np.linalg.eigvalsh`` gives for the
    same S, bit for bit, on every answer tests/solvers/tension/test_kernel_plain_details.py
    produces. Raises ``LinAlgError`` when LAPACK does not converge, as numpy does."""
    try:
        return float(_stability(out[lay.stiffness : lay.corner_values].reshape(3, 6, 6), l1, l2))
    except ValueError as exc:  # numba's word for LAPACK's failure to converge
        raise np.linalg.LinAlgError("Eigenvalues did not converge") from exc


def kernel_details(
    out: Array, lay: records.OutputLayout, m: int, mode: int, nu: float
) -> DistributionDetails:
    """``Distribution.details`` of a kernel result with code OK or UNSTABLE, without rate
    limiting (keys and order as the reference path; "lambda" last)."""
    poly = kernel_polygon(out, lay, m)
    details: DistributionDetails = {"polygon": poly, "bm_lambda": poly.barycenter}
    lam = out[lay.lam : lay.lam + 2]
    if mode != compiled.MODE_BM:
        so = out[lay.so_lambda : lay.so_lambda + 2]
        so_stable = bool(out[records.O_STABLE] != 0.0)
        details.update(
            so_lambda=so,
            so_displacement=float(out[records.O_SO_VALUE]),
            so_evaluations=int(out[records.O_NV]),
            so_form="corners",
            so_stable=so_stable,
            nu=nu if mode == compiled.MODE_IS else 1.0,
            stable=so_stable and bool(out[records.O_STABLE_AT] != 0.0),
            stability_eigenvalue=record_stability(out, lay, float(lam[0]), float(lam[1])),
            bm_displacement=float(out[records.O_BM_VALUE]),
            displacement=float(out[records.O_DISPLACEMENT]),
        )
        if mode == compiled.MODE_SO:
            lam = so
    details["lambda"] = lam
    return details


def kernel_plain_details(
    out: Array, lay: records.OutputLayout, m: int, mode: int, nu: float
) -> dict[str, Any]:
    """:func:`kernel_details` as plain Python values, read straight from the record: arrays
    as (nested) lists of floats, numbers as float / int / bool, and the polygon as its
    ``kind``, ``area`` and ``vertices`` (nv, 2) only — without building the :class:`Polygon`
    (its vertex tensions, active bounds and parametrisation). Same keys, order and numbers
    as :func:`kernel_details` (a non-finite float stays what it is; so do the others)."""
    item = out.item  # one Python float per read (no numpy scalar, no slice for two numbers)
    nv = int(item(records.O_NV))
    lam = [item(lay.lam), item(lay.lam + 1)]
    details: dict[str, Any] = {
        "polygon": {
            "kind": compiled.KINDS[int(item(records.O_KIND))],
            "area": item(records.O_AREA),
            "vertices": out[lay.vertices : lay.vertices + 2 * nv].reshape(nv, 2).tolist(),
        },
        "bm_lambda": [item(lay.barycenter), item(lay.barycenter + 1)],
    }
    if mode != compiled.MODE_BM:
        so = [item(lay.so_lambda), item(lay.so_lambda + 1)]
        so_stable = item(records.O_STABLE) != 0.0
        details["so_lambda"] = so
        details["so_displacement"] = item(records.O_SO_VALUE)
        details["so_evaluations"] = nv
        details["so_form"] = "corners"
        details["so_stable"] = so_stable
        details["nu"] = nu if mode == compiled.MODE_IS else 1.0
        details["stable"] = so_stable and item(records.O_STABLE_AT) != 0.0
        details["stability_eigenvalue"] = record_stability(out, lay, lam[0], lam[1])
        details["bm_displacement"] = item(records.O_BM_VALUE)
        details["displacement"] = item(records.O_DISPLACEMENT)
        if mode == compiled.MODE_SO:
            lam = so
    details["lambda"] = lam
    return details


class KernelDistribution(Distribution):
    """A :class:`Distribution` over the kernel's output record: every field a controller
    reads (tensions, motor torques, status, action, residuals, margins, wrench) is set when
    the call returns, as views of the record or numbers from its header; ``details`` (the
    polygon, λ, the SOTDA values) is built from the record on its first access. Same fields
    and values as any Distribution (made by :func:`kernel_distribution`; the golden tests
    compare them bit for bit). Copy it with ``dataclasses.replace``, which reads every field
    (the record is kept in a slot)."""

    __slots__ = ("_record",)
    _record: tuple[Array, KernelData, int, float]  # (output record, KernelData, mode, ν)

    # a non-data descriptor: a ``details`` given at construction (in the instance dict) wins;
    # else built on first read and cached there. Not ``__getattr__``: a class defining it
    # loses CPython's specialised attribute reads on every field (≈ 50 ns a read)
    @functools.cached_property
    def details(self) -> DistributionDetails:
        out, kd, mode, nu = self._record
        return kernel_details(out, kd.layout, kd.m, mode, nu)

    def plain_details(self) -> dict[str, Any] | None:
        """``details`` as plain values (:func:`kernel_plain_details`: the polygon as its kind,
        area and vertices), built from the record without building ``details``; None when
        ``details`` were given at construction or already built (convert those)."""
        if "details" in self.__dict__:
            return None
        out, kd, mode, nu = self._record
        return kernel_plain_details(out, kd.layout, kd.m, mode, nu)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickled and copied as the plain Distribution of its field values (the record's
        KernelData holds compiled entry points)."""
        return Distribution, tuple(getattr(self, name) for name in _FIELD_NAMES)


_FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Distribution))


def kernel_distribution(
    ctx: DistributionContext,
    kd: KernelData,
    meth: Method,
    out: Array,
    code: int,
    details: DistributionDetails | None,
    mode: int,
    nu: float,
) -> KernelDistribution:
    """``finish.finish`` from a kernel output record with code OK, UNSTABLE or EMPTY (its t,
    residual, margins, torques and verdict: the same rule on the same numbers); ``details``
    None: built on first access."""
    item = out.item  # the header's numbers one by one (cheaper than a slice and a list)
    if code == _OK:
        status, action = _BY_VERDICT[int(item(_O_VERDICT))]
        message = ""
    elif code == _UNSTABLE:
        unstable, message = stability_verdict(item(_O_STABLE) != 0.0, item(_O_STABLE_AT) != 0.0)
        status, action = unstable or Status.UNSTABLE, "emergency_stop"
    else:
        status, action, message = Status.INFEASIBLE, "emergency_stop", _EMPTY_MESSAGE
    tensions, torques, wrench = kd.fields
    t = out[tensions]
    if action == "none":
        ctx.previous = t
    d = _new(KernelDistribution)  # the fields, without the frozen __init__'s cost
    residual = item(_O_RESIDUAL)
    fields = {
        "tensions": t,
        "motor_torques": out[torques],
        "status": status,
        "action": action,
        "residual": residual,
        "scaled_residual": residual / item(_O_SCALE),
        "margin_min": item(_O_MARGIN_MIN),
        "margin_max": item(_O_MARGIN_MAX),
        "wrench": out[wrench],
        "method": meth,
    }
    if message:  # else the class default ""
        fields["message"] = message
    if details is not None:
        fields["details"] = details
    _set_dict(d, fields)
    _set_record(d, (out, kd, mode, nu))
    return d


_new = object.__new__
_O_VERDICT, _O_RESIDUAL = records.O_VERDICT, records.O_RESIDUAL
_O_SCALE, _O_MARGIN_MIN, _O_MARGIN_MAX = records.O_SCALE, records.O_MARGIN_MIN, records.O_MARGIN_MAX
_O_STABLE, _O_STABLE_AT = records.O_STABLE, records.O_STABLE_AT
_OK, _UNSTABLE, _EMPTY, _SINGULAR = (
    compiled.OK,
    compiled.UNSTABLE,
    compiled.EMPTY,
    compiled.SINGULAR,
)
_BY_VERDICT = tuple(zip(VERDICTS, VERDICT_ACTIONS, strict=True))  # verdict code -> both
_RECORD_SLOT: Any = KernelDistribution.__dict__["_record"]  # the slot descriptor
_set_record = _RECORD_SLOT.__set__
#: sets an instance's __dict__ in one step (the frozen dataclass's __setattr__ refuses it)
_set_dict = next(
    c.__dict__["__dict__"] for c in KernelDistribution.__mro__ if "__dict__" in c.__dict__
).__set__


def singular_distribution(
    robot: Robot,
    ctx: DistributionContext,
    kd: KernelData,
    meth: Method,
    out: Array,
    lo: Array,
    hi: Array,
) -> Distribution:
    """The answer to a kernel output record with code SINGULAR (a cable of ~zero length: its
    direction is undefined): t_min as the tensions, status SINGULAR, ``emergency_stop``."""
    m, lay = kd.m, kd.layout
    W = out[lay.W : lay.W + 6 * m].reshape(6, m)
    return finish(
        robot,
        ctx,
        meth,
        W,
        out[lay.wrench : lay.wrench + 6],
        lo.copy(),
        lo,
        hi,
        status=Status.SINGULAR,
        details={"rank": None},
        message=_SINGULAR_MESSAGE,
    )


def kernel_answer(
    robot: Robot,
    ctx: DistributionContext,
    kd: KernelData,
    plan: KernelPlan,
    out: Array,
    code: int,
    lo: Array,
    hi: Array,
    nu: float,
    probe_d: Array,
) -> Distribution | None:
    """The Distribution of a kernel run's record (module doc); None for FALLBACK / INVALID
    (the reference path decides). A rate-limited context (``max_step`` / ``max_deviation``
    and previous tensions) moves λ by the continuity rule (:func:`rate_limited_answer`)."""
    if code in (_OK, _UNSTABLE):
        if ctx.previous is not None and (ctx.max_step is not None or ctx.max_deviation is not None):
            return rate_limited_answer(
                robot, ctx, kd, plan.method, out, lo, hi, plan.mode, nu, probe_d
            )
        return kernel_distribution(ctx, kd, plan.method, out, code, None, plan.mode, nu)
    if code == _EMPTY:
        return kernel_distribution(
            ctx,
            kd,
            plan.method,
            out,
            code,
            {"polygon": empty_polygon(out, kd.layout, kd.m)},
            plan.mode,
            nu,
        )
    if code == _SINGULAR:
        return singular_distribution(robot, ctx, kd, plan.method, out, lo, hi)
    return None


def polygon_fast(
    robot: Robot,
    ctx: DistributionContext,
    plan: KernelPlan,
    request: Array,
    lo: Array,
    hi: Array,
    nu: float,
    direction: Any,
    gravity: bool = False,
) -> Distribution | None:
    """One kernel run for ``plan`` and its answer (:func:`kernel_answer`; None: use the
    reference path).

    request: pose | wrench | controller force (``kernel_request``); the wrench balanced is
    wrench − controller force, plus the gravity wrench (computed in the kernel, same
    expression as ``DistributionContext.gravity``) if ``gravity``."""
    kd = kernel_data(ctx)
    assert kd is not None  # a plan exists only for a context with kernel data
    lo, hi = kernel_array(lo), kernel_array(hi)
    nu = float(nu)
    out, code, probe_d = kd.run(
        plan.point, kernel_array(request), plan.mode, nu, int(gravity), lo, hi, direction
    )
    return kernel_answer(robot, ctx, kd, plan, out, code, lo, hi, nu, probe_d)


def rate_limited_answer(
    robot: Robot,
    ctx: DistributionContext,
    kd: KernelData,
    meth: Method,
    out: Array,
    lo: Array,
    hi: Array,
    mode: int,
    nu: float,
    probe_d: Array,
) -> Distribution:
    """The kernel's polygon and stiffness, λ moved by the context's rate limit
    (``continuity.apply_continuity``), the displacement and stability redone at that λ."""
    m, lay = kd.m, kd.layout
    details = kernel_details(out, lay, m, mode, nu)
    lam = details.pop("lambda")  # re-added last, after the continuity keys
    details.pop("bm_displacement", None)
    details.pop("displacement", None)
    poly = details["polygon"]
    status: Status | None = None
    message = ""
    if int(out[records.O_CODE]) == _UNSTABLE:
        status, message = stability_verdict(
            out.item(_O_STABLE) != 0.0, out.item(_O_STABLE_AT) != 0.0
        )
    lam, _ = apply_continuity(poly, lam, ctx, details)
    t = poly.tensions_at(lam)
    if mode != compiled.MODE_BM:
        Ks = out[lay.stiffness : lay.corner_values].reshape(3, 6, 6)
        stiff = AffineStiffness(Ks[0], Ks[1], Ks[2], probe_d[0], probe_d[1])
        details["bm_displacement"] = float(out[records.O_BM_VALUE])
        details["displacement"] = float(stiff.displacement_one(lam))
        eig = float(stiff.stability(lam))
        so_stable = bool(details["so_stable"])
        details["stable"] = so_stable and stable_eigenvalue(eig)
        details["stability_eigenvalue"] = eig
        if not details["stable"]:
            status, message = stability_verdict(so_stable, stable_eigenvalue(eig))
    details["lambda"] = lam
    W = out[lay.W : lay.W + 6 * m].reshape(6, m)
    return finish(
        robot,
        ctx,
        meth,
        W,
        out[lay.wrench : lay.wrench + 6],
        t,
        lo,
        hi,
        status=status,
        details=details,
        message=message,
        degenerate=poly.kind != "polygon",
    )


__all__ = [
    "KernelDistribution",
    "empty_polygon",
    "kernel_answer",
    "kernel_details",
    "kernel_distribution",
    "kernel_plain_details",
    "kernel_polygon",
    "polygon_fast",
    "rate_limited_answer",
    "record_stability",
    "singular_distribution",
]
