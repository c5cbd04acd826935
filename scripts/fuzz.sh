#!/usr/bin/env bash
# The long fuzz run of the compiler: `bash scripts/fuzz.sh MINUTES [JOBS]`.
# Runs tests/test_fuzz.py again and again with fresh random seeds, JOBS at a time (default 1),
# until MINUTES have passed, then prints how many inputs were tried and how many compiled.
# Any failure stops the run and is printed with the input that caused it.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=${1:?usage: scripts/fuzz.sh MINUTES [JOBS]}
jobs=${2:-1}
[ -x .venv/bin/python ] || bash scripts/install.sh
report=$(mktemp)
deadline=$(( $(date +%s) + minutes * 60 ))
export DLREWARD_FUZZ_EXAMPLES=${DLREWARD_FUZZ_EXAMPLES:-2000}
export DLREWARD_FUZZ_NUMBA_EVERY=${DLREWARD_FUZZ_NUMBA_EVERY:-200}
export DLREWARD_FUZZ_REPORT="$report" NUMBA_NUM_THREADS=1
worker() {
    while [ "$(date +%s)" -lt "$deadline" ]; do
        .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_fuzz.py \
            --hypothesis-seed="$RANDOM$RANDOM" -x || { echo "fuzz: a failure (above)"; exit 1; }
    done
}
pids=()
for _ in $(seq "$jobs"); do worker & pids+=($!); done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
awk -v s="$status" '{ inputs += $1; compiled += $2 } END {
    printf "fuzz: %d inputs, %d compiled to modules, %s\n", inputs, compiled,
           (s == 0 ? "0 crashes, 0 broken modules, 0 wrong values" : "FAILED") }' "$report"
rm -f "$report"
exit "$status"
