#!/usr/bin/env bash
# The guards every change passes (issue 31), run by scripts/test.sh and so by CI:
# ruff's lint and its format check over the repository's Python (generated/ excluded: it is
# the templates' output, which `dlreward check` compares byte for byte), and mypy (strict on
# dlreward/compiler, its defaults elsewhere; pyproject.toml says where). Fix what ruff reports
# with `.venv/bin/ruff check --fix . && .venv/bin/ruff format .`.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$SECONDS
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/mypy
echo "lint: ruff and mypy found nothing in $((SECONDS - start)) s"
