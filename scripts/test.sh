#!/usr/bin/env bash
# The whole test suite: install (through requirements.lock), lint, format-check and type-check
# (ruff, mypy), check generated/ against models/, run every test (tests/ and the generated sign
# tests in generated/), and name the five slowest; then build the API reference and check the
# wheel as a user installs it (about 3 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install.sh
bash scripts/lint.sh  # ruff check, ruff format --check, mypy (pyproject.toml configures them)
export NUMBA_NUM_THREADS=${NUMBA_NUM_THREADS:-1}
.venv/bin/dlreward check
.venv/bin/python -m pytest --durations=5 -rs  # -rs: every skipped test says why
bash scripts/docs.sh  # the API reference (docs/api/), every Sphinx warning an error
bash scripts/wheel-check.sh  # the wheel, installed into a fresh environment, run from outside
