"""Service configuration: one pydantic-settings ``Settings`` (environment prefix ``CDPR_``).

Examples: ``CDPR_DB_PATH=/var/lib/cdpr/cdpr.sqlite3``, ``CDPR_TOKEN_FILE=/run/secrets/cdpr``,
``CDPR_HOST=0.0.0.0`` (requires a token), ``CDPR_DASK_SCHEDULER=tcp://10.0.0.5:8786``,
``CDPR_CORS_ORIGINS=https://hmi.local,https://hmi2.local`` (or a JSON list).

Every field has a description; :func:`settings_table` renders them (with the format each
variable expects) as the table in docs/service.md, and a test keeps the two equal
(``python -m service.settings --write docs/service.md`` regenerates it). :func:`load_settings`
is how the service reads its environment: a bad value raises :class:`SettingsInvalid` naming
the variable, the value and the expected format.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import sys
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal
from urllib.parse import urlsplit

import annotated_types
from pydantic import Field, SecretStr, ValidationError, field_validator
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict
from pydantic_settings.exceptions import SettingsError

from api_schemas.stream import STREAM_METHODS as STREAM_METHOD_NAMES
from service.realtime import parse_cpus

ENV_PREFIX = "CDPR_"
#: a list setting: comma-separated text (``a,b``) or a JSON list (``["a", "b"]``)
TextList = Annotated[list[str], NoDecode]

# Tension methods a control stream may use: closed forms and the compiled polygon
# kernels, each a bounded per-message cost well inside the 2 ms cycle. Refused at stream open
# (REST and batch calls only): ``sotda_exact`` (vertex enumeration: 57 ms measured inline; 88 ms
# p50 on ROWC on a loaded 2-core box), ``sotda_grid`` (138 ms p50), ``lp_feasibility`` (19 ms)
# and the QP methods (iterative, 0.5-1.5 ms p50 and up to 13 ms on the same box: no bound).
# The list itself is a wire fact (api_schemas/stream.py: the AsyncAPI document's enum).
STREAM_METHODS: frozenset[str] = frozenset(STREAM_METHOD_NAMES)


class Settings(BaseSettings):
    """The service's configuration; each field is the environment variable ``CDPR_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, env_file=None, extra="ignore")

    db_path: Path = Field(default=Path("./var/cdpr.sqlite3"), description="SQLite database file")
    token: SecretStr | None = Field(default=None, description="bearer token for mutations/stream")
    token_file: Path | None = Field(default=None, description="file holding the bearer token")
    host: str = Field(
        default="127.0.0.1", description="address to bind (anything but loopback needs a token)"
    )
    port: int = Field(default=8000, ge=0, le=65535, description="HTTP port")

    max_request_bytes: int = Field(default=2_000_000, ge=1024, description="request body limit")
    max_batch_poses: int = Field(default=10_000, ge=1, description="poses per batch request")
    max_sync_grid_points: int = Field(default=5_000, ge=1, description="sync workspace limit")
    max_grid_points: int = Field(default=1_000_000, ge=1, description="workspace job limit")
    max_trajectory_samples: int = Field(
        default=200_000, ge=10, description="samples of a synchronous trajectory"
    )
    max_sync_path_segments: int = Field(
        default=1000,
        ge=1,
        description="segments of a synchronous path (G-code lines): planning costs ~1-7 ms each",
    )
    stream_deadline_us: float = Field(default=2000.0, gt=0, description="late-reply threshold")
    stream_max_in_flight: int = Field(
        default=64,
        ge=1,
        le=4096,
        description="per stream connection: replies the server holds unread by the client "
        "before it stops reading that connection (back-pressure to that client only)",
    )
    stream_slow_reader_timeout_s: float = Field(
        default=10.0,
        gt=0,
        le=3600,
        description="a stream held at its in-flight limit this long without the client "
        "reading is closed with code 4408 [s]",
    )
    ws_impl: Literal["websockets-sansio", "websockets", "auto"] = Field(
        default="websockets-sansio",
        description="uvicorn websocket implementation (sans-I/O: lowest stream latency tails)",
    )

    sync_budget_s: float = Field(
        default=10.0,
        gt=0,
        le=3600,
        description="server-side time budget of one synchronous workspace/trajectory request "
        "[s]: past it the work is cancelled and the answer is 503 (submit a job)",
    )
    max_active_jobs: int = Field(default=16, ge=1, description="queued + running jobs (429 past)")
    max_active_jobs_per_caller: int = Field(
        default=4, ge=1, description="queued + running jobs per caller (token) (429 past)"
    )
    job_retention_max_count: int = Field(default=200, ge=0, description="finished jobs kept")
    job_retention_max_age_s: float = Field(
        default=7 * 86400.0, ge=0, description="finished jobs older than this go [s]"
    )
    job_retention_max_bytes: int = Field(
        default=512 << 20, ge=0, description="stored job results kept at most [B]"
    )
    job_retention_sweep_s: float = Field(
        default=60.0, gt=0, description="period of the retention check [s]"
    )
    session_retention_max_count: int = Field(
        default=200, ge=0, description="estimation sessions kept (least recently updated go)"
    )
    session_retention_max_age_s: float = Field(
        default=7 * 86400.0, ge=0, description="estimation sessions idle longer are deleted [s]"
    )
    job_shutdown_grace_s: float = Field(
        default=3.0, ge=0, description="at shutdown, time for cancelled jobs to stop [s]"
    )

    job_workers: int = Field(default=1, ge=1, le=64, description="process-pool workers")
    dask_scheduler: str | None = Field(default=None, description="dask scheduler address")
    dask_task_poses: int = Field(
        default=262_144, ge=1, description="poses per Dask task of a fanned-out workspace job"
    )
    dask_retries: int = Field(
        default=2, ge=0, le=10, description="resubmissions of a Dask task that raised"
    )
    max_job_poses: int = Field(
        default=100_000_000,
        ge=1,
        description="poses (positions × orientations) of one orientation-workspace job",
    )
    job_nice: int = Field(
        default=10, ge=0, le=19, description="niceness of pool workers (the stream keeps priority)"
    )
    job_sched_idle: bool = Field(
        default=False,
        description="run pool workers under SCHED_IDLE (Linux): any ordinary "
        "task that wakes on their CPUs preempts them at once",
    )

    stream_port: int | None = Field(
        default=None,
        ge=0,
        le=65535,
        description="serve the control stream also on this port, from a dedicated child "
        "process (the stream plane; 0: any free port)",
    )
    stream_cpus: str | None = Field(
        default=None, description="CPU list for the event loop that answers streams, e.g. '0'"
    )
    http_cpus: str | None = Field(
        default=None, description="CPU list for the HTTP event loop when the stream plane is on"
    )
    job_cpus: str | None = Field(
        default=None,
        description="CPU list for job workers (default: the others, when stream_cpus is set)",
    )
    cpu_dma_latency_us: int | None = Field(
        default=None,
        ge=0,
        le=100_000,
        description="hold /dev/cpu_dma_latency at this value [µs] (0: CPUs never sleep deeply)",
    )
    gil_switch_interval_us: float | None = Field(
        default=None,
        gt=0,
        le=100_000,
        description="sys.setswitchinterval for the server [µs] (Python's default: 5000); a "
        "shorter one bounds how long a busy server thread delays the stream",
    )
    stream_rt_priority: int | None = Field(
        default=None,
        ge=1,
        le=99,
        description="SCHED_FIFO priority of the event-loop thread (needs CAP_SYS_NICE; threads "
        "and job workers it starts stay ordinary)",
    )
    stream_prewarm_us: float | None = Field(
        default=None,
        gt=0,
        le=100_000,
        description="rehearse a stream's last message (decode, solve, encode; reply discarded) "
        "this long [µs] before its next one is due, so that message meets warm "
        "caches; costs one solve per cycle",
    )
    stream_busy_poll_us: float | None = Field(
        default=None,
        gt=0,
        le=100_000,
        description="the stream plane's loop polls its sockets without sleeping this long [µs] "
        "before it blocks (spin, then sleep); burns that CPU: a dedicated stream "
        "CPU only",
    )
    stream_busy_poll_share: float = Field(
        default=0.5,
        gt=0,
        le=0.9,
        description="the busy poll spins at most this share of every second; the rest of "
        "the wait blocks, so a real-time loop stays below the kernel's real-time budget "
        "(95 % of each second by default)",
    )
    gc_freeze: bool = Field(default=True, description="freeze start-up objects out of the GC")
    stream_echo: bool = Field(
        default=False,
        description="benchmarks only: also serve a bare websocket echo at "
        "/api/v1/robots/{id}/stream-echo (same open checks and reader "
        "loop as the stream; bench/bench_service.py's reference)",
    )

    opcua_port: int | None = Field(
        default=None,
        ge=0,
        le=65535,
        description="serve OPC UA (opc.tcp) on this port beside REST and the stream, on the "
        "same host, from its own thread and event loop (docs/opcua.md; 0: any free "
        "port)",
    )
    opcua_security: Literal["none", "sign", "sign_and_encrypt"] = Field(
        default="none",
        description="weakest OPC UA message security offered: 'none' also offers the None "
        "policy (refused unless host is loopback), 'sign' Basic256Sha256 and "
        "Aes128_Sha256_RsaOaep with Sign and SignAndEncrypt, 'sign_and_encrypt' "
        "those with SignAndEncrypt only",
    )
    opcua_cert_dir: Path | None = Field(
        default=None,
        description="OPC UA server certificate and key (server_cert.der, server_key.pem; "
        "created on first start when missing, replaceable) and the trusted client "
        "certificates (trusted/*.der or *.pem)",
    )
    opcua_refresh_s: float = Field(
        default=1.0,
        gt=0,
        le=60,
        description="period of the OPC UA address space refresh: robots added or removed and "
        "active models changed appear within it [s]",
    )
    anonymous: Literal["compute", "read", "none"] = Field(
        default="compute",
        description="what callers without a token may do once a token exists "
        "(service/security/scopes.py): 'compute' reads and stateless computations, "
        "'read' reads only, 'none' nothing but /health and /ready",
    )
    stream_ticket_ttl_s: float = Field(
        default=10.0, gt=0, le=300, description="lifetime of a single-use stream ticket [s]"
    )
    token_rate_per_s: float = Field(
        default=20.0,
        gt=0,
        description="expensive routes: requests per second per caller and route (429 past)",
    )
    token_burst: int = Field(
        default=40, ge=1, description="expensive routes: burst per caller and route"
    )
    token_concurrency: int = Field(
        default=4, ge=1, description="expensive requests in flight per caller (429 past)"
    )
    audit_max_rows: int = Field(default=100_000, ge=100, description="audit entries kept")
    cors_origins: TextList = Field(
        default_factory=list, description="browser origins allowed by CORS (off when empty)"
    )
    stream_origins: TextList = Field(
        default_factory=list,
        description="without a token: browser pages (Origin header) allowed to open the stream, "
        "besides the server's own loopback origin (the console on "
        "http://127.0.0.1:<port> or http://localhost:<port>) and cors_origins; "
        "clients that send no Origin are not checked",
    )
    log_level: Literal["critical", "error", "warning", "info", "debug", "trace"] = Field(
        default="info", description="log level of the service and uvicorn"
    )
    log_json: bool = Field(default=True, description="log lines as JSON (else plain text)")

    @field_validator("cors_origins", "stream_origins", mode="before")
    @classmethod
    def _origin_list(cls, v: Any) -> Any:
        return [_origin(o) for o in text_list(v)]

    @field_validator("log_level", mode="before")
    @classmethod
    def _lower(cls, v: Any) -> Any:
        return v.strip().lower() if isinstance(v, str) else v

    @field_validator("stream_cpus", "http_cpus", "job_cpus")
    @classmethod
    def _cpu_list(cls, v: str | None) -> str | None:
        if v is not None and v.strip():
            parse_cpus(v)  # ValueError → a validation error naming the field
            return v.strip()
        return None

    def resolved_job_cpus(self) -> frozenset[int] | None:
        """``job_cpus``, or when only ``stream_cpus`` is set, the other CPUs this process may
        use (None when that leaves none, or nothing is configured)."""

        if self.job_cpus:
            return parse_cpus(self.job_cpus)
        if not self.stream_cpus or not hasattr(os, "sched_getaffinity"):
            return None
        rest = frozenset(os.sched_getaffinity(0)) - parse_cpus(self.stream_cpus)
        return rest or None

    def resolved_token(self) -> str | None:
        """The configured token (``token`` wins over ``token_file``), or None."""
        if self.token is not None and self.token.get_secret_value():
            return self.token.get_secret_value()
        if self.token_file is not None:
            value = self.token_file.read_text(encoding="utf-8").strip()
            return value or None
        return None


