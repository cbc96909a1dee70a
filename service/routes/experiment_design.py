"""Calibration experiment design (before the experiment): expected accuracy of a pose set and a
pose-set designer inside the wrench-feasible workspace, with a PNG plot (thin routes over
:mod:`solvers.estimation.experiment_design`). A robot with catenary cables is served with
the sag calibration's own sensitivities at the sagging statics' tensions; a pose without a
feasible sagging statics is 422 naming ``poses``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from fastapi import APIRouter, Response

from api_schemas.experiment_design import (
    AccuracyRequest,
    DesignRequest,
    DesignResponse,
    ExpectedAccuracyOut,
)
from service.deps import RobotDep, requires
from solvers.estimation import experiment_design as ed
from solvers.estimation.calibration import DEFAULT_FIXED
from solvers.estimation.calibration_planar import PLANAR_FIXED, planar_expected_accuracy

router = APIRouter(prefix="/robots/{robot_id}/calibration", tags=["estimation"])


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def accuracy_out(a: Any) -> ExpectedAccuracyOut:
    return ExpectedAccuracyOut(
        parameter_names=list(a.parameter_names),
        std=[_num(v) for v in a.std],
        exit_point_std=[[_num(v) for v in row] for row in a.exit_point_std],
        initial_length_std=[_num(v) for v in a.initial_length_std],
        max_exit_point_std=_num(a.max_exit_point_std),
        rank=int(a.rank),
        n_parameters=int(a.n_parameters),
        smallest_singular_value=float(a.smallest_singular_value),
        log_det=_num(a.log_det),
        poorly_determined=list(a.poorly_determined),
        encoder_noise=float(a.encoder_noise),
        n_poses=int(a.n_poses),
        model=a.model,
    )


def planar_accuracy_out(body: AccuracyRequest, robot: Any) -> ExpectedAccuracyOut:
    """A planar robot's expected accuracy (in-plane parameters; the spatial default gauge is
    read as the planar one, A1x A1y A2y)."""
    fixed = PLANAR_FIXED if tuple(body.fixed) == DEFAULT_FIXED else tuple(body.fixed)
    a = planar_expected_accuracy(robot, np.asarray(body.poses), body.encoder_noise, fixed=fixed)
    return ExpectedAccuracyOut(
        parameter_names=list(a.parameter_names),
        std=[_num(v) for v in a.std],
        exit_point_std=[[None if v is None else _num(v) for v in row] for row in a.exit_point_std],
        initial_length_std=[_num(v) for v in a.initial_length_std],
        max_exit_point_std=_num(a.max_exit_point_std),
        rank=int(a.rank),
        n_parameters=int(a.n_parameters),
        smallest_singular_value=float(a.smallest_singular_value),
        log_det=None,
        poorly_determined=list(a.poorly_determined),
        encoder_noise=float(a.encoder_noise),
        n_poses=int(a.n_poses),
        model="M1",
        not_identifiable=list(a.not_identifiable),
    )


def _design(body: DesignRequest, rec: Any) -> Any:
    return ed.design_poses(
        rec.robot,
        body.n_poses,
        encoder_noise=body.encoder_noise,
        target_std=body.target_std,
        max_poses=body.max_poses,
        criterion=body.criterion,
        candidates=None if body.candidates is None else np.asarray(body.candidates),
        model=body.model,
        fixed=tuple(body.fixed),
        known_orientations=body.known_orientations,
        mass=body.mass,
        grid=body.grid,
        tilt=tuple(body.tilt),
    )


@router.post(
    "/expected-accuracy",
    dependencies=[requires("calibration")],
    response_model=ExpectedAccuracyOut,
    summary="Expected std of every calibration parameter for a pose set",
)
def expected_accuracy(body: AccuracyRequest, rec: RobotDep) -> ExpectedAccuracyOut:
    if rec.robot.planar:
        return planar_accuracy_out(body, rec.robot)
    acc = ed.expected_accuracy(
        rec.robot,
        np.asarray(body.poses),
        body.encoder_noise,
        model=body.model,
        fixed=tuple(body.fixed),
        known_orientations=body.known_orientations,
        mass=body.mass,
    )
    return accuracy_out(acc)


@router.post(
    "/design",
    dependencies=[requires("calibration_design")],
    response_model=DesignResponse,
    summary="Greedy D/E-optimal calibration poses inside the wrench-feasible workspace",
)
def design(body: DesignRequest, rec: RobotDep) -> DesignResponse:
    d = _design(body, rec)
    return DesignResponse(
        poses=[[float(v) for v in row] for row in d.poses],
        accuracy=accuracy_out(d.accuracy),
        criterion=d.criterion,
        history=[_num(v) for v in d.history],
        candidates=d.candidates,
        feasible_candidates=d.feasible_candidates,
        target_std=d.target_std,
        target_reached=bool(d.target_reached),
    )


@router.post(
    "/design/plot",
    dependencies=[requires("calibration_design")],
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "PNG"}},
    summary="The designed poses and their expected exit-point accuracy as a PNG",
)
def design_plot(body: DesignRequest, rec: RobotDep) -> Response:
    d = _design(body, rec)
    return Response(ed.design_png(rec.robot, d), media_type="image/png")
