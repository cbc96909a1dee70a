"""HTTP routers: thin (parse -> call the domain -> shape the answer)."""

from __future__ import annotations

from fastapi import APIRouter


def optional_routers() -> list[APIRouter]:
    """Routers of the solver-backed endpoints."""
    from service.routes import estimation, tension, trajectory, workspace

    return [tension.router, workspace.router, trajectory.router, estimation.router]