def text_list(value: Any) -> list[str]:
    """A list setting from the environment or from Python: a list as it is, a JSON list
    (``["a", "b"]``), or comma-separated text (``a, b``); empty text is the empty list.

    Raises:
        ValueError: JSON that is not a list of strings (the message shows both accepted forms).
    """
    if isinstance(value, list | tuple):
        return [str(x).strip() for x in value if str(x).strip()]
    if not isinstance(value, str):
        raise ValueError(f"expected {LIST_FORMAT}")
    text = value.strip()
    if text.startswith("["):
        try:
            items = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"invalid JSON list ({exc.msg}); expected {LIST_FORMAT}") from None
        if not isinstance(items, list) or not all(isinstance(x, str) for x in items):
            raise ValueError(f"expected {LIST_FORMAT}")
        return [x.strip() for x in items if x.strip()]
    return [x.strip() for x in text.split(",") if x.strip()]


LIST_FORMAT = 'comma-separated text (a,b) or a JSON list (["a", "b"])'
ORIGIN_FORMAT = "scheme://host[:port] with no path, e.g. http://127.0.0.1:8000, or *"


def _origin(value: str) -> str:
    """A browser origin as the ``Origin`` header spells it (trailing slash dropped)."""
    if value == "*":
        return value
    parts = urlsplit(value.rstrip("/"))
    if (
        parts.scheme not in ("http", "https")
        or not parts.hostname
        or parts.path
        or parts.query
        or parts.fragment
    ):
        raise ValueError(f"'{value[:80]}' is not an origin: expected {ORIGIN_FORMAT}")
    return value.rstrip("/")


