"""PNG pictures of workspace maps (matplotlib, Agg; no pyplot, so safe in worker threads).

    slice_figure(robot, wmap)                    one slice map (kind "slice"), like thesis
                                                 Fig. 1.17 / 1.22 / 5.1: frame outline, exit
                                                 points A_i (a removed cable in red), feasible
                                                 cells coloured by margin [N], infeasible grey
    grid_slices_figure(robot, wmap, axis="z")    several levels of a 3-D grid map side by side
    tilt_figure(robot, wmap, max_tilt, max_angle)  largest feasible tilt [deg] at every
                                                 position (orientation.py), a slice or layers
    map_figure(robot, wmap)                      slice, grid layers or 3-D scatter, by spec kind
    orientation_figure(robot, omap)              an orientation workspace (orientation.py)
    view3d_figure(robot, wmap)                   3-D scatter of the feasible points by margin,
                                                 frame edges, exit points
    save_png(fig, path, dpi=120)                 write a figure (creates the parent folder)

Every function returns a ``matplotlib.figure.Figure``.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from models.errors import InvalidInputError
from models.robot import Robot
from solvers.workspace.api import WorkspaceMap
from solvers.workspace.grid import AXIS_NAMES
from solvers.workspace.orientation import OrientationMap

Array = npt.NDArray[np.float64]
CMAP = "viridis"
TILT_CMAP = "plasma"


def _norm(robot: Robot, wmap: WorkspaceMap) -> Normalize:
    finite = wmap.margin[np.isfinite(wmap.margin) & wmap.feasible]
    top = float(finite.max()) if finite.size else 1.0
    cap = float(np.min(robot.t_max - robot.t_min) / 2.0)
    if np.isfinite(cap):
        top = min(top, cap)
    return Normalize(vmin=0.0, vmax=max(top, 1e-9))


def _frame_outline(ax: Any, box: Array, plane: tuple[int, int]) -> None:
    a, b = plane
    xs = [box[0, a], box[1, a], box[1, a], box[0, a], box[0, a]]
    ys = [box[0, b], box[0, b], box[1, b], box[1, b], box[0, b]]
    ax.plot(xs, ys, color="black", lw=1.2, label="frame")


def _exit_points(
    ax: Any, robot: Robot, removed: int | None, plane: tuple[int, int] | None, three_d: bool = False
) -> None:
    pts = np.asarray(robot.exit_points)
    proj = pts if three_d or plane is None else pts[:, list(plane)]
    groups: dict[tuple[float, ...], list[int]] = {}
    for i, p in enumerate(proj):  # exit points that coincide in the projection share a label
        groups.setdefault(tuple(np.round(p, 6)), []).append(i)
    for members in groups.values():
        lost = removed is not None and removed in members
        colour = "red" if lost else "black"
        marker = "X" if lost else "o"
        label = "A" + ",".join(str(i + 1) for i in members)
        p = proj[members[0]]
        if three_d:
            ax.scatter(*p, color=colour, marker=marker, s=40 if lost else 18, depthshade=False)
            ax.text(*p, f" {label}", color=colour, fontsize=7)
        else:
            ax.scatter(
                p[0],
                p[1],
                color=colour,
                marker=marker,
                s=50 if lost else 22,
                zorder=5,
                clip_on=False,
            )
            ax.annotate(
                label,
                (p[0], p[1]),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=7,
                color=colour,
                annotation_clip=False,
            )


def _slice_axes(
    fig: Figure,
    ax: Any,
    robot: Robot,
    wmap: WorkspaceMap,
    values: Array,
    feasible: npt.NDArray[np.bool_],
    plane: tuple[int, int],
    axes: tuple[Array, ...],
    norm: Normalize,
    title: str,
    cmap: str = CMAP,
) -> Any:
    na, nb = len(axes[0]), len(axes[1])
    grid = np.where(feasible, values, np.nan).reshape(na, nb)
    base = np.where(feasible, np.nan, 1.0).reshape(na, nb)  # infeasible: light grey
    ax.pcolormesh(axes[0], axes[1], base.T, cmap="Greys", vmin=0.0, vmax=6.0, shading="nearest")
    mesh = ax.pcolormesh(axes[0], axes[1], grid.T, cmap=cmap, norm=norm, shading="nearest")
    box = np.asarray(robot.frame_box, dtype=float)
    _frame_outline(ax, box, plane)
    _exit_points(ax, robot, wmap.removed_cable, plane)
    ax.set_xlabel(f"{AXIS_NAMES[plane[0]]} [m]")
    ax.set_ylabel(f"{AXIS_NAMES[plane[1]]} [m]")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    return mesh


def _describe(robot: Robot, wmap: WorkspaceMap) -> str:
    what = f"{robot.name}"
    if wmap.removed_cable is not None:
        what += f" without cable {wmap.removed_cable + 1}"
    tmax = "∞" if wmap.wrench_closure else f"{float(np.max(robot.t_max)):.0f}"
    return f"{what}, model {wmap.model}, t ∈ [{float(np.min(robot.t_min)):.0f}, {tmax}] N"


def _slice_canvas(robot: Robot, plane: tuple[int, int]) -> Figure:
    """A figure sized to the frame's extent in ``plane`` (one slice and its colour bar)."""
    span = np.ptp(np.asarray(robot.frame_box, dtype=float)[:, list(plane)], axis=0)
    aspect = float(np.clip(span[1] / max(span[0], 1e-9), 0.4, 2.5))
    fig = Figure(figsize=(4.2 / np.sqrt(aspect) + 1.6, 4.2 * np.sqrt(aspect) + 0.9))
    FigureCanvasAgg(fig)
    return fig


