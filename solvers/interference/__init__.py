"""Cable interference: clearances of cables, platform and obstacles at poses and along motions.

    from solvers.interference import clearances, pair_table, Clearances, InterferenceStatus
    c = clearances(robot, poses, margin=0.005)     # c.clearance (N, P) [m], c.interference (N,)

Modules: clearance (pairs, per-pose clearances, the verdict), motion (the minimum clearance
along a trajectory, path or stop with a proven bound between instants), stops (which stop
strategies end before a given obstacle), maps (the clear and feasible ∧ clear layers of a
workspace map, and their PNG with the obstacles drawn), worst (the worst clearance per pose by
branch and bound, one compiled call per batch: maps and per-cycle checks), _kernel (compiled
distance kernels: closed-form segment–segment, GJK for convex shapes), _worst_kernel. The
collision geometry itself (cable diameters, platform shape, obstacles, mesh files) is
``models.collision``.
"""

from solvers.interference.clearance import (
    Clearances,
    InterferenceStatus,
    Pair,
    PairKind,
    check_margin,
    clearances,
    pair_table,
    shared_ends,
)
from solvers.interference.clearance import warmup as _warm_clearances
from solvers.interference.motion import MotionClearance, MotionStatus, motion_clearance
from solvers.interference.worst import WorstClearance, worst_clearance
from solvers.interference.worst import warmup as _warm_worst


def warmup() -> None:
    """Compile (or load from the on-disk cache) every interference kernel: the distance
    kernels of ``clearances`` and the worst-clearance kernel."""
    _warm_clearances()
    _warm_worst()


__all__ = [
    "Clearances",
    "InterferenceStatus",
    "MotionClearance",
    "MotionStatus",
    "Pair",
    "PairKind",
    "check_margin",
    "clearances",
    "motion_clearance",
    "pair_table",
    "shared_ends",
    "WorstClearance",
    "warmup",
    "worst_clearance",
]
