"""The committed reduced-budget reproduction (docs/results/) stands on its own files.

Its README sets the paper's findings beside numbers from `report.md` and `findings.md`; these
tests check that those tables are what `dlreward report` and the findings module compute from
the committed run folders, and that each run's summary agrees with its own step-by-step
trajectory (an independent count, not the evaluator's). A run folder that was never committed
(an ignore rule once kept all of them out of git) fails here on a clean clone.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from pathlib import Path

import pytest

from dlreward.experiments import findings
from dlreward.experiments.report import write_report

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
AGENTS = ("baseline", "lcr1", "lcr2", "lcrs2", "pbrs2")
FILES = ("config.json", "training.json", "metrics.csv", "evaluation.json",
         "evaluation_trajectory.csv", "model.npz")
RUNS = sorted((RESULTS / "runs").glob("*-seed*"))


def _table_rows(markdown: str) -> list:
    return [line for line in markdown.splitlines() if line.startswith("| ")]


def test_every_agent_has_its_seeds_with_every_file():
    first = json.loads((RESULTS / "runs" / "baseline-seed0" / "config.json").read_text())
    names = {run.name for run in RUNS}
    count = len(RUNS) // len(AGENTS)
    assert count >= 2 and len(RUNS) == count * len(AGENTS), names
    for agent in AGENTS:
        for seed in range(count):
            run = RESULTS / "runs" / f"{agent}-seed{seed}"
            assert all((run / name).is_file() for name in FILES), run
            config = json.loads((run / "config.json").read_text())
            assert (config["agent"], config["seed"], config["steps"]) == (
                agent, seed, first["steps"])


@pytest.mark.parametrize("run", RUNS, ids=[run.name for run in RUNS])
def test_each_run_is_whole_and_its_summary_matches_its_trajectory(run):
    training = json.loads((run / "training.json").read_text())
    config = json.loads((run / "config.json").read_text())
    # trained on the monitor that is committed now (`model_sha256`: its .mx source's hash)
    monitor = RESULTS.parents[1] / config["model"]
    assert training["model_sha256"] == hashlib.sha256(monitor.read_bytes()).hexdigest()
    with (run / "metrics.csv").open() as handle:
        epochs = [int(row["epoch"]) for row in csv.DictReader(handle)]
    assert epochs[-1] * config["epoch_steps"] == config["steps"] == training["steps"]
    # the deterministic track: every evaluation episode is the one in the trajectory
    mean = json.loads((run / "evaluation.json").read_text())["mean"]
    with (run / "evaluation_trajectory.csv").open() as handle:
        steps = list(csv.DictReader(handle))
    assert len(steps) == mean["episode_steps"]
    # the trajectory holds each step's reward to 6 decimals
    assert math.isclose(sum(float(s["baseline_reward"]) for s in steps),
                        mean["baseline_return"], rel_tol=0, abs_tol=1e-6 * len(steps))
    assert sum(s["monitor_verdict"] == "0" for s in steps) == mean["monitor_violations"]
    assert sum(float(s["speed_kmh"]) > float(s["speed_limit_kmh"])
               for s in steps) == mean["speeding_steps"]


def test_the_committed_tables_are_what_the_run_folders_give(tmp_path, monkeypatch):
    # elsewhere than the repository root: the folders' own files, not the paths recorded in
    # them (evaluation.json names where the run was trained, runs/..., absent from a clone)
    monkeypatch.chdir(tmp_path)
    write_report([RESULTS / "runs"], out=tmp_path)
    assert _table_rows((tmp_path / "report.md").read_text()) == _table_rows(
        (RESULTS / "report.md").read_text())
    assert findings.table([RESULTS / "runs"]) == (RESULTS / "findings.md").read_text()
