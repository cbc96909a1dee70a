#!/usr/bin/env bash
# Install (first run) and run the whole test suite. Benchmarks are apart: `bash scripts/bench.sh`.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh dev || exit 1
export MPLBACKEND=Agg OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
.venv/bin/python -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests (exit 5): treated as a failure of the suite" >&2
    exit 1
fi
exit "$rc"
