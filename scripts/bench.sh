#!/usr/bin/env bash
# Run every benchmark in bench/ and print their figures (not part of CI's default run).
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh dev || exit 1
export MPLBACKEND=Agg OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
status=0
for b in bench/bench_*.py; do
    echo "=== $b"
    .venv/bin/python "$b" || status=1
done
exit $status