class SettingsInvalid(ValueError):
    """A configuration value the service cannot use: the message names each bad variable
    (``CDPR_<NAME>``), the value given and the format expected."""


#: format hints for fields whose type alone does not say it
_HINTS: dict[str, str] = {
    "stream_cpus": "a CPU list: 0, 2-3 or 0,2-3",
    "http_cpus": "a CPU list: 0, 2-3 or 0,2-3",
    "job_cpus": "a CPU list: 0, 2-3 or 0,2-3",
    "cors_origins": f"origins, {LIST_FORMAT}; each {ORIGIN_FORMAT}",
    "stream_origins": f"origins, {LIST_FORMAT}; each {ORIGIN_FORMAT}",
    "dask_scheduler": "a scheduler address, e.g. tcp://10.0.0.5:8786",
    "token": "text (a secret: masked in every log)",
    "opcua_cert_dir": "a directory path; unset: opcua/ beside the database",
}


def _bounds(info: FieldInfo) -> str:
    words = []
    for m in info.metadata:
        for cls, attr, sign in (
            (annotated_types.Ge, "ge", "≥"),
            (annotated_types.Gt, "gt", ">"),
            (annotated_types.Le, "le", "≤"),
            (annotated_types.Lt, "lt", "<"),
        ):
            if isinstance(m, cls):
                words.append(f"{sign} {getattr(m, attr)}")
    return f" ({', '.join(words)})" if words else ""


