"""``cdpr model`` and ``cdpr payload``: the model lifecycle from the command line.

    cdpr model ROBOT                                  the active model (versions, total mass)
    cdpr model ROBOT diff A B                         what changed between robot versions (mm)
    cdpr model ROBOT rollback N [--reason R]          a new version equal to version N
    cdpr payload ROBOT show | versions
    cdpr payload ROBOT set --mass M [--com x y z] [--reason R]
    cdpr payload ROBOT set --estimate-mass M --estimate-com x y z [--reason R]
    cdpr payload ROBOT rollback N [--reason R]
    cdpr calibrate ROBOT … --apply [--allow-not-converged] [--allow-poorly-determined]
        [--allow-version-change]                      (service/cli/commands.py) apply the result

The commands use the ``cdpr`` client of service/cli/commands.py (``--url``/``--token`` or
``--local``), handed in by :func:`add_parsers` so this module does not import the CLI module back.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

from cdpr_client import Client

ClientFactory = Callable[[argparse.Namespace], AbstractContextManager[Client]]
Printer = Callable[[Any], None]


def add_parsers(sub: Any, client: ClientFactory, show: Printer) -> None:
    """Register ``model`` and ``payload`` on the ``cdpr`` sub-command parser."""
    m = sub.add_parser("model", help="the active model, version diffs, rollbacks")
    m.add_argument("robot", help="robot id")
    m.add_argument(
        "action",
        nargs="?",
        default="show",
        choices=["show", "diff", "rollback"],
        help="show the active model (default), diff two versions, roll back",
    )
    m.add_argument("versions", nargs="*", type=int, help="diff: A B; rollback: N")
    m.add_argument("--reason", default="", help="why (kept in the history)")
    m.set_defaults(fn=lambda args: cmd_model(args, client, show))
    p = sub.add_parser("payload", help="the payload the platform carries (versioned)")
    p.add_argument("robot", help="robot id")
    p.add_argument(
        "action",
        choices=["show", "versions", "set", "rollback"],
        help="show the current payload, list versions, set the next, roll back",
    )
    p.add_argument("to_version", nargs="?", type=int, default=None, help="rollback: N")
    p.add_argument("--mass", type=float, default=None, help="payload mass [kg]")
    p.add_argument("--com", type=float, nargs=3, default=None, help="payload CoM in F_p [m]")
    p.add_argument(
        "--estimate-mass",
        type=float,
        default=None,
        help="estimated total mass [kg] (platform + payload)",
    )
    p.add_argument(
        "--estimate-com", type=float, nargs=3, default=None, help="estimated total CoM in F_p [m]"
    )
    p.add_argument("--reason", default="", help="why (kept in the history)")
    p.set_defaults(fn=lambda args: cmd_payload(args, client, show))


def cmd_model(args: argparse.Namespace, client: ClientFactory, show: Printer) -> int:
    with client(args) as c:
        if args.action == "show":
            show(c.model(args.robot))
        elif args.action == "diff":
            if len(args.versions) != 2:
                raise ValueError("diff needs two versions: A B")
            show(c.version_diff(args.robot, *args.versions))
        else:
            if len(args.versions) != 1:
                raise ValueError("rollback needs one version: N")
            show(c.rollback(args.robot, args.versions[0], args.reason))
    return 0


def cmd_payload(args: argparse.Namespace, client: ClientFactory, show: Printer) -> int:
    with client(args) as c:
        if args.action == "show":
            show(c.model(args.robot))
        elif args.action == "versions":
            show(c.payload_versions(args.robot))
        elif args.action == "rollback":
            if args.to_version is None:
                raise ValueError("rollback needs a payload version: N")
            show(c.rollback_payload(args.robot, args.to_version, args.reason))
        elif args.estimate_mass is not None:
            show(
                c.set_payload(
                    args.robot,
                    reason=args.reason,
                    estimate={
                        "mass": args.estimate_mass,
                        "com": args.estimate_com or [0.0, 0.0, 0.0],
                    },
                )
            )
        else:
            if args.mass is None:
                raise ValueError("set needs --mass or --estimate-mass")
            show(c.set_payload(args.robot, mass=args.mass, com=args.com, reason=args.reason))
    return 0


def apply_after_calibration(
    c: Client,
    robot_id: str,
    job_id: str,
    show: Printer,
    *,
    allow_not_converged: bool = False,
    allow_poorly_determined: bool = False,
    allow_version_change: bool = False,
) -> None:
    """``cdpr calibrate … --apply``: apply the calibration the job stored (each ``allow_*``
    lifts one named check of the service)."""
    for cal in c.calibrations(robot_id).calibrations:
        if cal.job_id == job_id:
            show(
                c.apply_calibration(
                    robot_id,
                    cal.id,
                    allow_not_converged=allow_not_converged,
                    allow_poorly_determined=allow_poorly_determined,
                    allow_version_change=allow_version_change,
                    reason=f"cdpr calibrate --apply (job {job_id})",
                )
            )
            return
    raise ValueError(f"the calibration of job {job_id} was not stored")


__all__ = ["add_parsers", "apply_after_calibration", "cmd_model", "cmd_payload"]
