"""Where the API lives: the one place the version prefix is spelled (server and client)."""

from __future__ import annotations

API_VERSION = "v1"
#: prefix of every REST route and of the websocket stream
API_PREFIX = f"/api/{API_VERSION}"

__all__ = ["API_PREFIX", "API_VERSION"]
