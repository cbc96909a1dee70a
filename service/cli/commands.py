"""``cdpr`` command line: run the service, or talk to one.

    cdpr serve [--host 127.0.0.1] [--port 8000] [--db ./var/cdpr.sqlite3] [--stream-port P]
               [--realtime] [--opcua [PORT]]
    cdpr robots [list | show ID | create FILE [--id ID] | update ID FILE [--expected-version N]
                 | delete ID]
    cdpr polygon ROBOT [--pose x y z φx φy φz] [--wrench ...] [--nu 0.5] [--t-min N..] [--t-max N..]
    cdpr clearance ROBOT [--pose x y z φx φy φz] [--margin M] [--detail pairs|worst] [--model I|II]
    cdpr distribute ROBOT [--pose ...] [--method M] [--nu ν] [--wrench ...] [--t-min N..]
                    [--t-max N..]   (bounds: one value, or one per cable [N])
                    [--barrier-weights W..] [--stiffness-gain γ] [--penalty ρ]
                    [--wrench-error-threshold E]   (analytic centre, smooth slack)
    cdpr workspace ROBOT [--slice z=1.5] [--grid 20 20 20] [--job] [--plot out.png]
                   [--orientation constant|total|max_tilt [--half-angle 0.3] [--rings 3]
                    [--azimuths 8] [--yaws 0 ..] [--euler φx φy φz]]   (orientation: a job)
                   [--interference [--margin M]]   (the clear and feasible ∧ clear layers)
    cdpr trajectory ROBOT (--to x y z φx φy φz | --reference NAME | --gcode FILE) [--out f.json]
    cdpr estop ROBOT --pose ... --twist ... [--strategy window --window 0.5]
                   [--strategy optimal [--objective distance|time|weighted --time-weight w]]
    cdpr estimate ROBOT --samples samples.json     ({"poses": [...], "tensions": [...]})
    cdpr calibrate ROBOT (--simulate M1 | --data data.json) [--calibration-model M1]
                   [--known-orientations] [--encoder-noise σ] [--apply [--allow-not-converged]
                   [--allow-poorly-determined] [--allow-version-change]]
    cdpr bench [--seconds 5] [--encoding msgpack]
    cdpr solve problem.yaml [--method M] [--nu ν]   (raw W, wrench, bounds: service/cli/solve.py;
                                                     example: examples/data/problem.yaml)
    cdpr tokens (create NAME --scope S ... | list | rotate NAME | revoke NAME)   [--db PATH]

Every client command talks to a running server (``--url``, ``--token``, env CDPR_URL /
CDPR_TOKEN) or, with ``--local``, to an in-process app on a local SQLite file.
Answers are printed as JSON. Errors are one line on stderr (never a traceback), with the exit
code: 1 the server refused (not found, conflict, auth, a failed job); 2 invalid input (checked
locally or 422), a server error (5xx, with its request id), an unreachable server, or any other
failure.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import sys
import tempfile
import typing
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from api_schemas.robots import RobotFileFormat
from api_schemas.tension import DistributionMethod
from cdpr_client import ApiError, CdprClientError, Client, JobFailed, RequestInvalid
from cdpr_client._errors import TransportError
from cdpr_client.benchmark import rest_distribute, stream_round_trips, summarize
from cdpr_devtools import LiveServer
from models.errors import DefinitionError
from service.cli.design import add_parser as add_design_parser
from service.cli.model import add_parsers as add_model_parsers
from service.cli.model import apply_after_calibration
from service.cli.sag import add_parser as add_sag_parser
from service.cli.solve import add_parser as add_solve_parser
from service.cli.tokens import add_parser as add_tokens_parser
from service.realtime import realtime_profile


def _print(obj: BaseModel | dict[str, Any] | list[Any]) -> None:
    if isinstance(obj, BaseModel):
        print(obj.model_dump_json(indent=2, exclude_none=True))
    else:
        print(json.dumps(obj, indent=2))


@contextlib.contextmanager
def _client(args: argparse.Namespace) -> Iterator[Client]:
    if args.local:
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient`")
        from fastapi.testclient import TestClient  # noqa: PLC0415 - optional or heavy, loaded on first use

        from service.app import create_app  # noqa: PLC0415 - loads annotated_types, casadi, fastapi, ... on first use
        from service.settings import load_settings  # noqa: PLC0415 - loads annotated_types, pydantic_settings on first use

        # the in-process server stays quiet (errors reach the user as one line with their
        # request id); CDPR_LOG_LEVEL=error shows its log, traces included, on stderr
        settings = load_settings(
            db_path=Path(args.db), log_level=os.environ.get("CDPR_LOG_LEVEL", "critical")
        )
        with (
            TestClient(create_app(settings), raise_server_exceptions=False) as tc,
            Client(
                "http://testserver", token=settings.resolved_token(), transport=tc._transport
            ) as c,
        ):
            yield c
    else:
        with Client(args.url, token=args.token) as c:
            yield c


class Progress:
    """A job's progress on stderr: a bar redrawn in place (``\\r``) on a terminal; otherwise
    (a file, a pipe, CI) one plain line each time another 10 % is done, and one at the end."""

    WIDTH = 30
    TERMINAL = ("succeeded", "failed", "cancelled")

    def __init__(self, stream: Any = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._decile = -1
        self._ended = False

    def __call__(self, info: Any) -> None:
        eta = f" ETA {info.eta_s:5.1f} s" if info.eta_s is not None else ""
        pct = 100 * float(info.progress)
        end = info.state in self.TERMINAL
        if self.tty:
            done = int(round(info.progress * self.WIDTH))
            self.stream.write(
                f"\r[{'#' * done}{'.' * (self.WIDTH - done)}] {pct:5.1f} % "
                f"{info.state:<9}{eta}   " + ("\n" if end else "")
            )
        else:
            decile = min(10, int(pct // 10))
            if (decile > self._decile or end) and not self._ended:
                self._decile = decile
                self.stream.write(f"{info.state} {pct:.0f} %{eta}\n")
        self._ended = self._ended or end
        self.stream.flush()


def _read_definition(path: str) -> tuple[str, RobotFileFormat]:
    """The definition file's text and format; with obstacle mesh files (``obstacles[k].file``)
    the parsed document as JSON, each mesh read beside the file and inlined as its hull's
    vertices (the server takes vertices, not file names)."""
    text = Path(path).read_text(encoding="utf-8")
    fmt: RobotFileFormat = "yaml" if path.endswith((".yaml", ".yml")) else "json"
    if '"file"' not in text and "file:" not in text:
        return text, fmt
    from models.definition import load_definition_document  # noqa: PLC0415 - loads numpy on first use

    try:
        doc = load_definition_document(path)
    except DefinitionError as exc:
        raise SystemExit(f"{path}: {exc}") from None
    return json.dumps(doc), "json"


def _wrench_kw(args: argparse.Namespace) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    if args.pose is not None:
        kw["pose"] = args.pose
    if args.wrench is not None:
        kw["external_wrench"] = args.wrench
    if getattr(args, "model", None):
        kw["model"] = args.model
    for bound in ("t_min", "t_max"):  # one value for every cable, or one per cable [N]
        value = getattr(args, bound, None)
        if value is not None:
            kw[bound] = value[0] if len(value) == 1 else value
    return kw


# -- commands -------------------------------------------------------------------------------
def cmd_serve(args: argparse.Namespace) -> int:
    from service.server import serve  # noqa: PLC0415 - loads annotated_types, pydantic_settings on first use
    from service.settings import Settings  # noqa: PLC0415 - loads annotated_types, pydantic_settings on first use

    overrides: dict[str, Any] = {}
    if args.host:
        overrides["host"] = args.host
    if args.port:
        overrides["port"] = args.port
    if args.db_set:
        overrides["db_path"] = Path(args.db)
    if args.stream_port is not None:
        overrides["stream_port"] = args.stream_port
    if args.opcua is not None:
        overrides["opcua_port"] = args.opcua
    if args.realtime:  # the profile fills what neither a flag nor a CDPR_* variable set
        port = overrides.get("port") or Settings().port
        for key, value in realtime_profile(int(port)).items():
            if key not in overrides and f"CDPR_{key.upper()}" not in os.environ:
                overrides[key] = value
    return serve(Settings(**overrides))


def cmd_robots(args: argparse.Namespace) -> int:
    with _client(args) as c:
        action = args.action or "list"
        if action == "list":
            _print(c.list_robots())
        elif action == "show":
            _print(c.get_robot(args.id))
        elif action == "create":
            text, fmt = _read_definition(args.file)
            _print(c.create_robot(text=text, format=fmt, robot_id=args.id))
        elif action == "update":
            text, fmt = _read_definition(args.file)
            _print(
                c.update_robot(
                    args.id, text=text, format=fmt, expected_version=args.expected_version
                )
            )
        elif action == "delete":
            _print(c.delete_robot(args.id))
    return 0


def cmd_clearance(args: argparse.Namespace) -> int:
    with _client(args) as c:
        _print(
            c.clearance(
                args.robot,
                None if args.pose is None else [args.pose],
                margin=args.margin,
                model=args.model,
                detail=args.detail,
            )
        )
    return 0


def cmd_polygon(args: argparse.Namespace) -> int:
    with _client(args) as c:
        _print(c.polygon(args.robot, nu=args.nu, **_wrench_kw(args)))
    return 0


def cmd_distribute(args: argparse.Namespace) -> int:
    with _client(args) as c:
        _print(
            c.distribute(
                args.robot,
                method=args.method,
                nu=args.nu,
                **_literature_kw(args),
                **_wrench_kw(args),
            )
        )
    return 0


def _literature_kw(args: argparse.Namespace) -> dict[str, Any]:
    """analytic_centre_weighted / smooth_slack parameters given on the command line."""
    kw = {
        "barrier_weights": args.barrier_weights,
        "stiffness_gain": args.stiffness_gain,
        "penalty": args.penalty,
        "wrench_error_threshold": args.wrench_error_threshold,
    }
    return {k: v for k, v in kw.items() if v is not None}


def _region(args: argparse.Namespace) -> dict[str, Any]:
    if args.slice:
        axis, _, value = args.slice.partition("=")
        region: dict[str, Any] = {
            "kind": "slice",
            "axis": axis or "z",
            "shape": args.shape or [40, 40],
        }
        if value:
            region["value"] = float(value)
        return region
    return {"kind": "grid", "shape": args.grid or [20, 20, 20]}


def cmd_workspace(args: argparse.Namespace) -> int:
    body: dict[str, Any] = {
        "region": _region(args),
        "include_points": False,
        "plot": bool(args.plot),
        "model": args.model,
    }
    if args.remove_cable is not None:
        body["remove_cable"] = args.remove_cable
    if args.interference or args.margin is not None:
        body |= {"interference": True, "interference_margin": args.margin or 0.0}
    with _client(args) as c:
        if args.orientation:
            body |= {
                "kind": args.orientation,
                "half_angle": args.half_angle,
                "rings": args.rings,
                "azimuths": args.azimuths,
                "yaws": args.yaws,
            }
            if args.euler is not None:
                body["orientation"] = args.euler
            job = c.submit_orientation_workspace(args.robot, **body)
            res = c.wait_job(job.id, Progress(), poll=0.1).result
        elif args.job:
            job = c.submit_workspace(args.robot, **body)
            res = c.wait_job(job.id, Progress(), poll=0.1).result
        else:
            res = c.workspace(args.robot, **body).model_dump(mode="json")
        png = res.pop("plot_png_base64", None)
        if args.plot and png:
            Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
            Path(args.plot).write_bytes(base64.b64decode(png))
            res["plot"] = args.plot
        _print({k: v for k, v in res.items() if v is not None})
    return 0


def cmd_trajectory(args: argparse.Namespace) -> int:
    sampling = {
        "period": args.period,
        "model": args.model or "II",
        "include_samples": bool(args.out),
    }
    with _client(args) as c:
        if args.to is not None:
            home = c.get_robot(args.robot).home_pose
            limits = {
                "max_velocity": args.max_velocity,
                "max_acceleration": args.max_acceleration,
                "max_jerk": args.max_jerk,
            }
            res = c.point_to_point(
                args.robot,
                current={"pose": args.pose or home},
                target=args.to,
                limits=limits,
                sampling=sampling,
            )
        else:
            kw: dict[str, Any] = {"sampling": sampling, "timing": args.timing}
            if args.reference:
                kw["reference"] = args.reference
            elif args.gcode:
                kw["gcode"] = Path(args.gcode).read_text(encoding="utf-8")
                kw["limits"] = {
                    "max_velocity": args.max_velocity,
                    "max_acceleration": args.max_acceleration,
                    "max_jerk": args.max_jerk,
                }
            res = c.path_trajectory(args.robot, **kw)
        if args.out:
            Path(args.out).write_text(res.model_dump_json(), encoding="utf-8")
        _print(res.model_copy(update={"samples": None}))
    return 0


def cmd_estop(args: argparse.Namespace) -> int:
    with _client(args) as c:
        state = {"pose": args.pose, "twist": args.twist}
        _print(
            c.emergency_stop(
                args.robot,
                state=state,
                strategy=args.strategy,
                window=args.window,
                max_jerk=args.max_jerk,
                max_acceleration=args.max_acceleration,
                model=args.model or "II",
                stop_objective=args.objective,
                time_weight=args.time_weight,
            )
        )
    return 0


def cmd_estimate(args: argparse.Namespace) -> int:
    data = json.loads(Path(args.samples).read_text(encoding="utf-8"))
    with _client(args) as c:
        _print(c.estimate_payload(args.robot, **data))
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    body: dict[str, Any] = {
        "model": args.model,
        "multistart": args.multistart,
        "known_orientations": args.known_orientations,
    }
    if args.simulate:
        body["simulate"] = {"data_model": args.simulate}
        if args.encoder_noise is not None:
            body["simulate"]["encoder_noise"] = args.encoder_noise
    else:
        body["data"] = json.loads(Path(args.data).read_text(encoding="utf-8"))
        if args.encoder_noise is not None:
            body["data"]["encoder_noise"] = args.encoder_noise
    with _client(args) as c:
        job = c.submit_calibration(args.robot, **body)
        _print(c.wait_job(job.id, Progress(), poll=0.2).result)
        if args.apply:
            apply_after_calibration(
                c,
                args.robot,
                job.id,
                _print,
                allow_not_converged=args.allow_not_converged,
                allow_poorly_determined=args.allow_poorly_determined,
                allow_version_change=args.allow_version_change,
            )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    cycles = int(args.seconds * args.rate)
    if args.local:
        with (
            tempfile.TemporaryDirectory() as tmp,
            LiveServer(Path(tmp) / "b.sqlite3", token="bench") as srv,
        ):
            return _bench(srv.url, "bench", args, cycles)
    return _bench(args.url, args.token, args, cycles)


def _bench(url: str, token: str | None, args: argparse.Namespace, cycles: int) -> int:
    for enc in args.encoding:
        rtt, server = stream_round_trips(
            url,
            token,
            robot=args.robot,
            encoding=enc,
            method=args.method,
            nu=args.nu,
            cycles=cycles,
            rate_hz=args.rate,
        )
        print(summarize(f"stream {enc} {args.method}", rtt, server).line())
    st = rest_distribute(
        url, token, clients=8, seconds=min(args.seconds, 5.0), robot=args.robot, method=args.method
    )
    print(st.line().split("  late")[0] + f"  {st.extra['requests_per_s']:.0f} req/s")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """A closed-loop scenario end to end: simulator + controller, tensions from the service."""

    from simulation.scenarios import demo  # noqa: PLC0415 - loads numba, numpy, scipy on first use

    url = None if args.local else args.url
    report = demo(args.scenario, url=url, token=args.token, duration=args.duration)
    print(json.dumps(report, indent=2, default=str))
    return 0


# -- parser ---------------------------------------------------------------------------------
def _floats(n: int) -> dict[str, Any]:
    return {"type": float, "nargs": n, "default": None}


#: the values of the enum options (the wire types' own closed sets)
METHODS: tuple[str, ...] = typing.get_args(DistributionMethod)
STREAM_METHOD_CHOICES = (
    "pseudo_inverse",
    "closed_form",
    "closed_form_improved",
    "barycenter",
    "sotda_corners",
    "intermediate",
)
DEFAULT_URL = "http://127.0.0.1:8000"
DEFAULT_DB = "./var/cdpr.sqlite3"
OPCUA_PORT = 4840  # the IANA port of opc.tcp


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cdpr",
        description=__doc__.split("\n\n")[0],
        epilog="Environment: CDPR_URL (the server, default http://127.0.0.1:8000), CDPR_TOKEN "
        "(bearer token), CDPR_DB_PATH (--local, serve, tokens); the server's settings "
        "are listed in docs/service.md (Configuration).",
    )
    p.add_argument(
        "--url",
        default=os.environ.get("CDPR_URL", DEFAULT_URL),
        help="the server to talk to (default: CDPR_URL, else %(default)s)",
    )
    p.add_argument(
        "--token",
        default=os.environ.get("CDPR_TOKEN"),
        help="bearer token sent to the server (default: CDPR_TOKEN)",
    )
    p.add_argument(
        "--local",
        action="store_true",
        help="run the command on an in-process app over the --db file (no server)",
    )
    p.add_argument(
        "--db",
        default=None,
        metavar="PATH",
        help="SQLite file of --local, serve and tokens (default: CDPR_DB_PATH, else "
        f"{DEFAULT_DB}); --db PATH and --db=PATH alike",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("serve", help="run the service (uvicorn; presets on SQLite)")
    s.add_argument("--host", default=None, help="default 127.0.0.1 (CDPR_HOST)")
    s.add_argument("--port", type=int, default=None, help="default 8000 (CDPR_PORT)")
    s.add_argument(
        "--stream-port",
        type=int,
        default=None,
        help="also serve the stream from a dedicated process here (CDPR_STREAM_PORT)",
    )
    s.add_argument(
        "--realtime",
        action="store_true",
        help="real-time profile for a 500 Hz loop: stream plane on port+1 and its "
        "own CPU, SCHED_FIFO, no deep CPU idle (docs/service.md, Host tuning)",
    )
    s.add_argument(
        "--opcua",
        type=int,
        nargs="?",
        const=OPCUA_PORT,
        default=None,
        metavar="PORT",
        help=f"also serve OPC UA (opc.tcp) on PORT, default {OPCUA_PORT} "
        "(CDPR_OPCUA_PORT; docs/opcua.md)",
    )
    s.set_defaults(fn=cmd_serve)

    r = sub.add_parser("robots", help="robot registry")
    r.add_argument(
        "action",
        nargs="?",
        choices=["list", "show", "create", "update", "delete"],
        help="what to do (default: list)",
    )
    r.add_argument(
        "args",
        nargs="*",
        metavar="ID|FILE",
        help="show/delete ID; create FILE (JSON or YAML definition); update ID FILE",
    )
    r.add_argument("--id", default=None, help="create: the new robot's id (default: its name)")
    r.add_argument(
        "--expected-version",
        type=int,
        default=None,
        help="update: the version you saw (409 if the robot moved on)",
    )
    r.set_defaults(fn=cmd_robots)

    def robot_cmd(name: str, fn: Any, help_: str) -> argparse.ArgumentParser:
        q = sub.add_parser(name, help=help_)
        q.add_argument("robot", help="robot id (cdpr robots list)")
        q.add_argument(
            "--pose",
            **_floats(6),
            metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
            help="platform pose [m, rad] (default: the robot's home pose)",
        )
        q.add_argument(
            "--model",
            choices=["I", "II"],
            default=None,
            help="geometric model (default: the robot's own: II with pulleys)",
        )
        q.set_defaults(fn=fn)
        return q

    def tension_bounds(q: argparse.ArgumentParser) -> None:
        for flag in ("--t-min", "--t-max"):
            q.add_argument(
                flag,
                type=float,
                nargs="+",
                default=None,
                metavar="N",
                help="tension bound for this call [N]: one value, or one per cable "
                "(default: the robot's)",
            )

    q = robot_cmd("clearance", cmd_clearance, "clearances of cables, platform and obstacles")
    q.add_argument(
        "--margin",
        type=float,
        default=0.0,
        help="interference below this clearance [m] (default %(default)s)",
    )
    q.add_argument(
        "--detail",
        default="pairs",
        choices=["pairs", "worst"],
        help="every pair's clearance, or the smallest only (default %(default)s)",
    )
    q = robot_cmd("polygon", cmd_polygon, "feasible polygon, barycenter, SO and IS")
    q.add_argument(
        "--wrench",
        **_floats(6),
        metavar=("FX", "FY", "FZ", "MX", "MY", "MZ"),
        help="external wrench [N, N·m]",
    )
    q.add_argument("--nu", type=float, default=0.5, help="ν of IS = BM + ν (SO − BM), [0, 1)")
    tension_bounds(q)
    q = robot_cmd("distribute", cmd_distribute, "tension distribution")
    q.add_argument(
        "--wrench",
        **_floats(6),
        metavar=("FX", "FY", "FZ", "MX", "MY", "MZ"),
        help="external wrench [N, N·m]",
    )
    tension_bounds(q)
    q.add_argument(
        "--method",
        default="barycenter",
        choices=METHODS,
        metavar="METHOD",
        help="one of: " + ", ".join(METHODS) + " (default: %(default)s)",
    )
    q.add_argument("--nu", type=float, default=0.0, help="ν of the intermediate method, [0, 1)")
    q.add_argument(
        "--barrier-weights",
        type=float,
        nargs="+",
        default=None,
        metavar="W",
        help="analytic_centre_weighted / smooth_slack: one barrier weight per cable",
    )
    q.add_argument(
        "--stiffness-gain",
        type=float,
        default=None,
        metavar="γ",
        help="analytic_centre_weighted: more pretension on the stiff cables",
    )
    q.add_argument(
        "--penalty",
        type=float,
        default=None,
        metavar="ρ",
        help="smooth_slack: penalty on the wrench error (default 1e14)",
    )
    q.add_argument(
        "--wrench-error-threshold",
        type=float,
        default=None,
        metavar="E",
        help="smooth_slack: continue up to this wrench error [N, N·m], else stop",
    )
    q = robot_cmd("workspace", cmd_workspace, "wrench-feasible workspace map")
    q.add_argument("--slice", default=None, help="e.g. z=1.5175 (default: a 3-D grid)")
    q.add_argument(
        "--shape",
        type=int,
        nargs=2,
        default=None,
        metavar=("N1", "N2"),
        help="points of a --slice along its two axes (default 40 40)",
    )
    q.add_argument(
        "--grid",
        type=int,
        nargs=3,
        default=None,
        metavar=("NX", "NY", "NZ"),
        help="points of the 3-D grid (default 20 20 20)",
    )
    q.add_argument("--remove-cable", type=int, default=None, help="0-based cable index")
    q.add_argument("--job", action="store_true", help="run as a job with a progress bar")
    q.add_argument("--plot", default=None, help="write a PNG")
    q.add_argument(
        "--orientation",
        default=None,
        choices=["constant", "total", "max_tilt"],
        help="orientation workspace (a job): constant (--euler), total or max_tilt "
        "over a cone of tilts",
    )
    q.add_argument("--half-angle", type=float, default=0.3, help="cone half-angle [rad]")
    q.add_argument("--rings", type=int, default=3, help="tilt levels above 0")
    q.add_argument("--azimuths", type=int, default=8, help="tilt directions per ring")
    q.add_argument("--yaws", type=float, nargs="+", default=[0.0], help="yaw angles [rad]")
    q.add_argument("--euler", **_floats(3), help="the orientation of --orientation constant [rad]")
    q.add_argument(
        "--interference",
        action="store_true",
        help="add the clearance layers: clear (no clearance of cables, platform and obstacles "
        "below --margin) and feasible and clear, with their fractions; the PNG of a slice "
        "shows the three layers with the obstacles hatched",
    )
    q.add_argument(
        "--margin",
        type=float,
        default=None,
        metavar="M",
        help="clearance margin [m] of --interference (default 0; implies --interference)",
    )
    q = robot_cmd("trajectory", cmd_trajectory, "jerk-limited trajectory")
    q.add_argument(
        "--to",
        **_floats(6),
        metavar=("X", "Y", "Z", "RX", "RY", "RZ"),
        help="point-to-point target pose [m, rad]",
    )
    q.add_argument(
        "--reference",
        default=None,
        choices=["romp_pick_and_place", "romp_pick_and_place_one_way", "rowc_line"],
        help="a reference path of the thesis",
    )
    q.add_argument("--gcode", default=None, metavar="FILE", help="a G-code path (G0/G1/G2/G3)")
    q.add_argument(
        "--timing",
        default="ruckig",
        choices=["ruckig", "time_optimal"],
        help="a path's time scaling: ruckig (jerk-limited) or time_optimal (the "
        "fastest with feasible tensions at every node; default %(default)s)",
    )
    q.add_argument("--period", type=float, default=0.002, help="sampling period [s]")
    q.add_argument("--max-velocity", type=float, default=0.1, help="[m/s] (default %(default)s)")
    q.add_argument(
        "--max-acceleration", type=float, default=0.2, help="[m/s²] (default %(default)s)"
    )
    q.add_argument("--max-jerk", type=float, default=1.0, help="[m/s³] (default %(default)s)")
    q.add_argument("--out", default=None, help="write the sampled trajectory (JSON)")
    q = robot_cmd("estop", cmd_estop, "emergency-stop plan")
    q.add_argument(
        "--twist",
        **_floats(6),
        metavar=("VX", "VY", "VZ", "WX", "WY", "WZ"),
        help="current twist [m/s, rad/s] (required, with --pose)",
    )
    q.add_argument(
        "--strategy",
        default="time_optimal",
        choices=["time_optimal", "window", "immediate", "shortest_feasible", "optimal"],
        help="how to stop (default: %(default)s)",
    )
    q.add_argument(
        "--objective",
        default="distance",
        choices=["distance", "time", "weighted"],
        help="--strategy optimal: what the optimal-control stop minimises",
    )
    q.add_argument(
        "--time-weight",
        dest="time_weight",
        type=float,
        default=0.5,
        help="--objective weighted: w in (1 − w) d/d_ref + w T/T_ref",
    )
    q.add_argument(
        "--window", type=float, default=None, help="stop duration of --strategy window [s]"
    )
    q.add_argument("--max-jerk", type=float, default=10.0, help="[m/s³] (default %(default)s)")
    q.add_argument(
        "--max-acceleration", type=float, default=10.0, help="[m/s²] (default %(default)s)"
    )
    q = robot_cmd("estimate", cmd_estimate, "payload mass and CoM from samples")
    q.add_argument("--samples", required=True, help='JSON {"poses": [...], "tensions": [...]}')
    q = robot_cmd("calibrate", cmd_calibrate, "self-calibration job")
    q.add_argument(
        "--simulate",
        choices=["M1", "M2", "M3"],
        default=None,
        help="calibrate on the thesis experiment simulated with this data model",
    )
    q.add_argument(
        "--data",
        default=None,
        metavar="FILE",
        help="measurements, a JSON object: delta_lengths (n × m encoder length "
        "changes from pose 1 [m]), pose_guesses (n × 6), initial_lengths_guess "
        "(m) [m], optional exit_points_guess (m × 3) [m] and tensions (n × m) "
        "[N] (M3); example: examples/data/calibration.json",
    )
    q.add_argument(
        "--calibration-model",
        dest="model_cal",
        default=None,
        choices=["M1", "M2", "M3"],
        help="M1 point exits, M2 swivel pulleys, M3 pulleys + elasticity (default M1)",
    )
    q.add_argument("--multistart", type=int, default=1, help="solver starts (default 1)")
    q.add_argument(
        "--known-orientations",
        action="store_true",
        help="the pose orientations of --data are measured (levelled platform, "
        "inclinometer): hold them, estimate positions only",
    )
    q.add_argument(
        "--apply",
        action="store_true",
        help="apply the result as the next robot version (service/cli/model.py)",
    )
    q.add_argument(
        "--encoder-noise",
        dest="encoder_noise",
        type=float,
        default=None,
        help="std of the encoder noise on the data's Δl [m] (the verdict uses it)",
    )
    q.add_argument(
        "--allow-not-converged",
        action="store_true",
        help="--apply a stationary / max_iterations result",
    )
    q.add_argument(
        "--allow-poorly-determined",
        action="store_true",
        help="--apply although exit-point coordinates are poorly determined",
    )
    q.add_argument(
        "--allow-version-change",
        action="store_true",
        help="--apply although the robot changed since the calibration",
    )

    d = sub.add_parser("demo", help="closed-loop scenario against the server (or --local)")
    d.add_argument(
        "--scenario",
        default="rowc_jet",
        choices=["rowc_jet", "romp_pc2", "estop"],
        help="closed-loop scenario (default: %(default)s)",
    )
    d.add_argument("--duration", type=float, default=None, help="simulated seconds")
    d.set_defaults(fn=cmd_demo)

    b = sub.add_parser("bench", help="stream round trips and REST throughput")
    b.add_argument("--robot", default="rowc", help="robot id (default %(default)s)")
    b.add_argument("--seconds", type=float, default=5.0, help="per encoding [s]")
    b.add_argument("--rate", type=float, default=500.0, help="stream rate [Hz]")
    b.add_argument(
        "--encoding",
        nargs="+",
        default=["msgpack", "json"],
        choices=["json", "msgpack"],
        help="stream encodings to measure",
    )
    b.add_argument(
        "--method",
        default="intermediate",
        choices=STREAM_METHOD_CHOICES,
        help="stream method (default %(default)s)",
    )
    b.add_argument("--nu", type=float, default=0.5, help="ν of the intermediate method")
    b.set_defaults(fn=cmd_bench)

    add_tokens_parser(sub)  # cdpr tokens create|list|rotate|revoke (service/cli/tokens.py)

    add_design_parser(sub, _client, _print)  # cdpr design (service/cli/design.py)
    add_model_parsers(sub, _client, _print)  # cdpr model / payload (service/cli/model.py)

    add_solve_parser(sub, _client, _print)  # cdpr solve (service/cli/solve.py)

    add_sag_parser(sub, _client, _print)  # cdpr sag (service/cli/sag.py)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(raw)
    args.db_set = args.db is not None  # given as --db PATH or --db=PATH
    if args.db is None:
        args.db = os.environ.get("CDPR_DB_PATH", DEFAULT_DB)
    if args.command == "robots":
        rest = list(args.args)
        args.file = None
        if args.action in ("show", "delete", "update") and rest:
            args.id = rest.pop(0)
        if args.action in ("create", "update") and rest:
            args.file = rest.pop(0)
        if args.action in ("show", "delete", "update") and not args.id:
            parser.error(f"robots {args.action} needs an id")
        if args.action in ("create", "update") and not args.file:
            parser.error(f"robots {args.action} needs a definition file")
    if args.command == "calibrate":
        args.model = args.model_cal or "M1"
        if not (args.simulate or args.data):
            parser.error("calibrate needs --simulate MODEL or --data FILE")
    if args.command == "estop" and (args.pose is None or args.twist is None):
        parser.error("estop needs --pose and --twist")
    if args.command == "trajectory" and not (args.to or args.reference or args.gcode):
        parser.error("trajectory needs --to, --reference or --gcode")
    try:
        return int(args.fn(args))
    except Exception as exc:  # one line on stderr, never a traceback
        message, code = error_line(exc, args.url)
        print(f"error: {message}", file=sys.stderr)
        return code


def error_line(exc: BaseException, url: str) -> tuple[str, int]:
    """(one-line message, exit code) for an error of a command (see the module docstring)."""
    from pydantic import ValidationError  # noqa: PLC0415 - optional or heavy, loaded on first use

    from service.settings import SettingsInvalid  # noqa: PLC0415 - loads annotated_types, pydantic_settings on first use

    if isinstance(exc, SettingsInvalid):
        return str(exc), 2
    if isinstance(exc, RequestInvalid):  # the client's wire-model check
        return str(exc), 2
    if isinstance(exc, ValidationError):
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err.get("loc", ())) or "input"
        return f"invalid input: {where}: {err.get('msg', 'invalid')}", 2
    if isinstance(exc, ApiError):
        return str(exc), 2 if exc.status == 422 or exc.status >= 500 else 1
    if isinstance(exc, JobFailed):
        return str(exc), 1
    if isinstance(exc, TransportError):
        return f"cannot reach {url}: {exc}", 2
    if isinstance(exc, CdprClientError):
        return str(exc), 1
    if isinstance(exc, OSError):
        return f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), 2
    first = str(exc).splitlines()[0][:200] if str(exc) else ""
    return f"{type(exc).__name__}: {first}".rstrip(": "), 2


if __name__ == "__main__":
    sys.exit(main())
