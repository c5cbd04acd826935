#!/usr/bin/env bash
# Install dlreward with its train, test, jax, torch and dev extras into ./.venv, every package at
# the exact version and hash that requirements.lock records (so every machine, CI included, tests
# the same toolchain, and generated/ matches byte for byte). torch is the lock's CPU build.
# Idempotent: a .venv already installed from this lock is left alone (FORCE_INSTALL=1 redoes
# it). `bash scripts/lock.sh` refreshes the lock; pyproject.toml keeps the ranges for users who
# install dlreward into an environment of their own.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
stamp=.venv/installed-lock.sha256
lock=$(sha256sum requirements.lock | cut -d' ' -f1)
if [ "${FORCE_INSTALL:-0}" != 1 ] && [ "$(cat "$stamp" 2>/dev/null)" = "$lock" ]; then
    exit 0
fi
rm -f "$stamp"
pip=(.venv/bin/python -m pip install --quiet --disable-pip-version-check)
if ! "${pip[@]}" --no-deps --require-hashes -r requirements.lock; then
    # torch's CPU build is not on PyPI: where no local wheel is configured, PyTorch's CPU index
    echo "install: retrying with PyTorch's CPU index for torch" >&2
    "${pip[@]}" --no-deps --require-hashes -r requirements.lock \
        --extra-index-url https://download.pytorch.org/whl/cpu
fi
"${pip[@]}" --no-deps -e .
.venv/bin/python -m pip check --disable-pip-version-check
echo "$lock" > "$stamp"