def expected_format(name: str) -> str:
    """What ``CDPR_<NAME>`` must hold, in words (used by errors and the docs table)."""
    info = Settings.model_fields[name]
    if name in _HINTS:
        return _HINTS[name]
    ann: Any = info.annotation
    optional = False
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        optional = len(args) < len(typing.get_args(ann))
        ann = args[0]
    if typing.get_origin(ann) is Literal:
        text = "one of " + ", ".join(str(a) for a in typing.get_args(ann))
    elif ann is bool:
        text = "true or false (also 1/0, yes/no, on/off)"
    elif ann is int:
        text = "an integer" + _bounds(info)
    elif ann is float:
        text = "a number" + _bounds(info)
    elif ann is Path:
        text = "a file path"
    else:
        text = "text"
    return text + ("; unset: off" if optional else "")


def _default_text(name: str) -> str:
    info = Settings.model_fields[name]
    value = info.get_default(call_default_factory=True)
    if value is None:
        return "unset"
    if isinstance(value, list):
        return "empty" if not value else ",".join(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Path):
        return value.as_posix() if value.is_absolute() else f"./{value.as_posix()}"
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return str(value)


TABLE_START = "<!-- settings table: generated by `python -m service.settings --write "
TABLE_END = "<!-- end of the settings table -->"


