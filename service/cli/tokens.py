"""``cdpr tokens``: named, scoped API tokens, managed on the server's database.

    cdpr tokens create NAME --scope read [--scope operate ...]   (prints the token once)
    cdpr tokens list [--active]
    cdpr tokens rotate NAME                                       (prints the new token once)
    cdpr tokens revoke NAME

Runs on the server host against its SQLite file (``--db``, env ``CDPR_DB_PATH``), so the first
admin token can be made before any exists. A running server picks the change up within half a
second without a restart (service/security/tokens.py); revoked or rotated tokens' streams are
closed.
The same operations are offered over HTTP to ``admin`` tokens (``/api/v1/tokens``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from service.db import Database
from service.security.tokens import TokenError, TokenStore


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``tokens`` on the ``cdpr`` sub-command parser."""
    t = sub.add_parser("tokens", help="named, scoped API tokens (on the server's database)")
    t.add_argument(
        "action",
        choices=["create", "list", "rotate", "revoke"],
        help="what to do with named tokens",
    )
    t.add_argument(
        "name", nargs="?", default=None, help="the token's name (create, rotate, revoke)"
    )
    t.add_argument(
        "--scope",
        action="append",
        dest="scopes",
        default=None,
        choices=["read", "operate", "configure", "admin"],
        help="repeat for several scopes (create)",
    )
    t.add_argument("--active", action="store_true", help="list only active tokens")
    t.set_defaults(fn=cmd_tokens)
    return t


def cmd_tokens(args: argparse.Namespace) -> int:

    if args.action != "list" and not args.name:
        print(f"error: tokens {args.action} needs a NAME", file=sys.stderr)
        return 2
    if args.action == "create" and not args.scopes:
        print("error: tokens create needs at least one --scope", file=sys.stderr)
        return 2
    db = Database(Path(args.db))
    try:
        store = TokenStore(db, None, poll_s=None)
        try:
            out: Any
            if args.action == "list":
                out = [_public(t) for t in store.list(include_revoked=not args.active)]
            elif args.action == "create":
                info, token = store.create(args.name, args.scopes, created_by="cli")
                out = {**_public(info), "token": token}
            elif args.action == "rotate":
                info, token = store.rotate(args.name)
                out = {**_public(info), "token": token}
            else:
                out = _public(store.revoke(args.name))
        except TokenError as exc:
            print(f"error: {exc.message}", file=sys.stderr)
            return 1
    finally:
        db.close()
    print(json.dumps(out, indent=2))
    if isinstance(out, dict) and "token" in out:
        print("store this token now: it is not shown again", file=sys.stderr)
    return 0


def _public(info: Any) -> dict[str, Any]:
    d = asdict(info)
    d["scopes"] = list(d["scopes"])
    d["active"] = info.active
    d.pop("secret_version", None)
    return dict(d)
