#!/usr/bin/env bash
# Refresh requirements.lock: `bash scripts/lock.sh`.
# Resolves pyproject.toml's ranges (core and the extras scripts/install.sh installs: train, test,
# jax, torch, dev) to the newest versions they allow, for CPython 3.11 on x86_64 Linux (the CI
# machine), with hashes; torch stays the CPU build (scripts/lock-overrides.txt). Then reinstalls
# .venv from the new lock and regenerates generated/ with the new toolchain (z3, sympy and mpmath
# shape its bytes). Commit requirements.lock and generated/ together: CI checks generated/ under
# the lock's toolchain.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=$(mktemp -d)
trap 'rm -rf "$tools"' EXIT
python3 -m venv "$tools"
"$tools/bin/python" -m pip install --quiet "uv>=0.9"
# The CPU wheel of torch: pip's configured local wheels where there are some, else PyTorch's
# CPU index (PyPI has only the CUDA build).
find_links=$(python3 -m pip config get global.find-links 2>/dev/null || true)
if [ -n "$find_links" ]; then
    wheels=(--find-links "$find_links")
else
    wheels=(--extra-index-url https://download.pytorch.org/whl/cpu --index-strategy unsafe-best-match)
fi
"$tools/bin/uv" pip compile pyproject.toml \
    --extra train --extra test --extra jax --extra torch --extra dev \
    --python-version 3.11 --python-platform x86_64-manylinux_2_28 "${wheels[@]}" \
    --override scripts/lock-overrides.txt --generate-hashes \
    --custom-compile-command "bash scripts/lock.sh" --quiet -o requirements.lock
echo "requirements.lock: $(grep -c '^[A-Za-z0-9].*==' requirements.lock) packages"
FORCE_INSTALL=1 bash scripts/install.sh
.venv/bin/dlreward check --update
echo "now commit requirements.lock and generated/ together"