def settings_table() -> str:
    """The Markdown table of every setting: variable, default, expected format, meaning."""
    rows = ["| variable | default | format | meaning |", "|---|---|---|---|"]
    for name, info in Settings.model_fields.items():
        meaning = (info.description or "").replace("|", "\\|")
        fmt = expected_format(name).replace("|", "\\|")
        rows.append(
            f"| `{ENV_PREFIX}{name.upper()}` | `{_default_text(name)}` | {fmt} | {meaning} |"
        )
    return "\n".join(rows)


def _bad_value(name: str, overrides: dict[str, Any]) -> str:
    if name in overrides:
        return repr(overrides[name])[:80]
    raw = os.environ.get(f"{ENV_PREFIX}{name.upper()}")
    return repr(raw[:80]) if raw is not None else "(unset)"


def load_settings(**overrides: Any) -> Settings:
    """``Settings(**overrides)`` over the environment, with readable errors.

    Raises:
        SettingsInvalid: one line per bad variable: ``CDPR_PORT='abc': Input should be a valid
            integer (expected: an integer (≥ 0, ≤ 65535))``.
    """
    try:
        return Settings(**overrides)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            name = str(err["loc"][0]) if err.get("loc") else "?"
            msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
            fmt = expected_format(name) if name in Settings.model_fields else "?"
            lines.append(
                f"{ENV_PREFIX}{name.upper()}={_bad_value(name, overrides)}: {msg} (expected: {fmt})"
            )
        raise SettingsInvalid("invalid configuration: " + "; ".join(lines)) from None
    except SettingsError as exc:  # a source could not decode a value at all
        match = re.search(r'field "(\w+)"', str(exc))
        name = match.group(1) if match else "?"
        fmt = expected_format(name) if name in Settings.model_fields else "?"
        raise SettingsInvalid(
            f"invalid configuration: {ENV_PREFIX}{name.upper()}="
            f"{_bad_value(name, overrides)}: cannot be read "
            f"(expected: {fmt})"
        ) from None


def write_table(path: Path) -> bool:
    """Replace the generated table in ``path`` (between its markers); True when it changed."""
    text = path.read_text(encoding="utf-8")
    start = text.index(TABLE_START)
    body_start = text.index("\n", start) + 1
    end = text.index(TABLE_END)
    new = text[:body_start] + settings_table() + "\n" + text[end:]
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'."""
    if host in {"localhost", "localhost.localdomain"}:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


if __name__ == "__main__":  # python -m service.settings [--write docs/service.md]
    if len(sys.argv) == 3 and sys.argv[1] == "--write":
        print("updated" if write_table(Path(sys.argv[2])) else "up to date")
    else:
        print(settings_table())
