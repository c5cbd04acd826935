#!/usr/bin/env bash
# Build the API reference (docs/api/: Sphinx with autodoc) with every warning an error:
# `bash scripts/docs.sh [OUT]` writes the HTML into OUT (default: a temporary folder, removed
# afterwards, for a check). scripts/test.sh runs it in CI; it takes about 10 s.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-}
if [ -z "$out" ]; then
    out=$(mktemp -d)
    trap 'rm -rf "$out"' EXIT
fi
start=$SECONDS
# -E: read every page and docstring anew, so that no warning hides in a cached environment
.venv/bin/python -m sphinx -W --keep-going -q -E -b html docs/api "$out"
echo "docs: the API reference built without a warning in $((SECONDS - start)) s${1:+, into $out}"
