#!/usr/bin/env bash
# Install (first run), then lint and format check (ruff), type-check (mypy strict) and run the
# test suite (printing its coverage); fails if any step fails. Benchmarks are apart:
# `bash scripts/bench.sh`.
#
#   bash scripts/test.sh [--portable] [--loaded] [--quick] [--all] [pytest args...]
#
# The default run (CI's), on two pytest workers (each test file on one worker, in order):
#   1. the suite but its long tier (tests marked `slow`);
#   2. the portable tier (tests marked `portable`: the numerics whose last bits depend on the
#      CPU and BLAS build) again, as on a machine unlike this one (see --portable);
#   3. the long tier, when the time so far (after the install) leaves room for it within
#      CDPR_TEST_BUDGET_S (default 900 s; it is said when it is left out, and --all runs it
#      whatever the time).
# Options:
#   --portable  the whole suite as on a machine unlike this one: numba compiles for a generic
#               CPU (NUMBA_CPU_NAME=generic) and, on an x86-64 host with AVX where
#               OPENBLAS_CORETYPE is not already set, OpenBLAS runs its Sandybridge kernels (no
#               FMA); a host that sets OPENBLAS_CORETYPE keeps its own value
#   --loaded    one busy process per core beside the suite (about a host half as fast)
#   --quick     the suite only (no ruff, no mypy, no portable tier)
#   --all       the long tier whatever the time
# Pytest arguments (-k, -x, a path, -n 0 ...) replace the tiers: the suite's one pytest call
# gets them.
set -uo pipefail
cd "$(dirname "$0")/.."
portable=0 loaded=0 quick=0 all=0
while [ $# -gt 0 ]; do
    case "$1" in
        --portable) portable=1 ;;
        --loaded) loaded=1 ;;
        --quick) quick=1 ;;
        --all) all=1 ;;
        *) break ;;
    esac
    shift
done
bash scripts/bootstrap.sh dev || exit 1
start=$SECONDS
export MPLBACKEND=Agg OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
budget=${CDPR_TEST_BUDGET_S:-900}

portable_env() {
    # the VAR=value pairs of a machine unlike this one (see the header)
    echo NUMBA_CPU_NAME=generic
    if [ -z "${OPENBLAS_CORETYPE:-}" ] && [ "$(uname -m)" = "x86_64" ] \
            && grep -qw avx /proc/cpuinfo 2>/dev/null; then
        echo OPENBLAS_CORETYPE=Sandybridge
    fi
}
if [ "$portable" = 1 ]; then
    # shellcheck disable=SC2046
    export $(portable_env)
    echo "portable settings: $(portable_env | tr '\n' ' ')" >&2
fi
if [ "$loaded" = 1 ]; then
    load_pids=()
    for _ in $(seq "$(getconf _NPROCESSORS_ONLN)"); do  # not nproc: it follows OMP_NUM_THREADS
        .venv/bin/python -c "while True: pass" &
        load_pids+=($!)
    done
    trap 'kill "${load_pids[@]}" 2>/dev/null' EXIT
    echo "loaded: ${#load_pids[@]} busy processes beside the suite" >&2
fi

failed=()
pytest_run() {
    # pytest on two workers; its exit 5 (no test collected) is a failure, not a pass
    .venv/bin/python -m pytest -n 2 --dist loadfile "$@"
    local rc=$?
    if [ "$rc" -eq 5 ]; then
        echo "pytest collected no tests (exit 5): treated as a failure of the suite" >&2
        return 1
    fi
    return "$rc"
}
if [ "$quick" = 0 ]; then
    echo "== ruff" >&2
    .venv/bin/ruff check . || failed+=(ruff)
    .venv/bin/ruff format --check . || failed+=(ruff-format)
    echo "== mypy (strict)" >&2
    .venv/bin/mypy || failed+=(mypy)
fi
if [ $# -gt 0 ]; then
    echo "== pytest $*" >&2
    pytest_run "$@" || failed+=(pytest)
else
    echo "== pytest: the suite but its long tier (with coverage)" >&2
    tier_start=$SECONDS
    rm -f .coverage .coverage.*
    pytest_run -m "not slow" --cov --cov-report= || failed+=(pytest)
    main_s=$((SECONDS - tier_start))
    if [ -f .coverage ]; then
        # the figure is of the test processes: the servers that tests start as subprocesses
        # (uvicorn, job workers, the stream plane) are not traced, so it is a lower bound
        echo "== coverage of the main tier: $(.venv/bin/coverage report --format=total)% of" \
            "the package lines; the ten least covered modules:" >&2
        report=$(.venv/bin/coverage report --sort=cover --skip-covered)
        echo "$report" | head -n 12 >&2
    fi
    if [ "$quick" = 0 ] && [ "$portable" = 0 ]; then
        echo "== pytest: portable tier ($(portable_env | tr '\n' ' '))" >&2
        # shellcheck disable=SC2046
        env $(portable_env) .venv/bin/python -m pytest -n 2 --dist loadfile -m portable \
            || failed+=(portable)
    fi
    # the long tier costs about as much as the main tier (measured: 0.8-1.0x)
    long_s=$main_s
    elapsed=$((SECONDS - start))
    if [ "$all" = 1 ] || [ $((elapsed + long_s)) -le "$budget" ]; then
        echo "== pytest: long tier (after ${elapsed} s)" >&2
        pytest_run -m slow || failed+=(long)
    else
        echo "== long tier left out: ${elapsed} s so far, about ${long_s} s more would" \
            "pass the budget of ${budget} s (CDPR_TEST_BUDGET_S; --all runs it)" >&2
    fi
fi
if [ "${#failed[@]}" -gt 0 ]; then
    echo "FAILED: ${failed[*]}" >&2
    exit 1
fi
echo "all checks passed in $((SECONDS - start)) s" >&2
