"""Robot registry: the built-in presets (read-only) plus versioned user robots in SQLite.

A robot id names a series of versions; an update stores version n+1 (optimistic concurrency:
the caller states the version it replaces). Versions never repeat for an id: the last version
ever issued is kept (``robot_ids``) across a DELETE, so a robot created again under the same id
continues at n+1 and a stale ``If-Match``/``expected_version`` of the deleted robot can never
match it (the ETag is the version), nor can a calibration or job record name the wrong robot.
At most ``MAX_VERSIONS`` versions are stored per id (older ones are deleted unless a calibration
or an estimation session names them). Parsed :class:`Robot` objects are cached per (id,
version), least recently used first out past ``CACHE_SIZE`` entries (a robot rewritten for
months must not grow the server): parsing happens once per version in use, every request
afterwards reuses the frozen object.
"""

from __future__ import annotations

import builtins
import hashlib
import json
import logging
import re
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any

from models.definition import robot_from_dict
from models.errors import DefinitionError
from models.presets import PRESET_NAMES, preset, preset_path
from models.robot import Robot
from service.db import Database, utcnow

log = logging.getLogger("cdpr.registry")
ID_RE = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
CACHE_SIZE = 256  # parsed (id, version) records kept
MAX_VERSIONS = 1000  # stored versions per id; older ones go unless a calibration or session
# names them (disk stays bounded under months of rewrites)


