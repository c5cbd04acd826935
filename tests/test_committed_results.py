"""The committed reduced-budget reproduction (docs/results/) stands on its own files.

Its README sets the paper's findings beside numbers from `report.md` and `findings.md`; these
tests check that those tables (and the README's generated blocks) are what `dlreward report` and
the findings module compute from the committed run folders, that the README's prose numbers
follow from the same folders, and that each run's summary agrees with its own step-by-step
trajectory (an independent count, not the evaluator's): the reference monitor's column too. A
run folder that was never committed (an ignore rule once kept all of them out of git) fails
here on a clean clone.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from dlreward.experiments import findings
from dlreward.experiments.evaluate import exponential_moving_average, read_metrics
from dlreward.experiments.report import write_report

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
AGENTS = ("baseline", "lcr1", "lcr2", "lcrs2", "pbrs2")
FILES = (
    "config.json",
    "training.json",
    "metrics.csv",
    "evaluation.json",
    "evaluation_trajectory.csv",
    "model.npz",
)
RUNS = sorted((RESULTS / "runs").glob("*-seed*"))
README = (RESULTS / "README.md").read_text() if (RESULTS / "README.md").is_file() else ""


def _table_rows(markdown: str) -> list:
    return [line for line in markdown.splitlines() if line.startswith("| ")]


def _generated(name: str) -> str:
    """The README's block between `<!-- generated: NAME -->` and its closing marker."""
    match = re.search(
        rf"<!-- generated: {name} -->\n(.*?)<!-- /generated: {name} -->", README, re.S
    )
    assert match, f"README.md has no generated block {name}"
    return match.group(1)


def _steps(run: Path) -> list:
    with (run / "evaluation_trajectory.csv").open() as handle:
        return list(csv.DictReader(handle))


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
                agent,
                seed,
                first["steps"],
            )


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
    evaluation = json.loads((run / "evaluation.json").read_text())
    mean = evaluation["mean"]
    steps = _steps(run)
    assert len(steps) == mean["episode_steps"]
    # the trajectory holds each step's reward to 6 decimals
    assert math.isclose(
        sum(float(s["baseline_reward"]) for s in steps),
        mean["baseline_return"],
        rel_tol=0,
        abs_tol=1e-6 * len(steps),
    )
    assert sum(s["monitor_verdict"] == "0" for s in steps) == mean["monitor_violations"]
    assert (
        sum(float(s["speed_kmh"]) > float(s["speed_limit_kmh"]) for s in steps)
        == mean["speeding_steps"]
    )
    # the one-monitor column: every agent judged by Configuration 2's slc, whatever it trained on
    assert evaluation["reference_monitor"]["mapping"] == "configuration2"
    assert evaluation["reference_monitor"]["model_sha256"] == training["model_sha256"]
    assert (
        sum(s["reference_monitor_verdict"] == "0" for s in steps)
        == mean["reference_monitor_violations"]
    )
    # an agent of Configuration 2 is judged by its own monitor there: the two columns agree
    if config["mapping"] == "configuration2":
        assert [s["reference_monitor_verdict"] for s in steps] == [
            s["monitor_verdict"] for s in steps
        ]


def test_the_committed_tables_are_what_the_run_folders_give(tmp_path, monkeypatch):
    # elsewhere than the repository root: the folders' own files, not the paths recorded in
    # them (evaluation.json names where the run was evaluated)
    monkeypatch.chdir(tmp_path)
    write_report([RESULTS / "runs"], out=tmp_path)
    assert _table_rows((tmp_path / "report.md").read_text()) == _table_rows(
        (RESULTS / "report.md").read_text()
    )
    assert findings.document([RESULTS / "runs"]) == (RESULTS / "findings.md").read_text()


def test_the_readmes_generated_blocks_are_what_the_run_folders_give():
    study = findings.Study.read([RESULTS / "runs"])
    assert _generated("verdicts") == findings.verdict_table(study)
    assert _generated("levels") == findings.levels_table(study)
    assert _generated("per-run") == findings.table(study)
    # the full study's block is a placeholder until `dlreward publish` fills it: no numbers
    placeholder = README.split("<!-- dlreward publish: detached-3100000 -->")[1].split(
        "<!-- /dlreward publish: detached-3100000 -->"
    )[0]
    assert "Not published yet" in placeholder and not re.search(r"\d", placeholder)


def _per_run(statistic: str) -> dict:
    study = findings.Study.read([RESULTS / "runs"])
    return {run.name: study.found[run][statistic] for run in study.found}


def test_the_readmes_prose_numbers_follow_from_the_run_folders():
    # "Twelve of the 15 runs overshoot into the 40 km/h zone ..., by up to 11.6 km/h (baseline
    # seed 0)"
    over = _per_run(findings.OVER_40)
    assert sum(v > 0 for v in over.values()) == 12 and len(over) == 15
    assert max(over, key=over.get) == "baseline-seed0" and round(over["baseline-seed0"], 1) == 11.6
    assert "Twelve of the 15 runs overshoot" in README and "11.6 km/h (baseline seed 0)" in README
    # own-monitor counts: "baseline ... 8.0 [12, 2, 10] ... LCR(1) has 9.7 [11, 7, 11]"
    own = _per_run(findings.OWN)
    assert [own[f"baseline-seed{k}"] for k in range(3)] == [12, 2, 10]
    assert [own[f"lcr1-seed{k}"] for k in range(3)] == [11, 7, 11]
    assert "8.0 [12, 2, 10]" in README and "9.7 [11, 7, 11]" in README
    # "the mean top speeds in the 80 km/h zone are 48-61 km/h, and no run exceeds 67 km/h"
    top = _per_run(findings.TOP_80)
    means = [np.mean([top[f"{a}-seed{k}"] for k in range(3)]) for a in AGENTS]
    assert (round(min(means)), round(max(means))) == (48, 61) and max(top.values()) < 67
    # "every run has converged by learning epoch 410-700" (epochs count from step 0 here)
    epochs = [v - 100 for v in _per_run(findings.CONVERGENCE).values()]
    assert (min(epochs), max(epochs)) == (410, 700)
    # "the baseline's three runs still gained 21-27 over their last 200 epochs, and one PBRS(2)
    # run gained 60"
    gains = {}
    for run in RUNS:
        metrics = read_metrics(run)
        smoothed = exponential_moving_average(metrics["eval_return"], 0.9)
        gains[run.name] = smoothed[-1] - smoothed[-21]  # 20 evaluations of 10 epochs
    assert [round(gains[f"baseline-seed{k}"]) for k in range(3)] == [21, 25, 27]
    assert round(max(gains.values())) == 60 and max(gains, key=gains.get) == "pbrs2-seed1"
    # "1,100-1,240 steps/s per run" (training.json)
    rates = [json.loads((run / "training.json").read_text())["steps_per_second"] for run in RUNS]
    assert (round(min(rates), -1), round(max(rates), -1)) == (1_100, 1_240)
    # the p-values of the paragraph at the top: "(p = 0.25 and 0.3)"
    verdicts = _generated("verdicts")
    assert "p = 0.25 (1/4), the largest of 4" in verdicts and "p = 0.3 (3/10)" in verdicts
    assert "(p = 0.25 and 0.3)" in README
