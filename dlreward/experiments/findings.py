"""The paper's Sect. 5 findings, measured on evaluated run folders.

    python -m dlreward.experiments.findings RUNS... [--out findings.md]

RUNS are run folders (or folders of them) that `dlreward evaluate` has written
`evaluation.json` and `evaluation_trajectory.csv` into. For each agent (grouped as `dlreward
report` groups them: one agent, one training configuration) it prints, mean over its runs with
the per-run values in brackets:

- accumulated baseline reward (2) of the final policy (the paper: the baseline earns the most);
- monitor violations (the paper: none for LCR(2) and PBRS(2));
- epochs until convergence of the evaluation return (the paper: LCR(1) converges first);
- for the deterministic track's 80 km/h zone (250-500 m), the top speed there and the position at
  which the car first drives at least 95% of 80 km/h, and in the 40 km/h zone that follows (500-750 m), the most km/h
  over its limit (the paper: LCRS(2) reaches 80 km/h late and overshoots into the 40 km/h zone).

The zones are read from the track definition (`dlreward.envs.track`), not restated here.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from dlreward.envs.track import DETERMINISTIC_LIMITS_KMH, DETERMINISTIC_SIGN_POSITIONS_M
from dlreward.experiments.evaluate import (epochs_until_convergence, find_runs, read_metrics,
                                           read_trajectory)
from dlreward.experiments.groups import group_runs

REACHED = 0.95  # "reaches the limit": drives at least this fraction of it


def in_zone(trajectory: dict, limit_kmh: float) -> np.ndarray:
    """The steps of `trajectory` inside the deterministic track's first zone with this limit."""
    k = DETERMINISTIC_LIMITS_KMH.index(limit_kmh)
    end = (DETERMINISTIC_SIGN_POSITIONS_M[k + 1] if k + 1 < len(DETERMINISTIC_SIGN_POSITIONS_M)
           else math.inf)
    position = trajectory["position"]
    return (position >= DETERMINISTIC_SIGN_POSITIONS_M[k]) & (position < end)


def first_position_reaching(trajectory: dict, limit_kmh: float) -> float:
    """Where in the zone of `limit_kmh` the car first drives >= REACHED of it (nan: never)."""
    reached = in_zone(trajectory, limit_kmh) & (trajectory["speed_kmh"] >= REACHED * limit_kmh)
    return float(trajectory["position"][reached][0]) if reached.any() else math.nan


def top_speed_in(trajectory: dict, limit_kmh: float) -> float:
    """The highest speed in km/h inside the zone of `limit_kmh` (nan: never there)."""
    inside = in_zone(trajectory, limit_kmh)
    return float(trajectory["speed_kmh"][inside].max()) if inside.any() else math.nan


def most_over_in(trajectory: dict, limit_kmh: float) -> float:
    """The most km/h over the limit inside the zone of `limit_kmh` (0 if never over)."""
    inside = in_zone(trajectory, limit_kmh)
    over = trajectory["speed_kmh"][inside] - trajectory["speed_limit_kmh"][inside]
    return float(max(0.0, over.max())) if over.size else math.nan


def run_findings(run: Path) -> dict:
    evaluation = json.loads((run / "evaluation.json").read_text("utf-8"))["mean"]
    trajectory = read_trajectory(run)
    metrics = read_metrics(run)
    converged = epochs_until_convergence(metrics.get("epoch", []), metrics.get("eval_return", []))
    return {"baseline reward (2)": evaluation["baseline_return"],
            "monitor violations": evaluation["monitor_violations"],
            "epochs until convergence": math.nan if converged is None else float(converged),
            "top km/h in the 80 km/h zone": top_speed_in(trajectory, 80.0),
            "first at 95% of 80 km/h (m)": first_position_reaching(trajectory, 80.0),
            "most km/h over in the 40 km/h zone": most_over_in(trajectory, 40.0)}


def cell(values: list) -> str:
    shown = ", ".join("n/a" if math.isnan(v) else f"{v:.1f}" for v in values)
    finite = [v for v in values if not math.isnan(v)]
    mean = f"{np.mean(finite):.1f}" if len(finite) == len(values) else "n/a"
    return f"{mean} [{shown}]"


def table(paths) -> str:
    runs = find_runs(paths)
    groups = group_runs(runs)
    columns = None
    lines = []
    for group in groups:
        found = [run_findings(run) for run in group.runs]
        columns = columns or list(found[0])
        lines.append(f"| {group.label} | {len(found)} | "
                     + " | ".join(cell([f[c] for f in found]) for c in columns) + " |")
    header = ["| agent | runs | " + " | ".join(columns) + " |",
              "|---" * (len(columns) + 2) + "|"]
    note = ("Mean over runs, each run's value in brackets; n/a: never (not converged, never "
            f"reached {REACHED:.0%} of 80 km/h).")
    return "\n".join(header + lines) + "\n\n" + note + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    arguments = parser.parse_args()
    text = table(arguments.runs)
    print(text)
    if arguments.out:
        arguments.out.write_text(text, "utf-8")


if __name__ == "__main__":
    main()
