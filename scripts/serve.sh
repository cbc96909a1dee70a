#!/usr/bin/env bash
# Install (first run) and start the service with the built-in robots on SQLite (./var/cdpr.sqlite3).
# Extra arguments go to `cdpr serve` (e.g. --port 8080).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
exec .venv/bin/cdpr serve "$@"