def slice_figure(robot: Robot, wmap: WorkspaceMap, *, title: str | None = None) -> Figure:
    """A slice map (spec kind "slice"): feasible cells coloured by margin [N]."""
    spec = wmap.spec
    if spec.kind != "slice" or spec.slice_axis is None:
        raise InvalidInputError("expected a map over slice_points(...)", field="wmap")
    plane = (spec.plane_axes[0], spec.plane_axes[1])
    fig = _slice_canvas(robot, plane)
    ax = fig.add_subplot(1, 1, 1)
    norm = _norm(robot, wmap)
    head = title or _describe(robot, wmap)
    sub = (
        f"{AXIS_NAMES[spec.slice_axis]} = {spec.slice_value:.3f} m: feasible "
        f"{100 * wmap.feasible_fraction:.1f} % ({wmap.feasible_area:.2f} m²)"
    )
    mesh = _slice_axes(
        fig, ax, robot, wmap, wmap.margin, wmap.feasible, plane, spec.axes, norm, f"{head}\n{sub}"
    )
    fig.colorbar(mesh, ax=ax, label="margin [N] (uniform tension slack)")
    fig.tight_layout()
    return fig


def _layer_panels(
    fig: Figure,
    robot: Robot,
    wmap: WorkspaceMap,
    values: Array,
    feasible: npt.NDArray[np.bool_],
    norm: Normalize,
    cmap: str,
    axis: int | str,
    levels: int,
) -> Any:
    """``levels`` evenly spaced layers of grid values (N,) side by side; the last mesh."""
    spec = wmap.spec
    k = AXIS_NAMES.index(axis) if isinstance(axis, str) else int(axis)
    plane = (0, 1) if k == 2 else ((0, 2) if k == 1 else (1, 2))
    shape = spec.shape
    picks = np.unique(np.linspace(0, shape[k] - 1, levels + 2).round().astype(int)[1:-1])
    grid_values = values.reshape(shape)
    feas = feasible.reshape(shape)
    mesh = None
    for n_ax, level in enumerate(picks):
        ax = fig.add_subplot(1, len(picks), n_ax + 1)
        sl = [slice(None)] * 3
        sl[k] = slice(int(level), int(level) + 1)
        m2 = np.moveaxis(grid_values[tuple(sl)], k, -1)[..., 0]
        f2 = np.moveaxis(feas[tuple(sl)], k, -1)[..., 0]
        frac = float(f2.mean())
        mesh = _slice_axes(
            fig,
            ax,
            robot,
            wmap,
            m2.ravel(),
            f2.ravel(),
            plane,
            (spec.axes[plane[0]], spec.axes[plane[1]]),
            norm,
            f"{AXIS_NAMES[k]} = {spec.axes[k][level]:.2f} m ({100 * frac:.0f} %)",
            cmap,
        )
    fig.subplots_adjust(top=0.8)  # room for a two-line title
    return mesh


