#!/usr/bin/env bash
# Install (first run) and start the service with the built-in robots on SQLite (./var/cdpr.sqlite3).
# Extra arguments go to `cdpr serve` (e.g. --port 8080).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
exec .venv/bin/cdpr serve "$@"
