"""``cdpr solve``: the tension distribution of a raw problem (no robot definition).

    cdpr solve problem.json|problem.yaml [--method M] [--nu ν] [--sotda-form corners|exact|grid]

The file holds a ``POST /tension/solve`` body (:class:`api_schemas.tension.SolveRequest`):
``W`` (d rows × m cables), ``wrench`` (d,), ``t_min``, ``t_max`` and optionally ``method``,
``nu``, ``stiffness`` ({"probe", "constant", "cable_stiffness", "per_tension"}), ``reference``;
the flags override the file. Prints the JSON answer (status, action, tensions, residual …).
Works against a server or ``--local`` like every other command (service/cli/commands.py).
"""

from __future__ import annotations

import argparse
import json
import typing
from pathlib import Path
from typing import Any

from api_schemas.tension import DistributionMethod
from service.cli.model import ClientFactory, Printer


def read_problem(path: str) -> dict[str, Any]:
    """The request body in a JSON or YAML file (by extension) as a dict."""
    text = Path(path).read_text(encoding="utf-8")
    if path.endswith((".yaml", ".yml")):
        import yaml  # noqa: PLC0415 - optional or heavy, loaded on first use

        data = yaml.safe_load(text)
    else:
        data = json.loads(text)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping with W, wrench, t_min, t_max")
    return data


def add_parser(sub: Any, client: ClientFactory, show: Printer) -> argparse.ArgumentParser:
    """Register ``solve`` on the ``cdpr`` sub-command parser (``client``/``show``: the CLI's
    client factory and printer, handed in so this module does not import the CLI back)."""
    q = sub.add_parser("solve", help="tension distribution of a raw problem (own W, w, bounds)")
    q.add_argument("problem", help="JSON or YAML file with a /tension/solve body")
    methods = typing.get_args(DistributionMethod)
    q.add_argument(
        "--method",
        default=None,
        choices=methods,
        metavar="METHOD",
        help="overrides the file's method; one of: " + ", ".join(methods),
    )
    q.add_argument("--nu", type=float, default=None, help="ν of the intermediate method")
    q.add_argument(
        "--sotda-form",
        dest="sotda_form",
        default=None,
        choices=["corners", "exact", "grid"],
        help="SOTDA form behind intermediate",
    )
    q.set_defaults(fn=lambda args: cmd_solve(args, client, show))
    return q


def cmd_solve(args: argparse.Namespace, client: ClientFactory, show: Printer) -> int:
    body = read_problem(args.problem)
    for key in ("method", "nu", "sotda_form"):
        value = getattr(args, key)
        if value is not None:
            body[key] = value
    with client(args) as c:
        show(c.solve(**body))
    return 0
