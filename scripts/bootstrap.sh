#!/usr/bin/env bash
# Create .venv (Python 3.11) and install the project from its own pinned files.
# Usage: scripts/bootstrap.sh [extras]   e.g. scripts/bootstrap.sh dev
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
stamp=".venv/.installed-${1:-base}"
# reinstalled when the project's build inputs change (setup.py builds the kernel's C entry)
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ setup.py -nt "$stamp" ] \
        || [ solvers/tension/kernel/_entry.c -nt "$stamp" ]; then
    .venv/bin/python -m pip install --quiet --upgrade pip
    if [ -n "${1:-}" ]; then
        .venv/bin/python -m pip install --quiet -e ".[$1]"
    else
        .venv/bin/python -m pip install --quiet -e .
    fi
    touch "$stamp"
fi
# dev: the console's browser tests drive the system Chromium (Playwright's own browser download
# is not used); installed once from the system packages when missing and we may
if [ "${1:-}" = "dev" ] && ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 \
        && [ "$(id -u)" = "0" ]; then
    echo "installing chromium from the system packages (console browser tests)" >&2
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } \
        >/dev/null 2>&1 || echo "chromium could not be installed: the console's browser tests" \
        "will be skipped (and say so)" >&2
fi
