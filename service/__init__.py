"""CDPR service: FastAPI app, robot registry, persistence, jobs, websocket control stream."""

__version__ = "0.1.0"
