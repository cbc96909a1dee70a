"""The model the service holds follows the robot: payload versions, applied calibrations,
rollbacks, version diffs, and the *active model* every answer names.

The robot definition (service/registry.py) is versioned and immutable; this module adds

* **payloads**: per robot id a versioned, immutable history of what the platform carries
  (mass, CoM, inertia; :mod:`models.payload`), set by hand or from an estimate, each version
  with its provenance (who, why, from what). The newest version is the current payload.
* the **active model** of a robot: its newest definition with its current payload folded into
  the platform (:func:`models.payload.with_payload`). REST routes compute with it (through
  :func:`service.deps.get_record`) and say so in the ``X-CDPR-Model`` header; stream replies
  carry its :attr:`ActiveModel.tag` (``rowc@3+p2``: robot version 3, payload version 2;
  ``+p0``: no payload set) and switch to a new tag at a message boundary.
* **apply a calibration**: a new robot version with the identified exit points, refused when
  the calibration did not converge, when exit-point coordinates are poorly determined, or when
  the robot changed since the calibration ran (unless ``force``).
* **rollback**: a new robot (or payload) version equal to an earlier one; history stays.
* **diff** of two robot versions, lengths in millimetres.

Other processes sharing the database (the stream plane) see changes within ``poll_s``: the
active model of a robot is re-read when the newest robot or payload version in the database
moved (one indexed query per robot every ``poll_s`` at most). For robots with open streams a
background thread (:class:`service.stream.model_watch.ModelWatch`) does that query, and
:attr:`ModelState.generation` tells a stream at the cost of one integer comparison per message
that it should look again.

Table (created here, ``CREATE TABLE IF NOT EXISTS``): ``payloads``.
"""

from __future__ import annotations

import copy
import json
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, TypeGuard

import numpy as np

from models.payload import Payload, payload, with_payload
from models.robot import Robot
from service.db import Database, utcnow
from service.registry import Registry, RegistryError, RobotNotFound, RobotRecord, VersionConflict
from service.stream.model_watch import ModelWatch
from solvers.tension import distribute_batch

SCHEMA = (
    """CREATE TABLE IF NOT EXISTS payloads (
        robot_id TEXT NOT NULL,
        version INTEGER NOT NULL,
        mass REAL NOT NULL,
        com TEXT NOT NULL,
        inertia TEXT NOT NULL,
        created_at TEXT NOT NULL,
        provenance TEXT NOT NULL DEFAULT '{}',
        PRIMARY KEY (robot_id, version)
    )""",
)
#: exit-point coordinates named like the calibration's identifiability report (A1x, A3z, …)
_EXIT_POINT_PARAMETER = "A"
#: length-like definition fields reported in millimetres by :func:`definition_diff`
_LENGTH_KEYS = (
    "exit_point",
    "anchor_point",
    "platform_points",
    "dead_length",
    "radius",
    "box",
    "com",
)


