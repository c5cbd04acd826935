#!/usr/bin/env bash
# LongiControl against the verified model models/slc.kyx, by its plant and model monitors
# (dlreward/experiments/compliance.py): how often, where on the track and by how much the
# environment leaves the model. Writes docs/longicontrol-compliance.md (or the file given).
#
#     bash scripts/longicontrol-compliance.sh [OUT.md]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${PYTHON:-$here/.venv/bin/python}"
[ -x "$python" ] || python=python3
out="${1:-$here/docs/longicontrol-compliance.md}"
cd "$here"
exec "$python" -m dlreward.experiments.compliance --out "$out"
