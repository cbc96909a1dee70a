"""The Dask cluster behind the job runner: every worker must run this very project.

A fanned-out job ships module-level functions and data classes by reference; a worker with
another version would compute another map (or fail to unpickle). So the server compares, on every
worker, the package version and a fingerprint of the source (SHA-256 over the ``.py`` files of
the four project packages) with its own, via ``client.run``, before it submits a job, and refuses
with a message naming the workers that differ; ``/ready`` reports the same.
"""

from __future__ import annotations

import hashlib
import platform
import threading
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import service

PACKAGES = ("models", "solvers", "api_schemas", "service")


@cache
def source_fingerprint() -> str:
    """SHA-256 (hex, 16 digits) over the relative paths and bytes of the project's ``.py`` files."""
    root = Path(service.__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def identity() -> dict[str, str]:
    """What a process runs: package version, source fingerprint, Python version."""
    return {
        "version": service.__version__,
        "source": source_fingerprint(),
        "python": platform.python_version(),
    }


def _describe(who: dict[str, str]) -> str:
    return f"cdpr-service {who.get('version')} (source {who.get('source')})"


CHECK_TIMEOUT_S = 10.0  # [s] for every worker to answer (a lost scheduler must not hang)


def _bounded(call: Callable[[], Any], timeout: float) -> tuple[bool, Any]:
    """(True, call()) or (False, why not): in a daemon thread, so an unreachable scheduler
    costs ``timeout`` [s], not a hang."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except Exception as exc:  # scheduler gone: say why
            box["error"] = f"{type(exc).__name__}: {exc}"

    thread = threading.Thread(target=run, daemon=True, name="cluster-check")
    thread.start()
    thread.join(timeout)
    if "value" in box:
        return True, box["value"]
    return False, box.get("error", f"no answer in {timeout:g} s")


def cluster_problem(client: Any, timeout: float = CHECK_TIMEOUT_S) -> str | None:
    """None when every worker of ``client``'s cluster runs this project's version and source;
    else a message naming the workers that differ (or cannot import the project), or saying
    that the cluster does not answer within ``timeout`` [s]."""
    mine = identity()
    answered, theirs = _bounded(lambda: client.run(identity, on_error="return"), timeout)
    if not answered:
        return f"the Dask cluster is unreachable: {theirs}"
    wrong: list[str] = []
    for worker, who in sorted(theirs.items()):
        if isinstance(who, BaseException):
            wrong.append(f"{worker} cannot run the project ({type(who).__name__}: {who})")
        elif (who.get("version"), who.get("source")) != (mine["version"], mine["source"]):
            wrong.append(f"{worker} runs {_describe(who)}")
    if not wrong:
        return None
    return (
        f"refusing the Dask cluster: the server runs {_describe(mine)} but "
        f"{'; '.join(wrong)}. Install the same package on every worker (docs/cluster.md)"
    )


def worker_count(client: Any, timeout: float = CHECK_TIMEOUT_S) -> int:
    """Workers known to the scheduler (0 when it does not answer within ``timeout`` [s])."""
    answered, info = _bounded(lambda: client.scheduler_info(n_workers=-1), timeout)
    return len(info.get("workers", {})) if answered else 0


__all__ = ["cluster_problem", "identity", "source_fingerprint", "worker_count"]