def _is_number(value: object) -> TypeGuard[int | float]:
    """An int or float field value (a bool is not a number here)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


class CalibrationRefused(RegistryError):
    """The calibration cannot be applied as it is (422; ``field`` names the override that
    lifts the check, if any)."""


class PayloadRefused(RegistryError):
    """The payload is not one the robot can hold (422)."""


@dataclass(frozen=True)
class PayloadRecord:
    """One stored payload version of a robot."""

    robot_id: str
    version: int
    payload: Payload
    created_at: str
    provenance: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "robot_id": self.robot_id,
            "version": self.version,
            "mass": self.payload.mass,
            "com": self.payload.com.tolist(),
            "inertia": self.payload.inertia.tolist(),
            "created_at": self.created_at,
            "provenance": self.provenance,
        }


@dataclass(frozen=True)
class ActiveModel:
    """A robot version with the payload version it carries: what computes an answer."""

    record: RobotRecord
    payload: PayloadRecord | None
    robot: Robot  # record.robot with the payload folded into the platform

    @property
    def robot_version(self) -> int:
        return self.record.version

    @property
    def payload_version(self) -> int:
        return 0 if self.payload is None else self.payload.version

    @property
    def tag(self) -> str:
        """``<id>@<robot version>+p<payload version>`` (``+p0``: no payload set)."""
        return f"{self.record.id}@{self.record.version}+p{self.payload_version}"


def _payload_row(row: Any) -> PayloadRecord:
    load = payload(float(row["mass"]), json.loads(row["com"]), json.loads(row["inertia"]))
    return PayloadRecord(
        str(row["robot_id"]),
        int(row["version"]),
        load,
        row["created_at"],
        json.loads(row["provenance"]),
    )


def _flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for key in sorted(value):
            yield from _flatten(value[key], f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _flatten(item, f"{prefix}[{i}]")
    else:
        yield prefix, value


def definition_diff(a: dict[str, Any], b: dict[str, Any]) -> list[dict[str, Any]]:
    """What changed from definition ``a`` to ``b``: one entry per leaf that differs, with
    ``from`` / ``to`` and, for numbers, ``delta`` (lengths also ``delta_mm``). The bookkeeping
    fields (version, provenance) are left out."""
    skip = ("version", "provenance")
    fa = {k: v for k, v in _flatten(a) if not k.startswith(skip)}
    fb = {k: v for k, v in _flatten(b) if not k.startswith(skip)}
    out: list[dict[str, Any]] = []
    for key in sorted(set(fa) | set(fb)):
        va, vb = fa.get(key), fb.get(key)
        if va == vb:
            continue
        entry: dict[str, Any] = {"field": key, "from": va, "to": vb}
        if _is_number(va) and _is_number(vb):
            entry["delta"] = float(vb) - float(va)
            if any(part in key for part in _LENGTH_KEYS):
                entry["delta_mm"] = 1e3 * entry["delta"]
        out.append(entry)
    return out


def _holdable_somewhere(robot: Robot, n: int = 6) -> tuple[bool, int]:
    """Can ``robot`` hold its platform statically at some pose? Checks the home pose, the
    reference poses and an n×n×n grid (zero orientation) over the central 80 % of the exit
    points' bounding box; returns (found, poses checked)."""
    A = np.asarray(robot.exit_points, dtype=float)
    lo, hi = A.min(axis=0), A.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.4 * (hi - lo)
    axes = [np.linspace(c - h, c + h, n) for c, h in zip(mid, half)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    poses = [np.asarray(robot.home_pose, dtype=float)]
    poses += [np.r_[p, np.zeros(3)] for p in grid]
    X = np.array(poses)
    method = "barycenter" if robot.redundancy == 2 else "lp_feasibility"
    result = distribute_batch(robot, X, method=method)
    ok = [getattr(s, "value", s) in ("feasible", "degenerate") for s in result.status]
    return any(ok), len(X)


class ModelState:
    """Payload versions and the active model of every robot (module doc).

    Args:
        db: the service database; registry: its robot registry.
        poll_s: how stale the active model may be when another process changed it [s].
    """

    def __init__(self, db: Database, registry: Registry, poll_s: float = 0.05) -> None:
        self.db = db
        self.registry = registry
        self.poll_s = poll_s
        self._lock = threading.Lock()
        self._active: dict[str, tuple[float, ActiveModel]] = {}
        #: bumped whenever an active model may have changed (invalidated here, or found moved
        #: in the database): a stream compares one integer per message (service/stream/endpoint.py)
        self.generation = 0
        #: re-reads the active models of robots with open streams (service/stream/model_watch.py)
        self.watch = ModelWatch(self.active, poll_s)
        with db.transaction() as cur:
            for stmt in SCHEMA:
                cur.execute(stmt)

    # -- payloads --------------------------------------------------------------------------
    def payload_versions(self, robot_id: str) -> list[PayloadRecord]:
        self.registry.get(robot_id)  # 404 for an unknown robot
        rows = self.db.query(
            "SELECT * FROM payloads WHERE robot_id = ? ORDER BY version", (robot_id,)
        )
        return [_payload_row(r) for r in rows]

    def current_payload(self, robot_id: str) -> PayloadRecord | None:
        rows = self.db.query(
            "SELECT * FROM payloads WHERE robot_id = ? ORDER BY version DESC LIMIT 1", (robot_id,)
        )
        return _payload_row(rows[0]) if rows else None

    def get_payload(
        self, robot_id: str, version: int, *, version_field: str = "payload_version"
    ) -> PayloadRecord:
        """Payload ``version`` of the robot; RobotNotFound naming ``version_field`` (the
        caller's name for it) when there is none."""
        rows = self.db.query(
            "SELECT * FROM payloads WHERE robot_id = ? AND version = ?", (robot_id, version)
        )
        if not rows:
            raise RobotNotFound(
                f"robot '{robot_id}' has no payload version {version}", version_field
            )
        return _payload_row(rows[0])

    def set_payload(
        self,
        robot_id: str,
        load: Payload,
        provenance: dict[str, Any],
        expected_version: int | None = None,
    ) -> PayloadRecord:
        """Store ``load`` as the next payload version of ``robot_id`` after checking the robot
        can hold it somewhere (PayloadRefused otherwise); ``expected_version``: the current
        payload version the caller saw (409 when it moved)."""
        rec = self.registry.get(robot_id)
        loaded = with_payload(rec.robot, load)
        found, checked = _holdable_somewhere(loaded)
        if not found:
            raise PayloadRefused(
                f"robot '{robot_id}' cannot hold a {loaded.platform.mass:g} kg platform "
                f"(payload {load.mass:g} kg) statically at any of {checked} poses of its "
                "workspace within its tension limits",
                "mass",
            )
        with self.db.transaction() as cur:
            row = cur.execute(
                "SELECT MAX(version) FROM payloads WHERE robot_id = ?", (robot_id,)
            ).fetchone()
            current = int(row[0] or 0)
            if expected_version is not None and expected_version != current:
                raise VersionConflict(
                    f"payload version conflict: expected {expected_version}, current is {current}",
                    "expected_version",
                )
            version = current + 1
            cur.execute(
                "INSERT INTO payloads (robot_id, version, mass, com, inertia, "
                "created_at, provenance) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    robot_id,
                    version,
                    load.mass,
                    json.dumps(load.com.tolist()),
                    json.dumps(load.inertia.tolist()),
                    utcnow(),
                    json.dumps(dict(provenance, previous_version=current or None)),
                ),
            )
        self.invalidate(robot_id)
        return self.get_payload(robot_id, version)

    def rollback_payload(
        self, robot_id: str, to_version: int, provenance: dict[str, Any]
    ) -> PayloadRecord:
        old = self.get_payload(robot_id, to_version, version_field="to_version")
        return self.set_payload(
            robot_id, old.payload, dict(provenance, source="rollback", rollback_to=to_version)
        )

    # -- robot versions ----------------------------------------------------------------------
    def apply_calibration(
        self,
        robot_id: str,
        calibration: dict[str, Any],
        calibration_id: str,
        calibrated_version: int,
        *,
        allow_not_converged: bool = False,
        allow_poorly_determined: bool = False,
        allow_version_change: bool = False,
        provenance: dict[str, Any],
    ) -> tuple[RobotRecord, list[dict[str, Any]]]:
        """The next robot version with the calibration's exit points; returns it and the diff.

        Each check has its own override, named in the refusal (``field``):
        status 'stationary' / 'max_iterations' -> CalibrationRefused (422) unless
        ``allow_not_converged``; poorly determined exit-point coordinates -> 422 unless
        ``allow_poorly_determined``; the robot has a newer version than the one calibrated ->
        VersionConflict (409) unless ``allow_version_change``. A failed calibration or
        non-finite exit points are refused whatever is allowed. The provenance lists the
        overrides that lifted a refusal (``overrides``)."""
        current = self.registry.get(robot_id)
        status = calibration.get("status")
        exits = np.asarray(calibration["exit_points"], dtype=float)
        if (
            status == "failed"
            or exits.shape != (current.robot.m, 3)
            or not np.all(np.isfinite(exits))
        ):
            raise CalibrationRefused(
                f"the calibration failed or its exit points are not "
                f"({current.robot.m}, 3) finite values",
                "calibration_id",
            )
        used: list[str] = []
        if status != "converged":
            if not allow_not_converged:
                raise CalibrationRefused(
                    f"the calibration did not converge (status '{status}'; residual std "
                    f"{calibration.get('residual_std')} m for a stated encoder noise of "
                    f"{calibration.get('encoder_noise')} m); allow_not_converged=true applies "
                    "it anyway",
                    "allow_not_converged",
                )
            used.append("allow_not_converged")
        poor = [
            p
            for p in calibration.get("poorly_determined", [])
            if str(p).startswith(_EXIT_POINT_PARAMETER)
        ]
        if poor:
            if not allow_poorly_determined:
                raise CalibrationRefused(
                    f"exit-point coordinates poorly determined: {', '.join(poor[:12])}"
                    + (" …" if len(poor) > 12 else "")
                    + "; allow_poorly_determined=true applies it anyway",
                    "allow_poorly_determined",
                )
            used.append("allow_poorly_determined")
        if current.version != calibrated_version:
            if not allow_version_change:
                raise VersionConflict(
                    f"the calibration ran on version {calibrated_version}; robot '{robot_id}' "
                    f"is at version {current.version} (allow_version_change=true applies it "
                    "anyway)",
                    "allow_version_change",
                )
            used.append("allow_version_change")
        definition = copy.deepcopy(current.definition)
        for cable, point in zip(definition["cables"], exits.tolist()):
            cable["exit_point"] = [float(v) for v in point]
        prov = dict(
            provenance,
            source="calibration",
            calibration_id=calibration_id,
            calibration_model=calibration.get("model"),
            residual_rms=calibration.get("residual_rms"),
            residual_max=calibration.get("residual_max"),
            condition_number=calibration.get("condition_number"),
            encoder_noise=calibration.get("encoder_noise"),
            residual_std=calibration.get("residual_std"),
            identifiability="ok" if not poor else "poorly determined: " + ", ".join(poor),
            overrides=used,
        )
        new = self.registry.update(robot_id, definition, current.version, prov)
        self.invalidate(robot_id)
        return new, definition_diff(current.definition, new.definition)

    def rollback_robot(
        self, robot_id: str, to_version: int, provenance: dict[str, Any]
    ) -> RobotRecord:
        current = self.registry.get(robot_id)
        old = self.registry.get(robot_id, to_version, version_field="to_version")
        prov = dict(provenance, source="rollback", rollback_to=to_version)
        new = self.registry.update(robot_id, dict(old.definition), current.version, prov)
        self.invalidate(robot_id)
        return new

    def diff(self, robot_id: str, a: int, b: int) -> list[dict[str, Any]]:
        return definition_diff(
            self.registry.get(robot_id, a, version_field="a").definition,
            self.registry.get(robot_id, b, version_field="b").definition,
        )

    # -- the active model ----------------------------------------------------------------------
    def forget(self, robot_id: str) -> None:
        """Delete the payload history of a deleted robot."""
        with self.db.transaction() as cur:
            cur.execute("DELETE FROM payloads WHERE robot_id = ?", (robot_id,))
        self.invalidate(robot_id)

    def invalidate(self, robot_id: str) -> None:
        with self._lock:
            self._active.pop(robot_id, None)
            self.generation += 1

    def cached(self, robot_id: str) -> ActiveModel | None:
        """The active model of ``robot_id`` when it was read less than ``poll_s`` ago (no
        database access: safe on an event loop); None when :meth:`active` must re-read."""
        hit = self._active.get(robot_id)
        if hit is not None and time.monotonic() - hit[0] < self.poll_s:
            return hit[1]
        return None

    def active(self, robot_id: str) -> ActiveModel:
        """The active model of ``robot_id`` (newest definition + current payload), re-read at
        most every ``poll_s`` (module doc)."""
        now = time.monotonic()
        with self._lock:
            hit = self._active.get(robot_id)
        if hit is not None and now - hit[0] < self.poll_s:
            return hit[1]
        if hit is not None and self._versions(robot_id, hit[1].record.preset) == (
            hit[1].record.version,
            hit[1].payload_version,
        ):
            model = hit[1]  # one small indexed query: nothing moved
        else:
            rec = self.registry.get(robot_id)
            load = self.current_payload(robot_id)
            robot = rec.robot if load is None else with_payload(rec.robot, load.payload)
            model = ActiveModel(rec, load, robot)
        with self._lock:
            self._active[robot_id] = (now, model)
            if hit is not None and model is not hit[1]:  # moved in the database
                self.generation += 1
        return model

    def _versions(self, robot_id: str, preset: bool) -> tuple[int | None, int]:
        """(newest robot version, newest payload version) in the database (robot version of a
        preset: its built-in one; None: the robot is gone)."""
        row = self.db.query(
            "SELECT (SELECT MAX(version) FROM robots WHERE id = ?), "
            "(SELECT MAX(version) FROM payloads WHERE robot_id = ?)",
            (robot_id, robot_id),
        )[0]
        robot_version = self.registry.get(robot_id).version if preset else row[0]
        return (None if robot_version is None else int(robot_version)), int(row[1] or 0)

    def pinned(
        self, robot_id: str, robot_version: int | None, payload_version: int | None
    ) -> ActiveModel:
        """A model pinned to given versions (None: the current one); RobotNotFound (404)
        when a pinned version does not exist."""
        if robot_version is None and payload_version is None:
            return self.active(robot_id)
        rec = self.registry.get(robot_id, robot_version)
        if payload_version is None:
            load = self.current_payload(robot_id)
        elif payload_version == 0:
            load = None
        else:
            load = self.get_payload(robot_id, payload_version)
        robot = rec.robot if load is None else with_payload(rec.robot, load.payload)
        return ActiveModel(rec, load, robot)


__all__ = [
    "ActiveModel",
    "CalibrationRefused",
    "ModelState",
    "PayloadRecord",
    "PayloadRefused",
    "definition_diff",
]
