#!/usr/bin/env bash
# Install (first run), then lint (ruff), type-check (mypy strict) and run the whole test suite;
# fails if any of the three fails. Benchmarks are apart: `bash scripts/bench.sh`.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/bootstrap.sh dev || exit 1
export MPLBACKEND=Agg OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
failed=()
echo "== ruff" >&2
.venv/bin/ruff check . || failed+=(ruff)
echo "== mypy (strict)" >&2
.venv/bin/mypy || failed+=(mypy)
echo "== pytest" >&2
.venv/bin/python -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests (exit 5): treated as a failure of the suite" >&2
    failed+=(pytest)
elif [ "$rc" -ne 0 ]; then
    failed+=(pytest)
fi
if [ "${#failed[@]}" -gt 0 ]; then
    echo "FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "ruff, mypy and pytest passed" >&2
