#!/usr/bin/env bash
# Tomorrow's toolchain today: `bash scripts/check-latest.sh`.
# CI installs requirements.lock; a user who runs `pip install dlreward` gets the newest versions
# pyproject.toml allows. This script is that user: it installs the package with its test extra
# at the newest allowed versions into a scratch virtualenv, says which files of generated/ would
# change bytes there and why (`dlreward check`, which also runs both sign tests of each such
# model), runs every committed sign test, then regenerates generated/ in a scratch copy and runs
# every regenerated sign test. It passes when all of them pass, even where bytes differ. Run it before
# relocking (scripts/lock.sh), and whenever z3, sympy, numba or numpy release.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
"$PYTHON" -m venv "$scratch/venv"
py="$scratch/venv/bin/python"
"$py" -m pip install --quiet --disable-pip-version-check --upgrade pip
"$py" -m pip install --quiet --disable-pip-version-check --upgrade --upgrade-strategy eager ".[test]"
echo "newest allowed versions:"
"$py" -m pip list --disable-pip-version-check --format=freeze \
    | grep -iE '^(z3-solver|sympy|mpmath|numpy|numba|llvmlite|lark|jinja2|gymnasium|pytest)==' \
    | sed 's/^/  /'
cp -r models generated "$scratch/"
rm -rf "$scratch/generated/__pycache__"
cp -r "$scratch/generated" "$scratch/committed"
cd "$scratch"
export NUMBA_NUM_THREADS=1 DLREWARD_CACHE="$scratch/cache"
echo "every committed sign test (the modules a user of generated/ imports):"
"$py" -m pytest -q -p no:cacheprovider committed
echo "generated/ under these versions:"
set +e
"$scratch/venv/bin/dlreward" check --models models --generated generated
explained=$?
set -e
[ "$explained" = 0 ] || echo "(dlreward check: status $explained; the files above differ or fail)"
"$scratch/venv/bin/dlreward" check --models models --generated generated --update >/dev/null
echo "every regenerated sign test:"
"$py" -m pytest -q -p no:cacheprovider generated
echo "check-latest: every committed and regenerated sign test passes with the newest allowed versions"
