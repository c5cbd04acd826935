#!/usr/bin/env bash
# The KeYmaera X corpus run, outside the test suite: every .kyx/.key file under PATH (a
# checkout or `git archive` extraction of LS-Lab/KeYmaeraX-release, or of KeYmaeraX-projects)
# parsed, its controller monitor synthesised, compiled, and with --sign-tests its generated
# sign test run; one line per archive entry, then the totals.
#
#     bash scripts/keymaerax-corpus.sh PATH [--sign-tests] [--markdown FILE] [--only TEXT]
#
# Exits 1 if any file gives a Python traceback. docs/keymaerax-corpus.md records the latest run.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-$here/.venv/bin/python}"
[ -x "$python" ] || python=python3
if [ $# -lt 1 ]; then
    echo "usage: $0 PATH [--sign-tests] [--markdown FILE] [--only TEXT]" >&2
    exit 2
fi
pin=()
if command -v taskset >/dev/null 2>&1; then pin=(taskset -c 0); fi
cd "$here"
exec "${pin[@]}" "$python" -m dlreward.tools.corpus "$@"
