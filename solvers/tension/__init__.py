"""Tension distribution for CDPRs (thesis §4.3, §4.6–4.7, App. D; design §6.1).

    from solvers.tension import distribute, Method, Status, Distribution
    d = distribute(robot, pose, external_wrench=[0, 30, 0, 0, 0, 0], method="sotda_corners")

Modules: result (types), verdict (the one status / action rule and its tolerances), finish
(Distribution assembly), linalg (linear algebra guarded against non-finite input),
polygon (feasible polygon), closed_form (pseudo-inverse, Pott),
stiffness_affine (K(λ)), sotda (grid / corners / exact), qp (proxsuite), reference
(cvxpy + clarabel), continuity (context, rate limit), api (distribute, distribute_batch),
_kernel / fast (numba hot path for barycenter, sotda_corners, intermediate at redundancy 2;
call :func:`warmup` at start-up to compile or load the cached kernels).
"""

from solvers.tension import sotda
from solvers.tension.api import BatchDistribution, distribute, distribute_batch
from solvers.tension.continuity import DistributionContext
from solvers.tension.fast import warmup
from solvers.tension.polygon import feasible_polygon
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION

__all__ = [
    "DEFAULT_DIRECTION",
    "BatchDistribution",
    "Distribution",
    "DistributionContext",
    "Method",
    "Polygon",
    "Status",
    "distribute",
    "distribute_batch",
    "feasible_polygon",
    "sotda",
    "warmup",
]
