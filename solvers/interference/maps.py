"""Interference-free workspace maps: the wrench-feasible map, the ``clear`` layer and their
conjunction on the same poses, and a PNG with the obstacles drawn.

    wmap, layers = interference_map(robot, slice_points(robot, "z", 1.0, (40, 40)))
    layers.feasible, layers.clear, layers.feasible_and_clear (N,) bool; layers.worst (N,) [m]
    fig = interference_figure(robot, wmap, layers)        # three panels, obstacles drawn

The clear layer is one compiled call over the whole grid (``worst_clearance(..., far=margin)``,
branch and bound: exact GJK only for the pairs whose cheap lower bound could be below the
margin), so ``worst`` is the exact worst clearance where it is below the margin and a lower
bound of it above; ``verdict_only=True`` also stops at a point's first pair found below the
margin (the same verdicts; ``worst`` then a lower bound everywhere). The platform is at the
map's orientation (``orientation`` [rad], default zero) at every point.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from models.errors import InvalidInputError
from models.kinematics import GeometricModel
from models.robot import Robot
from solvers.interference.clearance import check_margin
from solvers.interference.worst import worst_clearance

Array = npt.NDArray[np.float64]
Mask = npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class ClearanceLayers:
    """Per point (N,): feasible (wrench-feasible), clear (no clearance below margin),
    feasible_and_clear; worst clearance [m] (exact below the margin and a lower bound above it;
    with ``exact`` False a lower bound everywhere, module doc); margin [m]."""

    feasible: Mask
    clear: Mask
    feasible_and_clear: Mask
    worst: Array
    margin: float
    exact: bool = True

    def fraction(self, layer: str) -> float:
        values: Mask = getattr(self, layer)
        return float(values.mean()) if values.size else 0.0


def interference_map(
    robot: Robot,
    points: Any,
    *,
    margin: float = 0.0,
    orientation: npt.ArrayLike | None = None,
    model: GeometricModel | None = None,
    verdict_only: bool = False,
    **map_options: Any,
) -> tuple[Any, ClearanceLayers]:
    """The wrench-feasible map (``solvers.workspace.compute_map``, options passed on) and the
    clearance layers of the same poses (module doc)."""
    from solvers.workspace import compute_map  # noqa: PLC0415 - loads scipy on first use

    margin = check_margin(margin)
    mdl: GeometricModel = robot.own_model if model is None else model
    phi = np.zeros(3) if orientation is None else np.asarray(orientation, dtype=float)
    if phi.shape != (3,) or not np.all(np.isfinite(phi)):
        raise InvalidInputError("expected 3 finite angles [rad]", field="orientation")
    opts = dict(map_options)
    if orientation is not None:
        opts["orientations"] = phi[None, :]
    wmap = compute_map(robot, points, model=mdl, **opts)
    X = np.zeros((wmap.points.shape[0], 6))
    X[:, :3] = wmap.points
    X[:, 3:] = phi
    worst = worst_clearance(
        robot, X, margin=margin, far=margin, verdict_only=verdict_only, model=mdl
    ).worst
    clear = worst >= margin
    feasible = np.asarray(wmap.feasible, dtype=bool)
    return wmap, ClearanceLayers(
        feasible=feasible,
        clear=clear,
        feasible_and_clear=feasible & clear,
        worst=worst,
        margin=margin,
        exact=not verdict_only,
    )


def _outline(shape: Any, plane: tuple[int, int]) -> Array:
    """The projection of a convex shape onto ``plane``: its 2-D hull (k, 2) [m]."""
    from scipy.spatial import ConvexHull, QhullError  # noqa: PLC0415 - optional or heavy, loaded on first use

    pts = np.asarray(shape.vertices, dtype=float)
    ang = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    if shape.disc_radius > 0 or shape.radius > 0:
        ring = []
        if shape.disc_radius > 0:
            a = np.asarray(shape.axis, dtype=float)
            u = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
            u /= np.linalg.norm(u)
            v = np.cross(a, u)
            ring.append(shape.disc_radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v))
        if shape.radius > 0:
            e = np.zeros((48, 3))
            e[:, plane[0]] = np.cos(ang)
            e[:, plane[1]] = np.sin(ang)
            ring.append(shape.radius * e)
        offsets = ring[0] if len(ring) == 1 else (ring[0][:, None] + ring[1][None]).reshape(-1, 3)
        pts = (pts[:, None, :] + offsets[None]).reshape(-1, 3)
    xy = pts[:, list(plane)]
    try:
        return np.asarray(xy[ConvexHull(xy).vertices], dtype=float)
    except (QhullError, ValueError):  # flat in this projection: a segment or a point
        return np.asarray(xy, dtype=float)


def interference_figure(
    robot: Robot, wmap: Any, layers: ClearanceLayers, *, title: str | None = None
) -> Any:
    """A slice map in three panels — wrench-feasible, clear, feasible ∧ clear — with every
    obstacle's projection drawn (hatched) and the exit points; returns a matplotlib Figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 - optional or heavy, loaded on first use
    from matplotlib.figure import Figure  # noqa: PLC0415 - optional or heavy, loaded on first use
    from matplotlib.patches import Polygon  # noqa: PLC0415 - optional or heavy, loaded on first use

    spec = wmap.spec
    if spec.kind != "slice" or spec.slice_axis is None:
        raise InvalidInputError("expected a map over slice_points(...)", field="wmap")
    plane = (spec.plane_axes[0], spec.plane_axes[1])
    names = "xyz"
    fig = Figure(figsize=(13.0, 4.6))
    FigureCanvasAgg(fig)
    na, nb = len(spec.axes[0]), len(spec.axes[1])
    panels = (
        ("wrench-feasible", layers.feasible, "Greens"),
        (f"clear (clearance ≥ {layers.margin * 1e3:g} mm)", layers.clear, "Blues"),
        ("feasible and clear", layers.feasible_and_clear, "Purples"),
    )
    box = np.asarray(robot.frame_box, dtype=float)
    for k, (name, mask, cmap) in enumerate(panels):
        ax = fig.add_subplot(1, 3, k + 1)
        grid = np.where(mask, 1.0, 0.15).reshape(na, nb)
        ax.pcolormesh(
            spec.axes[0], spec.axes[1], grid.T, cmap=cmap, vmin=0.0, vmax=1.3, shading="nearest"
        )
        a, b = plane
        ax.plot(
            [box[0, a], box[1, a], box[1, a], box[0, a], box[0, a]],
            [box[0, b], box[0, b], box[1, b], box[1, b], box[0, b]],
            color="black",
            lw=1.0,
        )
        ax.scatter(
            robot.exit_points[:, a],
            robot.exit_points[:, b],
            color="black",
            s=14,
            zorder=5,
            clip_on=False,
        )
        for ob in robot.obstacles:
            poly = _outline(ob.shape, plane)
            ax.add_patch(
                Polygon(
                    poly,
                    closed=True,
                    facecolor=(0.9, 0.3, 0.1, 0.35),
                    edgecolor=(0.6, 0.1, 0.0),
                    hatch="//",
                    lw=1.0,
                    zorder=4,
                )
            )
            c = poly.mean(axis=0)
            ax.annotate(
                ob.name, (c[0], c[1]), fontsize=7, ha="center", color=(0.4, 0.0, 0.0), zorder=6
            )
        ax.set_xlabel(f"{names[a]} [m]")
        ax.set_ylabel(f"{names[b]} [m]")
        ax.set_aspect("equal")
        ax.set_title(f"{name}: {100 * float(mask.mean()):.1f} %", fontsize=9)
    head = title or (
        f"{robot.name}, model {wmap.model}: {names[spec.slice_axis]} = {spec.slice_value:.3f} m"
    )
    fig.suptitle(head, fontsize=10)
    fig.tight_layout()
    return fig


__all__ = ["ClearanceLayers", "interference_figure", "interference_map"]
