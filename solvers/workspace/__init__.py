"""Wrench-feasible workspace maps (thesis §1.1.1, §5.1; design §6.2).

Public API (stable; the service calls it)::

    from solvers.workspace import (WorkspaceSpec, WorkspaceMap, MapStatus, compute_map,
                                   grid_points, slice_points, point_list)

    grid_points(box | robot, shape=(nx, ny, nz), *, inset=0.0) -> WorkspaceSpec    # cell-centred
    slice_points(box | robot, axis="z", value=None, shape=(na, nb), *, inset=0.0) -> WorkspaceSpec
    point_list(points (N, 3) | poses (N, 6)) -> WorkspaceSpec

    compute_map(robot, points: WorkspaceSpec | (N, 3) | (N, 6), *,
                orientations=None,            # (K, 3) XYZ Euler [rad], tried at every point
                orientation_mode="all",       # "all": feasible for every orientation; "any"
                external_wrench_box=None,     # (lo (6,), hi (6,)) [N, N·m], added to gravity
                acceleration_box=None,        # (lo (6,), hi (6,)) [m/s², rad/s²], zero twist
                remove_cable=None,            # 0-based cable index (cable failure)
                wrench_closure=False,         # t_max -> ∞ (t_min kept)
                model="I",                    # "I" point exits | "II" swivel pulleys
                tolerance=1e-6,               # [N]: feasible iff margin >= −tolerance
                executor=None,                # None/"auto" | "serial" | "process" | Dask address
                                              # | SerialExecutor/ProcessExecutor/DaskExecutor
                progress=None,                # callable(fraction in [0, 1]) after every chunk
                cancel=None,                  # threading.Event-like; polled between chunks
                chunk_size=None,              # poses per numpy batch (default 1024)
                task_size=None,               # poses per executor task (default: the
                                              # executor's task_poses, else chunk_size,
                                              # else DEFAULT_TASK_POSES = 32768)
                orientation_levels=None,      # (K,) int level (tilt ring) of each orientation
                keep_per_orientation=True) -> WorkspaceMap   # False: fold K in the workers

    WorkspaceMap: feasible (N,) bool, margin (N,) [N], points (N, 3), orientations (K, 3) | None,
        per_orientation (K, N) bool | None, per_orientation_margin (K, N) | None,
        evaluated (N,), feasible_fraction, feasible_volume [m³] (grids: cell volume × count),
        feasible_area [m²] (slices), tolerance, status: MapStatus (COMPLETE | CANCELLED),
        model, spec, robot_name, removed_cable, wrench_closure, lp_fallbacks, elapsed [s],
        orientation_levels (K,) | None, max_level (N,) int | None (deepest level whose
        orientations are all feasible; −1 none)

    Orientation workspaces (``orientation.py``): constant-orientation, total-orientation over a
    cone of tilts × yaws, and the maximum tilt at every position::

        orientation_map(robot, spec, cone_set(half_angle, rings, azimuths, yaws), "max_tilt",
                        executor=DaskExecutor("tcp://scheduler:8786", task_poses=32768))
            -> OrientationMap(kind, wmap, tilts, max_tilt (N,) [rad])

Meaning of the margin [N]: at a pose, with b the wrench the cables must produce (W t = b,
b = 𝕀_p a − w_g − w_e), margin = max { s : W t = b, t_min + s ≤ t ≤ t_max − s }, the largest
uniform slack every cable can keep from both of its tension limits. margin ≥ 0 ⇔ wrench-feasible;
negative = infeasible by that many newtons (the limits would have to widen by |margin| each
side); at most min (t_max − t_min)/2. For a set of wrenches the margin is the worst case over the
set. Wrench closure: t_max = ∞, so margin = +inf where internal tension can grow without bound
(fully constrained robots inside their wrench-closure workspace). −inf: W t = b has no solution.

Wrench and acceleration boxes. The set of wrenches that can be balanced at a pose is convex
(a linear image of the tension box), so a box of external wrenches is inside it iff its 2^6
vertices are. With zero twist the dynamic wrench 𝕀_p a − w_g − w_e is affine in a, so an
acceleration box maps to a zonotope whose vertices are images of box vertices: again vertex checks
suffice, and both boxes together give a zonotope (Minkowski sum). The margin is a concave function
of b, so its minimum over the set is at a vertex; ``feasibility.wrench_margins`` evaluates that
minimum in closed form instead of enumerating 2^g vertices.

Maps are computed by ``feasibility.wrench_margins`` — exact LP duality, vectorised over poses
(see its docstring) — in chunks on an executor (``executor.py``); for redundancy-2 robots the
same computation runs compiled, fused per pose (``_kernel.py``; :func:`warmup` loads it, which a
process does once, ~0.3 s from the on-disk cache). Plots: ``plots.py``.
"""

from solvers.workspace.api import DEFAULT_CHUNK, MapStatus, WorkspaceMap, compute_map
from solvers.workspace.executor import DaskExecutor, ProcessExecutor, SerialExecutor
from solvers.workspace.feasibility import pose_margins, wrench_margins
from solvers.workspace.grid import WorkspaceSpec, grid_points, point_list, slice_points
from solvers.workspace.orientation import (
    OrientationMap,
    TiltSet,
    cone_set,
    constant_set,
    orientation_map,
)


def warmup() -> None:
    """Load (or compile, on the first run of a checkout) the compiled margin kernel, so that the
    first map a process computes does not pay for it."""
    from solvers.workspace import _kernel  # noqa: PLC0415 - loads numba on first use

    _kernel.warmup()


__all__ = [
    "DEFAULT_CHUNK",
    "DaskExecutor",
    "MapStatus",
    "OrientationMap",
    "ProcessExecutor",
    "SerialExecutor",
    "TiltSet",
    "WorkspaceMap",
    "WorkspaceSpec",
    "compute_map",
    "cone_set",
    "constant_set",
    "grid_points",
    "orientation_map",
    "point_list",
    "pose_margins",
    "slice_points",
    "warmup",
    "wrench_margins",
]
