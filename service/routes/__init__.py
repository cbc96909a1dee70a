"""HTTP routers: thin (parse -> call the domain -> shape the answer)."""

from __future__ import annotations

from fastapi import APIRouter


def domain_routers() -> list[APIRouter]:
    """Routers of the solver-backed endpoints (tension, workspace, trajectory, estimation)."""
    from service.routes import (  # noqa: PLC0415 - the routers load with the app, not the package
        estimation,
        experiment_design,
        interference,
        model,
        tension,
        tension_solve,
        trajectory,
        workspace,
    )

    return [
        tension.router,
        workspace.router,
        trajectory.router,
        estimation.router,
        experiment_design.router,
        model.router,
        tension_solve.router,
        interference.router,
    ]
