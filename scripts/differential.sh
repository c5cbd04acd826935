#!/usr/bin/env bash
# The long differential run: every committed module against the exact reference on STATES
# states per monitor (default 100,000; the suite runs 2,000): `bash scripts/differential.sh [STATES]`.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || bash scripts/install.sh
export DLREWARD_DIFFERENTIAL_STATES=${1:-100000} NUMBA_NUM_THREADS=1
exec .venv/bin/python -m pytest -q -p no:cacheprovider -n auto --dist load tests/test_reference.py -k agrees_with
