"""``cdpr sag``: is sag negligible on a robot with catenary cables?

    cdpr sag ROBOT --point X Y Z [--point X Y Z ...] [--points poses.json]
                   [--tension-tolerance 0.01] [--length-tolerance 0.001] [--method M]

Prints the JSON answer of ``POST /robots/{id}/sag-check``: the straight model against the
catenary at the given positions (zero orientation) or poses (``poses.json``: a list of (N, 3)
or (N, 6) rows, or {"points": [...]}), the worst relative tension error and unstrained-length
error [m], and the verdict against the tolerances. Exit code 0 whatever the verdict; read
``negligible``. Works against a server or ``--local`` like every other command
(service/cli/commands.py).
"""

from __future__ import annotations

import argparse
import json
import typing
from pathlib import Path
from typing import Any

from api_schemas.kinematics import SagCheckResponse
from api_schemas.tension import DistributionMethod
from service.cli.model import ClientFactory, Printer


def add_parser(sub: Any, client: ClientFactory, show: Printer) -> argparse.ArgumentParser:
    """Register ``sag`` on the ``cdpr`` sub-command parser (``client``/``show``: the CLI's
    client factory and printer, handed in so this module does not import the CLI back)."""
    q = sub.add_parser(
        "sag", help="is sag negligible? the straight model against the catenary over positions"
    )
    q.add_argument("robot", help="robot id (a robot with cable_model: catenary)")
    q.add_argument(
        "--point",
        type=float,
        nargs=3,
        action="append",
        default=None,
        metavar=("X", "Y", "Z"),
        help="a platform position [m] (repeatable)",
    )
    q.add_argument("--points", default=None, help="JSON file with (N, 3) or (N, 6) rows")
    q.add_argument(
        "--tension-tolerance",
        type=float,
        default=0.01,
        help="relative tension tolerance (default %(default)s)",
    )
    q.add_argument(
        "--length-tolerance",
        type=float,
        default=1e-3,
        help="unstrained-length tolerance [m] (default %(default)s)",
    )
    methods = typing.get_args(DistributionMethod)
    q.add_argument(
        "--method",
        default="barycenter",
        choices=methods,
        metavar="METHOD",
        help="distribution method of both models (default %(default)s)",
    )
    q.set_defaults(fn=lambda args: cmd_sag(args, client, show))
    return q


def cmd_sag(args: argparse.Namespace, client: ClientFactory, show: Printer) -> int:
    points: list[Any] = [list(p) for p in args.point or []]
    if args.points is not None:
        raw = json.loads(Path(args.points).read_text(encoding="utf-8"))
        points += raw["points"] if isinstance(raw, dict) else raw
    if not points:
        raise ValueError("sag needs --point X Y Z or --points FILE")
    body = {
        "points": points,
        "tension_tolerance": args.tension_tolerance,
        "length_tolerance": args.length_tolerance,
        "method": args.method,
    }
    with client(args) as c:
        show(c.request("POST", f"/robots/{args.robot}/sag-check", SagCheckResponse, body))
    return 0


__all__ = ["add_parser", "cmd_sag"]
