#!/usr/bin/env bash
# The whole test suite: install (through requirements.lock), check generated/ against models/,
# run every test (tests/ and the generated sign tests in generated/), and name the five slowest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
export NUMBA_NUM_THREADS=${NUMBA_NUM_THREADS:-1}
.venv/bin/dlreward check
.venv/bin/python -m pytest --durations=5 -rs  # -rs: every skipped test says why
