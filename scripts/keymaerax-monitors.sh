#!/usr/bin/env bash
# Differential check of dlreward's controller and model monitors against those KeYmaera X's
# own test suite prints (ModelplexTacticTests.scala), outside the test suite:
#
#     bash scripts/keymaerax-monitors.sh KEYMAERAX_CHECKOUT [KEYMAERAX_PROJECTS_CHECKOUT] [--states N]
#                                        [--kind controller|model|all]
#
# --kind all (the default) compares the 17 controller monitors and the 4 model monitors (water
# tank, three PLDI'16 stop signs; dlreward's by `monitor --kind model`, the plant evolving in
# the sampled transitions); --kind controller or model one table.
# KEYMAERAX_CHECKOUT is a checkout (or `git archive` extraction) of LS-Lab/KeYmaeraX-release;
# the optional second one of LS-Lab/KeYmaeraX-projects (robix, waypoint navigation). The
# expected monitors are read from the checkout at run time; nothing of KeYmaera X is stored in
# this repository. Prints one Markdown row per model and exits 1 on any mismatch inside the
# models' assumptions on their constants. docs/keymaerax-corpus.md records the latest run.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-$here/.venv/bin/python}"
[ -x "$python" ] || python=python3
if [ $# -lt 1 ]; then
    echo "usage: $0 KEYMAERAX_CHECKOUT [KEYMAERAX_PROJECTS_CHECKOUT] [--states N] [--kind controller|model|all]" >&2
    exit 2
fi
checkout="$1"; shift
args=("$checkout")
if [ $# -ge 1 ] && [ "${1#--}" = "$1" ]; then
    args+=(--projects "$1"); shift
fi
pin=()
if command -v taskset >/dev/null 2>&1; then pin=(taskset -c 0); fi
cd "$here"
exec "${pin[@]}" "$python" -m dlreward.tools.differential "${args[@]}" "$@"