def _layers_size(wmap: WorkspaceMap, axis: int | str, levels: int) -> tuple[float, float]:
    k = AXIS_NAMES.index(axis) if isinstance(axis, str) else int(axis)
    n = len(np.unique(np.linspace(0, wmap.spec.shape[k] - 1, levels + 2).round()[1:-1]))
    return 3.6 * n + 1.2, 4.6


def grid_slices_figure(
    robot: Robot,
    wmap: WorkspaceMap,
    *,
    axis: int | str = "z",
    levels: int = 4,
    title: str | None = None,
) -> Figure:
    """``levels`` evenly spaced layers of a 3-D grid map, normal to ``axis``."""
    if wmap.spec.kind != "grid":
        raise InvalidInputError("expected a map over grid_points(...)", field="wmap")
    fig = Figure(figsize=_layers_size(wmap, axis, levels))
    FigureCanvasAgg(fig)
    mesh = _layer_panels(
        fig, robot, wmap, wmap.margin, wmap.feasible, _norm(robot, wmap), CMAP, axis, levels
    )
    fig.suptitle(
        title
        or f"{_describe(robot, wmap)}: feasible {100 * wmap.feasible_fraction:.1f}"
        f" % of the grid, {wmap.feasible_volume:.1f} m³",
        fontsize=10,
    )
    if mesh is not None:
        fig.colorbar(mesh, ax=fig.axes, label="margin [N]", shrink=0.8)
    return fig


def tilt_figure(
    robot: Robot,
    wmap: WorkspaceMap,
    max_tilt: Array,
    max_angle: float,
    *,
    axis: int | str = "z",
    levels: int = 4,
    title: str | None = None,
) -> Figure:
    """The largest reachable tilt at every position [deg] as a colour map (grey: not even the
    upright platform is feasible): one slice, or ``levels`` layers of a grid.

    Args: max_tilt (N,) [rad] with NaN where unreachable; max_angle [rad] top of the colour scale.
    """
    spec = wmap.spec
    if spec.kind not in ("slice", "grid"):
        raise InvalidInputError(
            "expected a map over slice_points(...) or grid_points(...)", field="wmap"
        )
    degrees = np.degrees(max_tilt)
    reached = np.isfinite(max_tilt)
    norm = Normalize(vmin=0.0, vmax=max(float(np.degrees(max_angle)), 1e-9))
    full = 100.0 * float(np.mean(max_tilt >= max_angle - 1e-12)) if max_tilt.size else 0.0
    head = title or (
        f"{_describe(robot, wmap)}\nmax tilt (cone up to "
        f"{np.degrees(max_angle):.0f}°: {full:.1f} % of the points)"
    )
    if spec.kind == "slice" and spec.slice_axis is not None:
        plane = (spec.plane_axes[0], spec.plane_axes[1])
        fig = _slice_canvas(robot, plane)
        ax = fig.add_subplot(1, 1, 1)
        mesh = _slice_axes(
            fig,
            ax,
            robot,
            wmap,
            degrees,
            reached,
            plane,
            spec.axes,
            norm,
            f"{head}\n{AXIS_NAMES[spec.slice_axis]} = {spec.slice_value:.3f} m",
            TILT_CMAP,
        )
        fig.colorbar(mesh, ax=ax, label="largest feasible tilt [deg]")
        fig.tight_layout()
        return fig
    fig = Figure(figsize=_layers_size(wmap, axis, levels))
    FigureCanvasAgg(fig)
    mesh = _layer_panels(fig, robot, wmap, degrees, reached, norm, TILT_CMAP, axis, levels)
    fig.suptitle(head, fontsize=10)
    if mesh is not None:
        fig.colorbar(mesh, ax=fig.axes, label="largest feasible tilt [deg]", shrink=0.8)
    return fig


