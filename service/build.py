"""What build this server is: its version and the git commit of its source tree.

``git_sha()`` is ``CDPR_GIT_SHA`` when the environment sets it (a container or a package built
away from the repository), else the commit checked out where the ``service`` package lives
(``git rev-parse``), else ``"unknown"``. Exported as the ``cdpr_build_info`` metric.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
from pathlib import Path

import service

GIT_SHA_ENV = "CDPR_GIT_SHA"
_SHA = re.compile(r"^[0-9a-f]{7,40}$")


@functools.lru_cache(maxsize=1)
def git_sha() -> str:
    """The source tree's commit (12 hex digits), or ``"unknown"``."""
    configured = os.environ.get(GIT_SHA_ENV, "").strip().lower()
    if configured:
        return configured if _SHA.fullmatch(configured) else "unknown"
    root = Path(service.__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and _SHA.fullmatch(sha) else "unknown"


def version() -> str:
    """The server's version (``service.__version__``)."""
    return service.__version__


__all__ = ["GIT_SHA_ENV", "git_sha", "version"]