class RegistryError(Exception):
    """Base of registry errors (mapped to HTTP in service/errors.py)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


class RobotNotFound(RegistryError):
    """404."""


class VersionConflict(RegistryError):
    """409: the stated version is not the current one, or the id already exists."""


class ReadOnlyRobot(RegistryError):
    """403: presets cannot be changed."""


@dataclass(frozen=True)
class RobotRecord:
    id: str
    version: int
    robot: Robot
    definition: dict[str, Any]
    created_at: str
    preset: bool
    provenance: dict[str, Any] = field(default_factory=dict)


def _sha256(definition: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()


def _log_warnings(rec: RobotRecord) -> None:
    """Log what the definition check found suspicious (also returned in the response)."""
    if rec.robot.warnings:
        log.warning(
            "robot definition warnings",
            extra={
                "robot_id": rec.id,
                "version": rec.version,
                "warnings": list(rec.robot.warnings),
            },
        )


class Registry:
    def __init__(self, db: Database, max_versions: int = MAX_VERSIONS) -> None:
        self.db = db
        self.max_versions = max_versions
        self._lock = threading.Lock()
        self._cache: OrderedDict[tuple[str, int], RobotRecord] = OrderedDict()
        self._presets: dict[str, RobotRecord] = {}
        for name in PRESET_NAMES:
            robot = preset(name)
            definition = json.loads(preset_path(name).read_text(encoding="utf-8"))
            self._presets[name] = RobotRecord(
                id=name,
                version=robot.version,
                robot=robot,
                definition=definition,
                created_at="1970-01-01T00:00:00.000Z",
                preset=True,
                provenance={
                    "source": "preset",
                    "file": preset_path(name).name,
                    "sha256": _sha256(definition),
                    "note": robot.provenance,
                },
            )

    # -- reads --------------------------------------------------------------------------
    def list(self) -> list[RobotRecord]:
        rows = self.db.query(
            "SELECT r.* FROM robots r "
            "JOIN (SELECT id, MAX(version) AS v FROM robots GROUP BY id) h "
            "ON r.id = h.id AND r.version = h.v ORDER BY r.id"
        )
        out = list(self._presets.values())
        for row in rows:
            try:
                out.append(self._record(row))
            except DefinitionError as exc:  # stored before a bound was added: skip, say so
                log.warning(
                    "stored robot no longer valid",
                    extra={"robot_id": row["id"], "version": row["version"], "error": exc.message},
                )
        return out

    def get(
        self, robot_id: str, version: int | None = None, *, version_field: str = "version"
    ) -> RobotRecord:
        """The robot's newest version, or ``version``; RobotNotFound naming ``robot_id`` for an
        unknown robot, ``version_field`` (the caller's name for the version) for a version
        the robot does not have."""
        if robot_id in self._presets:
            rec = self._presets[robot_id]
            if version is not None and version != rec.version:
                raise RobotNotFound(f"robot '{robot_id}' has no version {version}", version_field)
            return rec
        if version is None:
            rows = self.db.query(
                "SELECT * FROM robots WHERE id = ? ORDER BY version DESC LIMIT 1", (robot_id,)
            )
        else:
            rows = self.db.query(
                "SELECT * FROM robots WHERE id = ? AND version = ?", (robot_id, version)
            )
        if not rows:
            if version is not None and self.db.query(
                "SELECT 1 FROM robots WHERE id = ? LIMIT 1", (robot_id,)
            ):
                raise RobotNotFound(f"robot '{robot_id}' has no version {version}", version_field)
            raise RobotNotFound(f"unknown robot '{robot_id}'", "robot_id")
        return self._record(rows[0])

    def versions(self, robot_id: str) -> builtins.list[RobotRecord]:
        if robot_id in self._presets:
            return [self._presets[robot_id]]
        rows = self.db.query("SELECT * FROM robots WHERE id = ? ORDER BY version", (robot_id,))
        if not rows:
            raise RobotNotFound(f"unknown robot '{robot_id}'", "robot_id")
        return [self._record(row) for row in rows]

    def _record(self, row: Any) -> RobotRecord:
        key = (str(row["id"]), int(row["version"]))
        with self._lock:
            cached = self._cache.get(key)
            if cached is not None:
                self._cache.move_to_end(key)
        if cached is not None:
            return cached
        definition = json.loads(row["definition"])
        robot = replace(robot_from_dict(definition), version=key[1])
        rec = RobotRecord(
            id=key[0],
            version=key[1],
            robot=robot,
            definition=definition,
            created_at=row["created_at"],
            preset=False,
            provenance=json.loads(row["provenance"]),
        )
        with self._lock:
            self._cache[key] = rec
            while len(self._cache) > CACHE_SIZE:
                self._cache.popitem(last=False)
        return rec

    # -- writes -------------------------------------------------------------------------
    def create(
        self, definition: dict[str, Any], robot_id: str | None, provenance: dict[str, Any]
    ) -> RobotRecord:
        robot = robot_from_dict(definition)  # raises DefinitionError (field-named)
        rid = robot_id or robot.name.lower()
        if not ID_RE.match(rid):
            raise RegistryError(f"invalid robot id '{rid}' (expected {ID_RE.pattern})", "id")
        if rid in self._presets:
            raise ReadOnlyRobot(f"'{rid}' is a built-in preset", "id")
        rec = self._store(rid, definition, provenance, expected_version=0)
        _log_warnings(rec)
        return rec

    def update(
        self,
        robot_id: str,
        definition: dict[str, Any],
        expected_version: int | None,
        provenance: dict[str, Any],
    ) -> RobotRecord:
        if robot_id in self._presets:
            raise ReadOnlyRobot(f"'{robot_id}' is a built-in preset and read-only", "robot_id")
        robot_from_dict(definition)
        rec = self._store(robot_id, definition, provenance, expected_version=expected_version)
        _log_warnings(rec)
        return rec

    def _store(
        self,
        rid: str,
        definition: dict[str, Any],
        provenance: dict[str, Any],
        expected_version: int | None,
    ) -> RobotRecord:
        with self.db.transaction() as cur:
            row = cur.execute("SELECT MAX(version) FROM robots WHERE id = ?", (rid,)).fetchone()
            current = int(row[0] or 0)
            issued = cur.execute(
                "SELECT last_version FROM robot_ids WHERE id = ?", (rid,)
            ).fetchone()
            last = max(current, int(issued[0]) if issued else 0)
            if expected_version == 0 and current:
                raise VersionConflict(f"robot '{rid}' already exists (version {current})", "id")
            if (
                expected_version is None
                and current == 0
                or (expected_version not in (None, 0) and current == 0)
            ):
                raise RobotNotFound(f"unknown robot '{rid}'", "robot_id")
            if expected_version not in (None, 0) and expected_version != current:
                raise VersionConflict(
                    f"version conflict: expected {expected_version}, current is {current}",
                    "expected_version",
                )
            version = last + 1
            stored = dict(definition, version=version)
            prov = dict(provenance, sha256=_sha256(stored), previous_version=current or None)
            now = utcnow()
            cur.execute(
                "INSERT INTO robots "
                "(id, version, name, definition, sha256, created_at, provenance) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    rid,
                    version,
                    str(definition.get("name", rid)),
                    json.dumps(stored),
                    prov["sha256"],
                    now,
                    json.dumps(prov),
                ),
            )
            cur.execute(
                "INSERT INTO robot_ids (id, last_version) VALUES (?, ?) "
                "ON CONFLICT (id) DO UPDATE SET last_version = excluded.last_version",
                (rid, version),
            )
            pruned = cur.execute(
                "DELETE FROM robots WHERE id = ? AND version <= ? "
                "AND version NOT IN (SELECT robot_version FROM calibrations WHERE robot_id = ?) "
                "AND version NOT IN (SELECT robot_version FROM estimation_sessions "
                "WHERE robot_id = ?)",
                (rid, version - self.max_versions, rid, rid),
            ).rowcount
        if pruned:
            with self._lock:
                for key in [
                    k for k in self._cache if k[0] == rid and k[1] <= version - self.max_versions
                ]:
                    del self._cache[key]
        return self.get(rid, version)

    def delete(self, robot_id: str, expected_version: int | None = None) -> None:
        if robot_id in self._presets:
            raise ReadOnlyRobot(f"'{robot_id}' is a built-in preset and read-only", "robot_id")
        with self.db.transaction() as cur:
            row = cur.execute(
                "SELECT MAX(version) FROM robots WHERE id = ?", (robot_id,)
            ).fetchone()
            current = int(row[0] or 0)
            if current == 0:
                raise RobotNotFound(f"unknown robot '{robot_id}'", "robot_id")
            if expected_version is not None and expected_version != current:
                raise VersionConflict(
                    f"version conflict: expected {expected_version}, current is {current}",
                    "expected_version",
                )
            cur.execute("DELETE FROM robots WHERE id = ?", (robot_id,))
        with self._lock:
            for key in [k for k in self._cache if k[0] == robot_id]:
                del self._cache[key]
