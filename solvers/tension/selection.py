"""Selection of λ on a feasible set by a polygon-family method (barycenter, SOTDA, ν-IS).

Shared by the robot path at redundancy 2 (``methods.polygon_method``, feasible polygon), at any
other redundancy (:mod:`solvers.tension.polytope_method`, feasible polytope) and the raw-problem
path (:mod:`solvers.tension.problem`). The set is a :class:`Polygon` (r = 2, SOTDA forms of
:mod:`solvers.tension.sotda`) or a :class:`Polytope` (forms of
:mod:`solvers.tension.sotda_polytope`); the stiffness model is K(λ) affine in λ.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from solvers.tension import sotda, sotda_polytope
from solvers.tension.polytope import Polytope
from solvers.tension.result import Method, Polygon, Status
from solvers.tension.sotda import SotdaResult
from solvers.tension.stiffness_affine import AffineStiffness, AffineStiffnessR
from solvers.tension.verdict import stability_verdict, stable_eigenvalue

Array = npt.NDArray[np.float64]
Stiffness = AffineStiffness | AffineStiffnessR
FeasibleSet = Polygon | Polytope


def so_form(meth: Method, intermediate_form: str) -> str:
    """SOTDA form of a method: grid / exact / corners; ``intermediate`` uses the context's."""
    if meth is Method.SOTDA_GRID:
        return "grid"
    if meth is Method.SOTDA_EXACT:
        return "exact"
    if meth is Method.INTERMEDIATE:
        return intermediate_form
    return "corners"


def so_point(poly: FeasibleSet, stiff: Stiffness, form: str, grid_resolution: int) -> SotdaResult:
    """The SOTDA optimum of one form over the polygon or polytope."""
    if isinstance(poly, Polygon):
        assert isinstance(stiff, AffineStiffness)
        if form == "grid":
            return sotda.grid(poly, stiff, grid_resolution)
        return sotda.exact(poly, stiff) if form == "exact" else sotda.corners(poly, stiff)
    stiff_r = stiff if isinstance(stiff, AffineStiffnessR) else AffineStiffnessR.from_pair(stiff)
    if form == "grid":
        return sotda_polytope.grid(poly, stiff_r, grid_resolution)
    return (
        sotda_polytope.exact(poly, stiff_r)
        if form == "exact"
        else sotda_polytope.corners(poly, stiff_r)
    )


def select(
    poly: FeasibleSet,
    stiff: Stiffness | None,
    meth: Method,
    nu: float,
    form: str,
    grid_resolution: int,
    details: dict[str, Any],
) -> tuple[Array, SotdaResult | None]:
    """λ of the method (barycenter, SO point or IS = BM + ν (SO − BM)) and the SO result;
    records bm_lambda, so_* and nu in ``details``. ``stiff`` None only for barycenter."""
    details["bm_lambda"] = poly.barycenter
    if meth is Method.BARYCENTER or stiff is None:
        return poly.barycenter, None
    so = so_point(poly, stiff, form, grid_resolution)
    details.update(
        so_lambda=so.lam,
        so_displacement=so.displacement,
        so_evaluations=so.evaluations,
        so_form=so.form,
        so_stable=so.stable,
    )
    if "corner_gap" in so.info:  # exact form: how far the real-time corner answer is
        details["corner_gap"] = so.info["corner_gap"]
        details["on_boundary"] = so.info["on_boundary"]
    if "kkt_residual" in so.info:
        details["kkt_residual"] = so.info["kkt_residual"]
        details["hessian_min"] = so.info["hessian_min"]
    lam = sotda.intermediate(poly.barycenter, so.lam, nu) if meth is Method.INTERMEDIATE else so.lam
    details["nu"] = nu if meth is Method.INTERMEDIATE else 1.0
    return lam, so


def stiffness_outcome(
    poly: FeasibleSet, stiff: Stiffness, so: SotdaResult, lam: Array, details: dict[str, Any]
) -> tuple[Status | None, str]:
    """Displacements and stability at the final λ into ``details``; (UNSTABLE, why) when the
    choice is not elastically stable, else (None, "")."""
    bm_value = so.info.get("bm_value")
    details["bm_displacement"] = (
        float(bm_value) if isinstance(bm_value, float) else stiff.displacement_one(poly.barycenter)
    )
    details["displacement"] = so.displacement if lam is so.lam else stiff.displacement_one(lam)
    eig = so.stability if lam is so.lam else float(stiff.stability(lam))
    details["stable"] = stable_eigenvalue(eig) and so.stable
    details["stability_eigenvalue"] = eig
    return stability_verdict(so.stable, stable_eigenvalue(eig), _noun(poly))


def _noun(poly: FeasibleSet) -> str:
    return "polygon" if isinstance(poly, Polygon) else "polytope"


__all__ = ["FeasibleSet", "Stiffness", "select", "so_form", "so_point", "stiffness_outcome"]
