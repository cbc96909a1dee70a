"""Tension distribution for CDPRs (thesis §4.3, §4.6–4.7, App. D; design §6.1).

    from solvers.tension import distribute, Method, Status, Distribution
    d = distribute(robot, pose, external_wrench=[0, 30, 0, 0, 0, 0], method="sotda_corners")

Modules:

    result          result types (Distribution, Polygon, Method, Status)
    verdict         the one status / action rule, its tolerances, and the stability rule
    inputs          the input checks of every entry point (method, model, ν, vectors, bounds)
    wrench          the wrench a distribution balances (gravity, external, dynamics, f_c)
    dispatch        :func:`distribute`: inputs, wrench, then the kernel or the reference path
    methods         the reference path of each method family on a built W and w
    batch           :func:`distribute_batch` (:class:`BatchDistribution`), same selection
    finish          Distribution assembly from a candidate t with the verdict
    linalg          linear algebra guarded against non-finite input; the rank rule
    polygon         feasible polygon (r = 2): partition / SVD parametrisation, clipping
    polytope        feasible polytope (r = 1, 3, 4); polytope_method: the methods on it
    closed_form     pseudo-inverse and the closed forms (Pott)
    stiffness_affine  K(λ) affine in the polygon coordinates
    selection       the SOTDA form and point on a feasible set
    sotda           SOTDA grid / corners / exact; sotda_polytope: on a polytope
    qp              proxsuite QPs; reference: cvxpy + clarabel (LP margin, QP reference)
    literature      analytic centre and smooth slack
    continuity      DistributionContext (per-robot state) and the rate limit
    problem         raw problems (own W, w, bounds)
    kernel/         the compiled hot path (its package doc lists its modules): the gate
                    ``kernel.plan.kernel_plan``, the lean entry, :class:`StreamSolver`;
                    call :func:`warmup` at start-up to compile or load the cached kernels
"""

from solvers.tension import sotda
from solvers.tension.batch import BatchDistribution, distribute_batch
from solvers.tension.continuity import DistributionContext
from solvers.tension.dispatch import distribute
from solvers.tension.kernel.polygon import KernelDistribution
from solvers.tension.kernel.stream import StreamResult, StreamSolver
from solvers.tension.kernel.warmup import warmup
from solvers.tension.polygon import feasible_polygon
from solvers.tension.result import Distribution, Method, Polygon, Status
from solvers.tension.stiffness_affine import DEFAULT_DIRECTION

__all__ = [
    "DEFAULT_DIRECTION",
    "BatchDistribution",
    "Distribution",
    "DistributionContext",
    "KernelDistribution",
    "Method",
    "Polygon",
    "Status",
    "StreamResult",
    "StreamSolver",
    "distribute",
    "distribute_batch",
    "feasible_polygon",
    "sotda",
    "warmup",
]
