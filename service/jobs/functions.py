"""Job functions (run in pool workers or on Dask): ``fn(payload, reporter) -> dict``.

Module-level so they pickle by reference; each turns a wire request into a solver call and the
solver result into a JSON-able dict shaped like the matching api_schemas response.
"""

from __future__ import annotations

import base64
import io
from dataclasses import replace
from typing import Any

import numpy as np
from pydantic import BaseModel

from api_schemas.estimation import CalibrationOut, CalibrationRequest
from api_schemas.workspace import (
    MapOptions,
    OrientationWorkspaceRequest,
    OrientationWorkspaceResponse,
    WorkspaceRequest,
    WorkspaceResponse,
)
from models.errors import InvalidInputError, UnsupportedError
from models.robot import Robot
from service.convert import jsonable
from service.jobs.worker import JobCancelled, Reporter
from solvers.workspace import (
    MapStatus,
    compute_map,
    cone_set,
    constant_set,
    grid_points,
    orientation_map,
    point_list,
    slice_points,
)


def _fin(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _box(b: Any) -> tuple[list[float], list[float]] | None:
    return None if b is None else (b.min, b.max)


def workspace_spec(robot: Robot, req: MapOptions) -> Any:

    region = req.region
    if req.remove_cable is not None and req.remove_cable >= robot.m:
        raise InvalidInputError(f"cable index must be < {robot.m} (0-based)", field="remove_cable")
    if region.kind == "points":
        widths = {len(p) for p in region.points}
        if len(widths) != 1 or widths - {3, 6}:
            raise InvalidInputError(
                "every point needs 3 (positions) or every point 6 (poses) values",
                field="region.points",
            )
        return point_list(np.asarray(region.points, dtype=float))
    box = robot if region.box is None else np.array([region.box.min, region.box.max])
    if region.kind == "slice":
        return slice_points(
            box,
            region.axis,
            region.value,
            tuple(region.shape),  # type: ignore[arg-type]
            inset=region.inset,
        )
    return grid_points(box, tuple(region.shape), inset=region.inset)  # type: ignore[arg-type]


def region_points(req: MapOptions) -> int:
    """Positions (or poses) of the request's region."""
    region = req.region
    return len(region.points) if region.kind == "points" else int(np.prod(region.shape))


def region_size(req: WorkspaceRequest) -> int:
    """Poses of a workspace request: points × orientations."""
    return region_points(req) * max(1, len(req.orientations or []))


def figure_png(fig: Any) -> bytes:
    """A matplotlib figure as PNG bytes."""
    return _png(fig)


def _png(fig: Any) -> bytes:

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _layers(wmap: Any) -> Any:
    """The map's clearance layers as ``solvers.interference.maps.ClearanceLayers``."""
    from solvers.interference.maps import ClearanceLayers  # noqa: PLC0415 - loads the clearance kernels on first use

    return ClearanceLayers(
        feasible=wmap.feasible,
        clear=wmap.clear,
        feasible_and_clear=wmap.feasible_and_clear,
        worst=wmap.worst_clearance,
        margin=float(wmap.interference_margin),
    )


def interference_png(robot: Robot, wmap: Any, title: str | None = None) -> bytes | None:
    """PNG of a map with the clear layer: a slice in three panels (wrench-feasible, clear,
    feasible ∧ clear) with every obstacle hatched; a grid or a point list as its usual picture
    of the feasible ∧ clear points. None when the map has no clear layer."""
    if wmap.clear is None:
        return None
    from solvers.interference.maps import interference_figure  # noqa: PLC0415 - loads matplotlib on first use
    from solvers.workspace import plots  # noqa: PLC0415 - loads matplotlib on first use

    if wmap.spec.kind == "slice":
        return _png(interference_figure(robot, wmap, _layers(wmap), title=title))
    both = replace(wmap, feasible=wmap.feasible_and_clear)
    head = f"{robot.name}: wrench-feasible and clear (margin {wmap.interference_margin * 1e3:g} mm)"
    return _png(plots.map_figure(robot, both, title=title or head))


def workspace_png(robot: Robot, wmap: Any) -> bytes:
    """PNG of a map: one slice, a few grid levels, or a 3-D scatter of a point list (with the
    clear layer: :func:`interference_png`)."""
    from solvers.workspace import plots  # noqa: PLC0415 - loads matplotlib on first use

    return interference_png(robot, wmap) or _png(plots.map_figure(robot, wmap))


def compute_workspace(
    robot: Robot,
    req: WorkspaceRequest,
    progress: Any = None,
    cancel: Any = None,
    executor: Any = "serial",
    chunk_size: int | None = None,
) -> Any:
    """The solver's WorkspaceMap for a request (raises JobCancelled when cancelled).

    ``chunk_size``: poses per batch of the numpy path and per task (default: the solver's,
    a task of ``DEFAULT_TASK_POSES`` for the compiled kernel)."""

    spec = workspace_spec(robot, req)
    wmap = compute_map(
        robot,
        spec,
        orientations=None if req.orientations is None else np.array(req.orientations),
        orientation_mode=req.orientation_mode,
        external_wrench_box=_box(req.external_wrench_box),
        acceleration_box=_box(req.acceleration_box),
        remove_cable=req.remove_cable,
        wrench_closure=req.wrench_closure,
        model=req.model or robot.own_model,
        tolerance=req.tolerance,
        executor=executor,
        progress=progress,
        cancel=cancel,
        chunk_size=chunk_size,
        keep_per_orientation=False,
        interference=req.interference,
        interference_margin=req.interference_margin,
    )
    if wmap.status is MapStatus.CANCELLED:
        raise JobCancelled("workspace")
    return wmap


def _summary(wmap: Any, png: bytes | None) -> dict[str, Any]:
    """The fields of a WorkspaceResponse but the per-point arrays."""

    spec = wmap.spec
    return dict(
        status=wmap.status.value,
        kind=spec.kind,
        shape=list(spec.shape),
        n_points=spec.n,
        feasible_fraction=float(wmap.feasible_fraction),
        feasible_volume=_fin(wmap.feasible_volume),
        feasible_area=_fin(wmap.feasible_area),
        lp_fallbacks=int(wmap.lp_fallbacks),
        elapsed_s=float(wmap.elapsed),
        plot_png_base64=None if png is None else base64.b64encode(png).decode(),
        **_layer_summary(wmap),
    )


def _layer_summary(wmap: Any) -> dict[str, Any]:
    """The clear layer's margin and fractions (of the evaluated points); {} without it."""
    if wmap.clear is None:
        return {}
    n_eval = int(np.count_nonzero(wmap.evaluated))

    def fraction(mask: Any) -> float:
        return int(np.count_nonzero(mask)) / n_eval if n_eval else float("nan")

    return dict(
        interference_margin=float(wmap.interference_margin),
        clear_fraction=fraction(wmap.clear),
        feasible_and_clear_fraction=fraction(wmap.feasible_and_clear),
    )


def _layer_arrays(wmap: Any) -> dict[str, Any]:
    """The clear layer's per-point arrays (numpy); {} without it."""
    if wmap.clear is None:
        return {}
    return dict(
        clear=wmap.clear,
        feasible_and_clear=wmap.feasible_and_clear,
        worst_clearance=wmap.worst_clearance,
    )


def _layer_lists(wmap: Any) -> dict[str, Any]:
    """The clear layer's per-point arrays as JSON lists (synchronous answers)."""
    if wmap.clear is None:
        return {}
    return dict(
        clear=[bool(x) for x in wmap.clear],
        feasible_and_clear=[bool(x) for x in wmap.feasible_and_clear],
        worst_clearance=jsonable(wmap.worst_clearance),
    )


def workspace_response(wmap: Any, req: MapOptions, png: bytes | None = None) -> WorkspaceResponse:
    """The synchronous answer (small maps: the arrays as JSON lists)."""
    return WorkspaceResponse(
        **_summary(wmap, png),
        points=jsonable(wmap.points) if req.include_points else None,
        feasible=[bool(x) for x in wmap.feasible] if req.include_points else None,
        margin=jsonable(wmap.margin) if req.include_points else None,
        **(_layer_lists(wmap) if req.include_points else {}),
    )


def _with_arrays(summary: BaseModel, include: bool, **arrays: Any) -> dict[str, Any]:
    """A job result: ``summary`` as JSON with numpy ``arrays`` in place of the null lists (the
    job store encodes them as arrays: a 10⁷-point map never becomes Python lists)."""
    out = summary.model_dump(mode="json")
    if include:
        out.update(arrays)
    return out


def workspace_result(wmap: Any, req: MapOptions, png: bytes | None = None) -> dict[str, Any]:
    """A workspace job's result: WorkspaceResponse as a dict, per-point arrays as numpy."""
    return _with_arrays(
        WorkspaceResponse(**_summary(wmap, png)),
        req.include_points,
        points=wmap.points,
        feasible=wmap.feasible,
        margin=wmap.margin,
        **_layer_arrays(wmap),
    )


def workspace_job(payload: dict[str, Any], reporter: Reporter) -> dict[str, Any]:
    """A workspace map; ``payload["executor"]``: where its chunks run (a DaskExecutor when the
    runner fans the job out)."""
    req = WorkspaceRequest.model_validate(payload["request"])
    robot = payload["robot"]
    wmap = compute_workspace(
        robot, req, reporter.progress, reporter, payload.get("executor", "serial")
    )
    return workspace_result(wmap, req, workspace_png(robot, wmap) if req.plot else None)


def orientation_spec(robot: Robot, req: OrientationWorkspaceRequest) -> tuple[Any, Any]:
    """(WorkspaceSpec of positions, TiltSet) of an orientation-workspace request."""

    spec = workspace_spec(robot, req)
    if spec.poses is not None:
        raise InvalidInputError("an orientation map takes positions (N, 3)", field="region.points")
    if req.kind == "constant":
        return spec, constant_set(req.orientation)
    return spec, cone_set(req.half_angle, req.rings, req.azimuths, req.yaws)


def compute_orientation_workspace(
    robot: Robot,
    req: OrientationWorkspaceRequest,
    progress: Any = None,
    cancel: Any = None,
    executor: Any = "serial",
    chunk_size: int | None = None,
) -> Any:
    """The solver's OrientationMap of a request (raises JobCancelled when cancelled).

    ``chunk_size``: poses per batch of the numpy path and per task (default: the solver's,
    a task of ``DEFAULT_TASK_POSES`` for the compiled kernel)."""

    spec, tilts = orientation_spec(robot, req)
    omap = orientation_map(
        robot,
        spec,
        tilts,
        req.kind,
        external_wrench_box=_box(req.external_wrench_box),
        acceleration_box=_box(req.acceleration_box),
        remove_cable=req.remove_cable,
        wrench_closure=req.wrench_closure,
        model=req.model or robot.own_model,
        tolerance=req.tolerance,
        executor=executor,
        progress=progress,
        cancel=cancel,
        chunk_size=chunk_size,
        interference=req.interference,
        interference_margin=req.interference_margin,
    )
    if omap.wmap.status is MapStatus.CANCELLED:
        raise JobCancelled("orientation workspace")
    return omap


def orientation_result(
    omap: Any, req: OrientationWorkspaceRequest, png: bytes | None = None
) -> dict[str, Any]:
    """An orientation job's result: OrientationWorkspaceResponse, per-point arrays as numpy."""
    wmap, tilts = omap.wmap, omap.tilts
    depth = wmap.max_level
    reached = [float(np.mean(depth >= j)) if depth.size else 0.0 for j in range(len(tilts.angles))]
    summary = OrientationWorkspaceResponse(
        **_summary(wmap, png),
        orientation_kind=omap.kind,
        n_orientations=tilts.size,
        n_poses=omap.n_poses,
        tilt_angles=[float(a) for a in tilts.angles],
        tilt_reached_fraction=reached,
    )
    return _with_arrays(
        summary,
        req.include_points,
        points=wmap.points,
        feasible=wmap.feasible,
        margin=wmap.margin,
        max_tilt=omap.max_tilt,
        **_layer_arrays(wmap),
        **({} if omap.max_clear_tilt is None else {"max_clear_tilt": omap.max_clear_tilt}),
    )


def orientation_response(
    omap: Any, req: OrientationWorkspaceRequest, png: bytes | None = None
) -> OrientationWorkspaceResponse:
    """The synchronous answer of an orientation map (small maps: the arrays as JSON lists)."""
    out = orientation_result(omap, req, png)
    if req.include_points:
        wmap = omap.wmap
        out.update(
            points=jsonable(wmap.points),
            feasible=[bool(x) for x in wmap.feasible],
            margin=jsonable(wmap.margin),
            max_tilt=jsonable(omap.max_tilt),
            **_layer_lists(wmap),
        )
        if omap.max_clear_tilt is not None:
            out["max_clear_tilt"] = jsonable(omap.max_clear_tilt)
    return OrientationWorkspaceResponse.model_validate(out)


def orientation_workspace_job(payload: dict[str, Any], reporter: Reporter) -> dict[str, Any]:
    """Constant-/total-orientation or max-tilt map (``payload["executor"]`` as for workspace)."""

    req = OrientationWorkspaceRequest.model_validate(payload["request"])
    robot = payload["robot"]
    omap = compute_orientation_workspace(
        robot, req, reporter.progress, reporter, payload.get("executor", "serial")
    )
    png = orientation_png(robot, omap) if req.plot else None
    return orientation_result(omap, req, png)


def orientation_png(robot: Robot, omap: Any) -> bytes:
    """PNG of an orientation map: with the clear layer over a slice, its three panels (clear:
    at every orientation of the set) titled with the set; else ``plots.orientation_figure``."""
    from solvers.workspace import plots  # noqa: PLC0415 - loads matplotlib on first use

    if omap.wmap.clear is not None and omap.wmap.spec.kind == "slice":
        tilt = float(np.degrees(omap.tilts.angles[-1]))
        title = (
            f"{robot.name}: {omap.kind} orientation map, {omap.tilts.size} orientations "
            f"(tilt ≤ {tilt:.0f}°); clear = clear at every orientation of the set"
        )
        return interference_png(robot, omap.wmap, title) or b""
    return _png(plots.orientation_figure(robot, omap))


def calibration_out(res: Any, errors: dict[str, Any] | None = None) -> dict[str, Any]:

    ident = res.identifiability
    return CalibrationOut(
        status=res.status.value,
        model=res.model,
        exit_points=jsonable(res.exit_points),
        initial_lengths=jsonable(res.initial_lengths),
        poses=jsonable(res.poses),
        cost=_fin(res.cost),
        residual_max=_fin(res.residual_max),
        residual_rms=_fin(res.residual_rms),
        iterations=int(res.iterations),
        solve_time=float(res.solve_time),
        condition_number=_fin(ident.condition_number),
        poorly_determined=list(ident.poorly_determined),
        errors=errors,
        encoder_noise=float(res.encoder_noise),
        residual_std=_fin(res.residual_std),
        noise_limit=_fin(res.noise_limit),
        not_identifiable=list(res.not_identifiable),
    ).model_dump(mode="json")


def _planar_calibration(robot: Any, req: Any, progress: Any) -> dict[str, Any]:
    """A planar robot's calibration (solvers/estimation/calibration_planar.py): from the
    measurements, or simulated on its own geometry (``simulate``: 16 seeded poses over the
    middle half of its frame, the exit-point guesses ±5 cm in the plane, l_0 +10 cm)."""
    from solvers.estimation import CalibrationData  # noqa: PLC0415 - loads casadi on first use
    from solvers.estimation.calibration_planar import calibrate_planar, simulate_planar_data  # noqa: PLC0415 - loads casadi on first use

    if req.model != "M1":
        raise UnsupportedError(
            "a planar robot's calibration is the in-plane M1 model (no "
            "swivel pulleys, no elastic M3)",
            "model",
        )
    if req.simulate is None:
        assert req.data is not None
        res = calibrate_planar(
            robot,
            calibration_data(req.data),
            multistart=req.multistart,
            seed=req.seed,
            encoder_noise=req.data.encoder_noise,
            progress=progress,
        )
        return calibration_out(res)
    rng = np.random.default_rng(req.seed)
    lo, hi = np.asarray(robot.frame_box, dtype=float)
    centre, half = (lo + hi) / 2, (hi - lo) / 4
    X = np.zeros((16, 6))
    X[:, :2] = centre[:2] + rng.uniform(-1, 1, (16, 2)) * half[:2]
    X[:, 2] = robot.plane_height
    X[:, 5] = rng.uniform(-0.25, 0.25, 16)
    dl, l1 = simulate_planar_data(robot, X, encoder_noise=req.simulate.encoder_noise, seed=req.seed)
    A = np.array(robot.exit_points, dtype=float)
    A[2:, :2] += rng.uniform(-0.05, 0.05, (robot.m - 2, 2))
    A[1, 0] += rng.uniform(-0.05, 0.05)
    res = calibrate_planar(
        robot,
        CalibrationData(dl, X, l1 + 0.1, A),
        multistart=req.multistart,
        seed=req.seed,
        encoder_noise=req.simulate.encoder_noise,
        progress=progress,
    )
    errors = {
        "max_D_A": float(np.abs(res.exit_points - robot.exit_points).max()),
        "max_D_l": float(np.abs(res.initial_lengths - l1).max()),
        "max_D_X_position": float(np.abs(res.poses[:, :2] - X[:, :2]).max()),
    }
    return calibration_out(res, errors)


def calibration_data(d: Any) -> Any:
    """The solver's CalibrationData of a request's measured ``data`` (api_schemas.estimation)."""
    from solvers.estimation import CalibrationData  # noqa: PLC0415 - loads casadi on first use

    def arr(value: Any) -> np.ndarray | None:
        return None if value is None else np.asarray(value, dtype=float)

    return CalibrationData(
        delta_lengths=np.asarray(d.delta_lengths, dtype=float),
        pose_guesses=np.asarray(d.pose_guesses, dtype=float),
        initial_lengths_guess=np.asarray(d.initial_lengths_guess, dtype=float),
        exit_points_guess=arr(d.exit_points_guess),
        tensions=arr(getattr(d, "tensions", None)),
    )


def calibration_job(payload: dict[str, Any], reporter: Reporter) -> dict[str, Any]:
    """Self-calibration (M1/M2/M3) from measurements, or the thesis' simulated experiment."""
    from solvers.estimation import calibrate, simulate_calibration_experiment  # noqa: PLC0415 - loads casadi on first use

    req = CalibrationRequest.model_validate(payload["request"])
    reporter.progress(0.02)

    def progress(fraction: float) -> None:  # per solver iteration (solvers/estimation)
        reporter.progress(0.02 + 0.96 * fraction)

    if payload["robot"].planar:
        return _planar_calibration(payload["robot"], req, progress)
    if req.simulate is not None:
        sim = req.simulate
        rep = simulate_calibration_experiment(
            sim.data_model,
            req.model,
            req.seed,
            multistart=req.multistart,
            encoder_noise=sim.encoder_noise,
            tension_noise=sim.tension_noise,
            equilibrium=req.equilibrium,
            known_orientations=req.known_orientations,
            progress=progress,
        )
        errors = {
            "max_D_A": float(rep.max_D_A),
            "max_D_l": float(rep.max_D_l),
            "max_D_X_position": float(rep.max_D_X_position),
        }
        return calibration_out(rep.result, errors)
    assert req.data is not None
    d = req.data
    data = calibration_data(d)
    res = calibrate(
        payload["robot"],
        data,
        req.model,
        multistart=req.multistart,
        equilibrium=req.equilibrium,
        known_orientations=req.known_orientations,
        seed=req.seed,
        progress=progress,
        encoder_noise=d.encoder_noise,
    )
    return calibration_out(res)
