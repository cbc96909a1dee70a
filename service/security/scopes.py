"""Which scope each route needs: the one rule, used by the middleware, the stream and OpenAPI.

Scopes (a token holds one or more):

====================  ======================================================================
``read``              GET routes and plots (robots, versions, jobs, calibrations, metrics,
                      workspace and experiment-design plots)
``operate``           computations and motion: distribute, /tension/solve, polygons, stiffness,
                      geometry, trajectories, emergency stops, workspace maps and jobs, estimation,
                      calibration experiment design, the control stream and its tickets,
                      cancelling one's own jobs
``configure``         robots (create, update, delete), payloads, calibrations and their
                      application
``admin``             tokens, the audit trail, other callers' jobs
====================  ======================================================================

``admin`` grants every scope; every scope grants ``read``. ``/health`` and ``/ready`` are public.

Anonymous callers (no credentials) get what ``CDPR_ANONYMOUS`` allows once a token exists:
``compute`` (the default, as before named tokens existed: reads and the *stateless*
computations — nothing that stores, starts, streams or configures), ``read``, or ``none``.
Without any token (loopback only) everyone is the local operator with every scope.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from enum import StrEnum


class Scope(StrEnum):
    READ = "read"
    OPERATE = "operate"
    CONFIGURE = "configure"
    ADMIN = "admin"


ALL_SCOPES: frozenset[Scope] = frozenset(Scope)


@dataclass(frozen=True)
class Rule:
    """What a route needs.

    ``scope`` None: public. ``stateless``: computes from its inputs only (stores, starts and
    streams nothing): open to anonymous callers under ``CDPR_ANONYMOUS=compute``.
    ``audited``: recorded in the audit trail with the caller's name. ``expensive``: subject to
    the per-token rate and concurrency limits."""

    scope: Scope | None
    stateless: bool = False
    audited: bool = False
    expensive: bool = False


PUBLIC = Rule(None)
_READ = Rule(Scope.READ)

# (method, path below /api/v1 as a regular expression) -> rule; first match wins.
# Method '*': any method; 'MUT': any method but GET/HEAD/OPTIONS.
_TABLE: tuple[tuple[str, str, Rule], ...] = (
    ("GET", r"/(health|ready)", PUBLIC),
    ("GET", r"/(tokens|audit)(/.*)?", Rule(Scope.ADMIN)),
    ("*", r"/(tokens|audit)(/.*)?", Rule(Scope.ADMIN, audited=True)),
    ("POST", r"/stream-tickets", Rule(Scope.OPERATE, audited=True)),
    ("WEBSOCKET", r"/robots/[^/]+/stream", Rule(Scope.OPERATE, audited=True)),
    # experiment design: computations that plan a calibration (nothing is stored)
    (
        "POST",
        r"/robots/[^/]+/calibration/design/plot",
        Rule(Scope.READ, stateless=True, expensive=True),
    ),
    (
        "POST",
        r"/robots/[^/]+/calibration/(expected-accuracy|design)",
        Rule(Scope.OPERATE, stateless=True, expensive=True),
    ),
    ("POST", r"/robots/[^/]+/calibration.*", Rule(Scope.CONFIGURE, audited=True, expensive=True)),
    ("POST", r"/robots/[^/]+/.*/jobs", Rule(Scope.OPERATE, audited=True, expensive=True)),
    ("POST", r"/robots/[^/]+/workspace/plot", Rule(Scope.READ, stateless=True, expensive=True)),
    (
        "POST",
        r"/robots/[^/]+/workspace(/orientation)?",
        Rule(Scope.OPERATE, stateless=True, expensive=True),
    ),
    (
        "POST",
        r"/robots/[^/]+/trajectories/[^/]+",
        Rule(Scope.OPERATE, stateless=True, expensive=True),
    ),
    ("POST", r"/robots/[^/]+/emergency-stop", Rule(Scope.OPERATE, stateless=True, audited=True)),
    (
        "POST",
        r"/robots/[^/]+/estimation/payload",
        Rule(Scope.OPERATE, stateless=True, expensive=True),
    ),
    ("MUT", r"/robots/[^/]+/(calibrations?|payloads?)(/.*)?", Rule(Scope.CONFIGURE, audited=True)),
    ("MUT", r"/robots/[^/]+/rollback", Rule(Scope.CONFIGURE, audited=True)),
    ("MUT", r"/robots(/[^/]+)?", Rule(Scope.CONFIGURE, audited=True)),
    ("GET", r"/estimation/sessions/[^/]+", Rule(Scope.OPERATE)),  # the owner's (or admin)
    ("POST", r"/estimation/sessions/[^/]+/samples", Rule(Scope.OPERATE)),  # per-cycle data
    ("MUT", r"/estimation/sessions(/.*)?", Rule(Scope.OPERATE, audited=True)),
    ("POST", r"/robots/[^/]+/estimation/sessions", Rule(Scope.OPERATE, audited=True)),
    ("DELETE", r"/jobs/[^/]+", Rule(Scope.OPERATE, audited=True)),
    (
        "POST",
        r"/robots/[^/]+/(distribute|polygon|stiffness|geometry|wrench-matrix|"
        r"cable-lengths|forward-kinematics|clearance)",
        Rule(Scope.OPERATE, stateless=True),
    ),
    ("POST", r"/tension/solve", Rule(Scope.OPERATE, stateless=True)),  # raw problems
    (
        "POST",
        r"/robots/[^/]+/sag-check",
        Rule(Scope.OPERATE, stateless=True, expensive=True),
    ),  # two models per pose
)
_COMPILED = tuple((m, re.compile(p + r"/?"), r) for m, p, r in _TABLE)
_SAFE = ("GET", "HEAD", "OPTIONS")


@functools.lru_cache(maxsize=4096)  # bounded: paths carry ids
def route_rule(method: str, path: str) -> Rule:
    """The rule of ``method`` on ``path`` (below the ``/api/v1`` prefix, template or concrete).

    Unlisted routes: safe methods need ``read``; any other method needs ``operate`` and is
    audited (a new route is never public, and never unrecorded, by omission)."""
    method = method.upper()
    safe = method in _SAFE
    for m, pattern, rule in _COMPILED:
        if (m == method or m == "*" or (m == "MUT" and not safe)) and pattern.fullmatch(path):
            return rule
    if safe:
        return _READ
    return Rule(Scope.OPERATE, audited=True)


def grants(held: frozenset[Scope], needed: Scope | None) -> bool:
    """True when a caller holding ``held`` may use a route that needs ``needed``."""
    if needed is None:
        return True
    if Scope.ADMIN in held or needed in held:
        return True
    return needed is Scope.READ and bool(held)


Anonymous = str  # 'compute' | 'read' | 'none'


def anonymous_allows(policy: Anonymous, rule: Rule) -> bool:
    """May a caller without credentials use a route with ``rule`` (tokens exist)?"""
    if rule.scope is None:
        return True
    if policy == "none":
        return False
    if rule.scope is Scope.READ:
        return True
    return policy == "compute" and rule.stateless


def parse_scopes(values: str | list[str] | tuple[str, ...]) -> frozenset[Scope]:
    """``"read,operate"`` or ``["read", "operate"]`` -> scopes; unknown names raise
    ValueError naming them."""
    items = values.split(",") if isinstance(values, str) else list(values)
    names = [v.strip().lower() for v in items if v.strip()]
    unknown = sorted(set(names) - {s.value for s in Scope})
    if unknown:
        raise ValueError(f"unknown scope(s) {unknown} (one of {sorted(s.value for s in Scope)})")
    if not names:
        raise ValueError("at least one scope is required")
    return frozenset(Scope(n) for n in names)


__all__ = [
    "ALL_SCOPES",
    "PUBLIC",
    "Rule",
    "Scope",
    "anonymous_allows",
    "grants",
    "parse_scopes",
    "route_rule",
]
