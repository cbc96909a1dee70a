"""``cdpr design``: calibration experiment design before the experiment.

    cdpr design ROBOT --poses 25 [--noise 1e-4] [--criterion D|E] [--tilt 0.15 0.3 0.5] [--grid 6]
                      [--model M1] [--known-orientations] [--mass KG] [--plot design.png]
    cdpr design ROBOT --target-std 0.002 [--max-poses 60] ...
    cdpr design ROBOT --accuracy-of poses.json [--noise 1e-4] ...   (expected accuracy only)

Prints the JSON answer of ``/robots/{id}/calibration/design`` (designed poses, expected std of
every parameter) or ``/calibration/expected-accuracy`` (``poses.json``: a list of (n, 6) poses
or {"poses": [...]}); ``--plot`` writes the PNG of ``/calibration/design/plot``. Works against
a server or ``--local`` like every other command (service/cli/commands.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from api_schemas.experiment_design import DesignResponse, ExpectedAccuracyOut
from service.cli.model import ClientFactory, Printer


def add_parser(sub: Any, client: ClientFactory, show: Printer) -> argparse.ArgumentParser:
    """Register ``design`` on the ``cdpr`` sub-command parser (``client``/``show``: the CLI's
    client factory and printer, handed in so this module does not import the CLI back)."""
    d = sub.add_parser(
        "design", help="calibration experiment design (expected accuracy, pose-set designer)"
    )
    d.add_argument("robot", help="robot id")
    d.add_argument(
        "--poses", type=int, default=None, dest="n_poses", help="number of poses to design"
    )
    d.add_argument(
        "--target-std", type=float, default=None, help="target largest exit-point std [m]"
    )
    d.add_argument(
        "--max-poses",
        type=int,
        default=60,
        help="largest design tried for --target-std (default %(default)s)",
    )
    d.add_argument("--noise", type=float, default=1e-4, help="encoder noise std [m]")
    d.add_argument(
        "--criterion",
        choices=["D", "E"],
        default="D",
        help="optimality criterion: D (determinant) or E (smallest eigenvalue)",
    )
    d.add_argument(
        "--model",
        dest="cal_model",
        choices=["M1", "M2", "M3"],
        default="M1",
        help="calibration model (default %(default)s)",
    )
    d.add_argument(
        "--known-orientations",
        action="store_true",
        help="the pose orientations are measured (levelled platform, inclinometer)",
    )
    d.add_argument("--mass", type=float, default=None, help="platform + load [kg]")
    d.add_argument(
        "--tilt",
        type=float,
        nargs="+",
        default=[0.15, 0.3, 0.5],
        help="candidate tilt magnitudes [rad]",
    )
    d.add_argument("--grid", type=int, default=6, help="candidate positions per axis")
    d.add_argument(
        "--accuracy-of",
        default=None,
        help="JSON file with poses: print their expected accuracy instead",
    )
    d.add_argument("--plot", default=None, help="write the design as a PNG")
    d.set_defaults(fn=lambda args: cmd_design(args, client, show))
    return d


def _common(args: argparse.Namespace) -> dict[str, Any]:
    body: dict[str, Any] = {
        "encoder_noise": args.noise,
        "model": args.cal_model,
        "known_orientations": bool(args.known_orientations),
    }
    if args.mass is not None:
        body["mass"] = args.mass
    return body


def cmd_design(args: argparse.Namespace, _client: ClientFactory, _print: Printer) -> int:
    base = f"/robots/{args.robot}/calibration"
    if args.accuracy_of is not None:
        raw = json.loads(Path(args.accuracy_of).read_text(encoding="utf-8"))
        poses = raw["poses"] if isinstance(raw, dict) else raw
        with _client(args) as c:
            _print(
                c.request(
                    "POST",
                    f"{base}/expected-accuracy",
                    ExpectedAccuracyOut,
                    {**_common(args), "poses": poses},
                )
            )
        return 0
    if args.n_poses is None and args.target_std is None:
        raise ValueError("design needs --poses N, --target-std M or --accuracy-of FILE")
    body = {
        **_common(args),
        "criterion": args.criterion,
        "max_poses": args.max_poses,
        "grid": args.grid,
        "tilt": args.tilt,
    }
    if args.n_poses is not None:
        body["n_poses"] = args.n_poses
    if args.target_std is not None:
        body["target_std"] = args.target_std
    with _client(args) as c:
        out = c.request("POST", f"{base}/design", DesignResponse, body, idempotent=True)
        if args.plot:
            png = c.post_bytes(f"{base}/design/plot", body)
            path = Path(args.plot)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(png)
        _print(out)
    return 0
