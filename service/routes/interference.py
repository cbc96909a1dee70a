"""Clearances at poses: every cable pair, cable and platform against the platform and the
cell's obstacles (``solvers.interference``).

Bounded: at most ``CDPR_MAX_BATCH_POSES`` poses and ``MAX_CLEARANCE_VALUES`` pose × pair
values per request (413 naming ``poses``; ``detail: worst`` answers one value per pose)."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter

from api_schemas.interference import (
    ClearancePair,
    ClearanceRequest,
    ClearanceResponse,
    PoseClearance,
)
from service.deps import RobotDep, StateDep
from service.errors import limit_exceeded
from solvers.interference import clearances, pair_table

router = APIRouter(prefix="/robots/{robot_id}", tags=["interference"])

#: pose × pair clearances one answer may list (detail 'pairs')
MAX_CLEARANCE_VALUES = 1_000_000


@router.post(
    "/clearance",
    response_model=ClearanceResponse,
    summary="Clearances of cables, platform and obstacles at poses",
)
def clearance(body: ClearanceRequest, rec: RobotDep, state: StateDep) -> ClearanceResponse:
    robot = rec.robot
    poses = (
        np.asarray(robot.home_pose, dtype=float)[None, :]
        if body.poses is None
        else np.asarray(body.poses, dtype=float)
    )
    if poses.shape[0] > state.settings.max_batch_poses:
        raise limit_exceeded(f"at most {state.settings.max_batch_poses} poses per request", "poses")
    pairs = pair_table(robot)
    if body.detail == "pairs" and poses.shape[0] * len(pairs) > MAX_CLEARANCE_VALUES:
        raise limit_exceeded(
            f"{poses.shape[0]} poses × {len(pairs)} pairs exceed "
            f"{MAX_CLEARANCE_VALUES} values: send fewer poses or detail "
            "'worst'",
            "poses",
        )
    c = clearances(robot, poses, margin=body.margin, model=body.model)
    worst, worst_pair, status = c.worst, c.worst_pair, c.status
    out = []
    for n in range(poses.shape[0]):
        k = int(worst_pair[n])
        out.append(
            PoseClearance(
                status=status[n].value,
                worst=float(worst[n]) if k >= 0 else None,
                worst_pair=k if k >= 0 else None,
                worst_points=c.points[n, k].tolist() if k >= 0 else None,
                clearances=c.clearance[n].tolist() if body.detail == "pairs" else None,
            )
        )
    n_best = int(np.argmin(worst)) if pairs else None
    return ClearanceResponse(
        model=c.model,
        margin=c.margin,
        pairs=[
            ClearancePair(
                kind=p.kind,
                cables=list(p.cables),
                obstacle=p.obstacle,
                crossing=p.crossing,
                label=p.label,
            )
            for p in pairs
        ],
        poses=out,
        interference=bool(np.any(c.interference)),
        worst=float(worst[n_best]) if n_best is not None else None,
        worst_pose=n_best,
        worst_pair=int(worst_pair[n_best]) if n_best is not None else None,
    )
