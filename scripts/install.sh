#!/usr/bin/env bash
# Install dlreward with the training and test extras into ./.venv (idempotent).
# torch is pinned to the CPU build first: an unpinned torch pulled in by stable-baselines3
# would download a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet "torch==2.13.0"
.venv/bin/python -m pip install --quiet -e ".[train,test,jax,torch]"