def view3d_figure(
    robot: Robot,
    wmap: WorkspaceMap,
    *,
    max_points: int = 6000,
    title: str | None = None,
    seed: int = 0,
) -> Figure:
    """3-D scatter of the feasible points coloured by margin, with the frame and exit points."""
    fig = Figure(figsize=(7.0, 6.0))
    FigureCanvasAgg(fig)
    ax: Any = fig.add_subplot(1, 1, 1, projection="3d")
    pts = wmap.points[wmap.feasible]
    vals = wmap.margin[wmap.feasible]
    if len(pts) > max_points:
        keep = np.random.default_rng(seed).choice(len(pts), size=max_points, replace=False)
        pts, vals = pts[keep], vals[keep]
    norm = _norm(robot, wmap)
    sc = ax.scatter(
        pts[:, 0],
        pts[:, 1],
        pts[:, 2],
        c=np.clip(vals, norm.vmin, norm.vmax),
        cmap=CMAP,
        norm=norm,
        s=4,
        alpha=0.5,
        depthshade=False,
    )
    box = np.asarray(robot.frame_box, dtype=float)
    corners = np.array(list(itertools.product(*box.T)))
    for a, b in itertools.combinations(range(8), 2):
        if np.count_nonzero(corners[a] != corners[b]) == 1:
            ax.plot(*np.stack([corners[a], corners[b]]).T, color="black", lw=0.8)
    _exit_points(ax, robot, wmap.removed_cable, None, three_d=True)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    span = box[1] - box[0]
    ax.set_box_aspect(tuple(np.maximum(span, 0.15 * span.max())))
    vol = "" if not np.isfinite(wmap.feasible_volume) else f", {wmap.feasible_volume:.1f} m³"
    ax.set_title(
        title or f"{_describe(robot, wmap)}\nfeasible {100 * wmap.feasible_fraction:.1f} %{vol}",
        fontsize=9,
    )
    fig.colorbar(sc, ax=ax, label="margin [N]", shrink=0.6)
    return fig


def map_figure(robot: Robot, wmap: WorkspaceMap, *, title: str | None = None) -> Figure:
    """The natural picture of a map: its slice, a few grid layers, or a 3-D scatter of points."""
    if wmap.spec.kind == "slice":
        return slice_figure(robot, wmap, title=title)
    if wmap.spec.kind == "grid":
        return grid_slices_figure(robot, wmap, title=title)
    return view3d_figure(robot, wmap, title=title)


def orientation_figure(robot: Robot, omap: OrientationMap) -> Figure:
    """An orientation workspace: the max-tilt colour map (kind "max_tilt" over a slice or a
    grid), else the map of the set (feasible for every orientation) titled with the set."""
    angles = omap.tilts.angles
    if omap.kind == "max_tilt" and omap.wmap.spec.kind in ("slice", "grid"):
        return tilt_figure(robot, omap.wmap, omap.max_tilt, float(angles[-1]))
    if omap.kind == "constant":
        o = np.degrees(omap.tilts.orientations[0])
        what = f"constant orientation ({o[0]:.0f}°, {o[1]:.0f}°, {o[2]:.0f}°)"
    else:
        what = (
            f"total orientation: {omap.tilts.size} orientations, tilt ≤ "
            f"{np.degrees(angles[-1]):.0f}°"
        )
    return map_figure(robot, omap.wmap, title=f"{_describe(robot, omap.wmap)}\n{what}")


def save_png(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG to ``path`` (parents created); returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


__all__ = [
    "grid_slices_figure",
    "map_figure",
    "orientation_figure",
    "save_png",
    "slice_figure",
    "tilt_figure",
    "view3d_figure",
]
