"""Protocol documents served next to the OpenAPI: the stream's AsyncAPI."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

import service
from api_schemas.asyncapi import stream_asyncapi

router = APIRouter(tags=["docs"])


@router.get("/asyncapi.json", summary="AsyncAPI 3.0 document of the websocket control stream")
def asyncapi() -> dict[str, Any]:
    """The control stream's protocol (messages, replies, close codes, subprotocols)."""
    return stream_asyncapi(service.__version__)
