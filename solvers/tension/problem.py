"""Raw tension-distribution problems: a user's own W, w, bounds and stiffness model.

For users who model their robot elsewhere: no robot definition, no pose. The problem is

    W t = −w,   t_min ≤ t ≤ t_max,   W (d, m) of any row count d ≤ m,

and :func:`solve_problem` answers it with every method of :func:`solvers.tension.distribute`
and the same statuses, actions and verdict rule (:mod:`solvers.tension.verdict`): redundancy
r = m − rank(W); polygon-family methods at r = 2 on the feasible polygon, at r = 1, 3, 4 on
the feasible polytope (:mod:`solvers.tension.polytope`); W of rank < d is SINGULAR. There are
no drives, so ``Distribution.motor_torques`` is empty (0,).

The optional stiffness model (:class:`StiffnessModel`) is affine in the tensions,

    K(t) = K_c + W diag(k) Wᵀ + Σ_i t_i G_i   (d × d),

(K_c constant, k cable stiffness [N/m], G_i the per-tension geometric stiffness, e.g.
−∂W/∂X column i), which is exactly the structure of K_p + K_a; SOTDA and ν-intermediate need
it, and its ``probe`` δw (d,) (the displacement is measured along δw / |δw|); qp_stiffness
needs k (weights Σ t_i² / 2 k_i).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError, UnsupportedError
from solvers.tension import inputs, methods
from solvers.tension.finish import finish
from solvers.tension.linalg import NonFiniteError, eigvalsh
from solvers.tension.literature import LITERATURE_METHODS, distribute_literature
from solvers.tension.polygon import particular_and_basis, polygon_from_parametrisation
from solvers.tension.polytope import check_redundancy, polytope_from_parametrisation
from solvers.tension.polytope_method import on_feasible_set
from solvers.tension.qp import TensionQP
from solvers.tension.result import POLYGON_METHODS, Distribution, Method, Status
from solvers.tension.selection import Stiffness, so_form
from solvers.tension.stiffness_affine import AffineStiffness, AffineStiffnessR
from solvers.tension.verdict import stability_verdict, stable_eigenvalue

Array = npt.NDArray[np.float64]

#: largest problem accepted [cables] and row count (a raw W is data from outside)
MAX_CABLES = 64
MAX_ROWS = 6


@dataclass(frozen=True, eq=False)
class StiffnessModel:
    """K(t) = constant + W diag(cable_stiffness) Wᵀ + Σ_i t_i per_tension[i] (module doc).

    constant (d, d) [N/m, N, N·m/rad] or None; cable_stiffness (m,) [N/m] or None;
    per_tension (m, d, d) [1/m, …] or None; probe (d,) the small wrench δw [N, N·m]."""

    probe: Array
    constant: Array | None = None
    cable_stiffness: Array | None = None
    per_tension: Array | None = None


def _matrix(value: Any, shape: tuple[int, ...], name: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"expected numbers of shape {shape}", field=name) from None
    if arr.shape != shape:
        raise InvalidInputError(f"expected shape {shape}, got {arr.shape}", field=name)
    if not np.all(np.isfinite(arr)) or (
        arr.size and float(np.abs(arr).max()) > inputs.MAX_MAGNITUDE
    ):
        raise InvalidInputError(f"must be finite and within ±{inputs.MAX_MAGNITUDE:g}", field=name)
    return arr


def validate_stiffness(model: StiffnessModel, W: Array) -> StiffnessModel:
    """The model with every array checked against W (d, m); InvalidInputError naming the
    field (stiffness.constant, stiffness.cable_stiffness, stiffness.per_tension,
    stiffness.probe)."""
    d, m = W.shape
    probe = _matrix(model.probe, (d,), "stiffness.probe")
    if not float(np.abs(probe).max()) > 0.0:
        raise InvalidInputError("must be non-zero", field="stiffness.probe")
    const = (
        None if model.constant is None else _matrix(model.constant, (d, d), "stiffness.constant")
    )
    k = (
        None
        if model.cable_stiffness is None
        else _matrix(model.cable_stiffness, (m,), "stiffness.cable_stiffness")
    )
    if k is not None and np.any(k <= 0.0):
        raise InvalidInputError("cable stiffness must be > 0", field="stiffness.cable_stiffness")
    G = (
        None
        if model.per_tension is None
        else _matrix(model.per_tension, (m, d, d), "stiffness.per_tension")
    )
    if const is None and k is None:
        raise InvalidInputError(
            "give a constant part and/or the cable stiffness", field="stiffness.constant"
        )
    return StiffnessModel(probe, const, k, G)


def affine_in_lambda(model: StiffnessModel, W: Array, t_p: Array, N: Array) -> AffineStiffnessR:
    """K(λ) = K0 + Σ_j λ_j K_j for t = t_p + N λ (N (m, r)) from a validated model."""
    d = W.shape[0]
    Kc = np.zeros((d, d)) if model.constant is None else model.constant.copy()
    if model.cable_stiffness is not None:
        Kc = Kc + (W * model.cable_stiffness) @ W.T
    G = np.zeros((W.shape[1], d, d)) if model.per_tension is None else model.per_tension
    K0 = Kc + np.tensordot(t_p, G, axes=1)
    Ks = np.tensordot(N.T, G, axes=1)  # (r, d, d): Σ_i N_ij G_i
    probe = model.probe
    return AffineStiffnessR(K0, Ks, probe, probe / float(np.linalg.norm(probe)))


def solve_problem(
    W: npt.ArrayLike,
    wrench: npt.ArrayLike,
    t_min: npt.ArrayLike,
    t_max: npt.ArrayLike,
    *,
    method: Method | str = "barycenter",
    nu: float = 0.0,
    stiffness: StiffnessModel | None = None,
    reference: npt.ArrayLike | None = None,
    sotda_form: str = "corners",
    grid_resolution: int = 100,
) -> Distribution:
    """Tensions t (m,) [N] with W t = −w within [t_min, t_max] for a raw problem (module doc).

    Args:
        W: (d, m) matrix (d ≤ 6 rows, m ≤ 64 columns) [-, m]; wrench: (d,) w [N, N·m].
        t_min, t_max: scalars or (m,) [N], 0 < t_min ≤ t_max.
        method: a :class:`Method` name, as :func:`distribute`.
        nu: ν ∈ [0, 1) for ``intermediate``; sotda_form: SOTDA form behind ``intermediate``
            ("corners" | "exact" | "grid").
        stiffness: K(t) for the SOTDA methods, intermediate and qp_stiffness.
        reference: t_ref (m,) for ``qp_reference`` (default: the median of the bounds).
    Returns:
        :class:`Distribution` (statuses and actions of the verdict rule; motor_torques empty).
    Raises:
        InvalidInputError: malformed input (field W, wrench, t_min, t_max, nu, stiffness.*).
        UnsupportedError: a method that does not apply (redundancy, missing stiffness model).
    """
    meth = inputs.parse_method(method)
    Wa = np.asarray(W, dtype=float) if not isinstance(W, np.ndarray) else W.astype(float)
    if Wa.ndim != 2 or not 1 <= Wa.shape[0] <= MAX_ROWS or not 1 <= Wa.shape[1] <= MAX_CABLES:
        raise InvalidInputError(
            f"expected a (d, m) matrix with 1 ≤ d ≤ {MAX_ROWS} and "
            f"1 ≤ m ≤ {MAX_CABLES}, got shape {Wa.shape}",
            field="W",
        )
    d, m = Wa.shape
    Wa = _matrix(Wa, (d, m), "W")
    w = _matrix(wrench, (d,), "wrench")
    lo, hi = inputs.tension_bounds(t_min, t_max, m)
    nu = inputs.check_nu(meth, nu)
    if sotda_form not in ("corners", "exact", "grid"):
        raise InvalidInputError("expected 'corners', 'exact' or 'grid'", field="sotda_form")
    model = None if stiffness is None else validate_stiffness(stiffness, Wa)
    needs_k = meth in inputs.SO_METHODS or meth is Method.QP_STIFFNESS
    if needs_k and (
        model is None or (meth is Method.QP_STIFFNESS and model.cable_stiffness is None)
    ):
        what = "cable_stiffness" if meth is Method.QP_STIFFNESS else "a stiffness model"
        raise UnsupportedError(
            f"method '{meth.value}' needs {what} (field 'stiffness')", field="method"
        )
    rank = methods.rank_of(Wa)
    if meth in POLYGON_METHODS and m - rank != 2:
        check_redundancy(m - rank, meth.value)
    if rank < d:
        return finish(
            None,
            None,
            meth,
            Wa,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SINGULAR,
            details={"rank": rank, "redundancy": m - rank},
            message=f"W has rank {rank} < {d} rows: not every wrench can be balanced",
        )
    try:
        out = _dispatch(meth, Wa, w, lo, hi, nu, model, reference, sotda_form, grid_resolution)
    except NonFiniteError as err:
        out = finish(
            None,
            None,
            meth,
            Wa,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SINGULAR,
            message=f"singular problem: {err}",
        )
    except np.linalg.LinAlgError as err:
        out = finish(
            None,
            None,
            meth,
            Wa,
            w,
            lo.copy(),
            lo,
            hi,
            status=Status.SOLVER_ERROR,
            message=f"linear algebra failed: {err}",
        )
    out.details["redundancy"] = m - rank
    return out


def _dispatch(
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    nu: float,
    model: StiffnessModel | None,
    reference: Any,
    form: str,
    grid_resolution: int,
) -> Distribution:
    if meth in (Method.PSEUDO_INVERSE, Method.CLOSED_FORM, Method.CLOSED_FORM_IMPROVED):
        return methods.closed_method(None, None, meth, W, w, lo, hi)
    if meth is Method.LP_FEASIBILITY:
        return methods.lp_method(None, None, W, w, lo, hi)
    if meth in POLYGON_METHODS:
        return _polygon_family(meth, W, w, lo, hi, nu, model, form, grid_resolution)
    if meth in LITERATURE_METHODS:  # default parameters (the plain barriers, ρ, stop on error)
        return distribute_literature(None, None, meth, W, w, lo, hi)
    return _qp(meth, W, w, lo, hi, model, reference)


def _polygon_family(
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    nu: float,
    model: StiffnessModel | None,
    form: str,
    grid_resolution: int,
) -> Distribution:
    t_p, N, _ = particular_and_basis(W, w)
    stiff_r = (
        None if model is None or meth is Method.BARYCENTER else affine_in_lambda(model, W, t_p, N)
    )
    stiff: Stiffness | None = stiff_r
    if N.shape[1] == 2:
        poly: Any = polygon_from_parametrisation(t_p, N, lo, hi)
        if stiff_r is not None:  # the r = 2 SOTDA forms take the two-coordinate model
            stiff = AffineStiffness(
                stiff_r.K0, stiff_r.Ks[0], stiff_r.Ks[1], stiff_r.probe, stiff_r.direction
            )
    else:
        poly = polytope_from_parametrisation(t_p, N, lo, hi)
    return on_feasible_set(
        None, None, meth, W, w, lo, hi, nu, poly, stiff, so_form(meth, form), grid_resolution
    )


def _qp(
    meth: Method,
    W: Array,
    w: Array,
    lo: Array,
    hi: Array,
    model: StiffnessModel | None,
    reference: Any,
) -> Distribution:
    d, m = W.shape
    h, r = np.ones(m), np.zeros(m)
    details: dict[str, Any] = {}
    if meth is Method.QP_REFERENCE:
        given = reference is not None
        r = _matrix(reference, (m,), "reference") if given else 0.5 * (lo + hi)
        details["reference"] = "given" if given else "median"
    elif meth is Method.QP_STIFFNESS:
        assert model is not None
        assert model.cable_stiffness is not None
        k = model.cable_stiffness
        h = float(np.mean(k)) / k
    out = methods.qp_distribution(None, None, meth, W, w, lo, hi, h, r, TensionQP(m, d), details)
    if meth is Method.QP_STIFFNESS and out.feasible and model is not None:
        return _stability(out, model, W, lo, hi)
    return out


def _stability(
    out: Distribution, model: StiffnessModel, W: Array, lo: Array, hi: Array
) -> Distribution:
    """qp_stiffness: UNSTABLE + stop when sym K(t) is not positive definite at the answer."""
    K = affine_in_lambda(model, W, out.tensions, np.zeros((W.shape[1], 0))).K0
    eig = float(eigvalsh(0.5 * (K + K.T))[0])
    stable = stable_eigenvalue(eig)
    out.details["stable"] = stable
    out.details["stability_eigenvalue"] = eig if math.isfinite(eig) else None
    status, message = stability_verdict(True, stable)
    if status is None:
        return out
    return finish(
        None,
        None,
        out.method,
        W,
        out.wrench,
        out.tensions,
        lo,
        hi,
        status=status,
        details=out.details,
        message=message,
    )


__all__ = [
    "MAX_CABLES",
    "MAX_ROWS",
    "StiffnessModel",
    "affine_in_lambda",
    "solve_problem",
    "validate_stiffness",
]
