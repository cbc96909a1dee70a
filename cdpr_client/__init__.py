"""Thin typed client for the CDPR service (sync and async; control-loop stream).

    from cdpr_client import Client
    with Client("http://127.0.0.1:8000", token="...") as c:
        d = c.distribute("rowc", pose=[1.5, 0.35, 0.59, 0, 0, 0], method="sotda_corners")
        d = c.distribute("rowc", method="smooth_slack", wrench_error_threshold=5.0)
        with c.stream("rowc", encoding="msgpack") as s:
            reply = s.step({"pose": [1.5, 0.35, 0.59, 0, 0, 0]})

Every error it raises is a :class:`CdprClientError` (the tree in cdpr_client/_errors.py).
"""

from typing import get_args

from api_schemas.tension import DistributionMethod
from cdpr_client._async_stream import AsyncStream
from cdpr_client._client import AsyncClient, Client, ProgressCallback
from cdpr_client._errors import (
    ApiError,
    CdprClientError,
    JobFailed,
    JobTimeout,
    RequestInvalid,
    ResponseInvalid,
    StreamClosed,
    StreamError,
    StreamReplyError,
    StreamTimeout,
    TransportError,
)
from cdpr_client._stream import (
    InProcessTransport,
    SansIOTransport,
    Stream,
    StreamTransport,
    WebsocketsTransport,
)
from cdpr_client._version import USER_AGENT, __version__

#: the method names /robots/{id}/distribute accepts (``method=``), e.g. for a CLI's choices
DISTRIBUTION_METHODS: tuple[str, ...] = get_args(DistributionMethod)

__all__ = [
    "DISTRIBUTION_METHODS",
    "USER_AGENT",
    "ApiError",
    "AsyncClient",
    "AsyncStream",
    "CdprClientError",
    "Client",
    "InProcessTransport",
    "JobFailed",
    "JobTimeout",
    "ProgressCallback",
    "RequestInvalid",
    "ResponseInvalid",
    "SansIOTransport",
    "Stream",
    "StreamClosed",
    "StreamError",
    "StreamReplyError",
    "StreamTimeout",
    "StreamTransport",
    "TransportError",
    "WebsocketsTransport",
    "__version__",
]
