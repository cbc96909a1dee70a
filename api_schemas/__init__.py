"""Wire types (pydantic v2) of the CDPR service, named by role. No numpy logic here."""

from api_schemas.common import ErrorDetail, ErrorResponse, Health
from api_schemas.jobs import JobInfo, JobList, JobResult
from api_schemas.kinematics import (
    CableLengthsRequest,
    CableLengthsResponse,
    GeometryResponse,
    PoseRequest,
    WrenchMatrixResponse,
)
from api_schemas.robots import (
    Deleted,
    RobotCreateRequest,
    RobotDetail,
    RobotList,
    RobotSummary,
    RobotUpdateRequest,
    RobotVersions,
)
from api_schemas.stream import StreamErrorReply, StreamMessage, StreamReply

__all__ = [
    "CableLengthsRequest",
    "CableLengthsResponse",
    "Deleted",
    "ErrorDetail",
    "ErrorResponse",
    "GeometryResponse",
    "Health",
    "JobInfo",
    "JobList",
    "JobResult",
    "PoseRequest",
    "RobotCreateRequest",
    "RobotDetail",
    "RobotList",
    "RobotSummary",
    "RobotUpdateRequest",
    "RobotVersions",
    "StreamErrorReply",
    "StreamMessage",
    "StreamReply",
    "WrenchMatrixResponse",
]
