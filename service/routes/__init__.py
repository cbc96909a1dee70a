"""HTTP routers: thin (parse -> call the domain -> shape the answer)."""

from __future__ import annotations

from fastapi import APIRouter


def optional_routers() -> list[APIRouter]:
    """Routers of the solver-backed endpoints."""
    from service.routes import tension, workspace

    return [tension.router, workspace.router]
