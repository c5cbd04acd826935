"""Publishing never loses work (issue 19, "Lost work"): a reproduction writes into its own folder
under runs/, and `dlreward publish` replaces a result folder whole or not at all.

The two paths issue 19 found, each with the input's bytes checked after the refusal or failure:
`reproduce.sh 12000 0` replaced the committed docs/results/ with a mixed "15 runs in 10 groups"
report (now: reproduce.sh writes only under runs/; publish refuses a folder it did not make and a
mixed study), and `reproduce.sh 3000 0` overwrote 5 files and then died, leaving the results
half replaced (now: publish builds beside the target and swaps it in whole; a failure at any
point leaves the target as it was). No training and no policy is played here: the runs are
copies of committed run folders, and the evaluation is replaced by copying their committed
evaluation files (`dlreward evaluate` itself is tested in test_committed_results.py)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from dlreward.cli import main
from dlreward.experiments import publish as publishing
from dlreward.experiments.config import ExperimentError
from dlreward.experiments.evaluate import find_runs

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "results" / "runs"
README = (
    "# Results\n\nkept\n\n<!-- dlreward publish: study -->\nplaceholder\n"
    "<!-- /dlreward publish: study -->\n\nkept too\n"
)


def tree(path: Path) -> dict:
    """Every file under `path` with its bytes (the state a refusal must leave)."""
    return {
        p.relative_to(path).as_posix(): p.read_bytes()
        for p in sorted(Path(path).rglob("*"))
        if p.is_file()
    }


def fake_evaluate(paths, out, episodes, log, recorded_as):
    """The committed evaluation of each copied run (the policies are deterministic)."""
    for run in find_runs(paths):
        for name in ("evaluation.json", "evaluation_trajectory.csv"):
            shutil.copy(COMMITTED / run.name / name, run / name)
        json.loads((run / "evaluation.json").read_text())  # a whole file
    (Path(out) / "evaluation.csv").write_text(
        "run\n" + "".join(recorded_as(run) + "\n" for run in find_runs(paths))
    )


def no_report(paths, out):
    (Path(out) / "report.md").write_text("# Results\n")


@pytest.fixture()
def study(tmp_path, monkeypatch):
    """runs/study with baseline and LCR(1), seed 0, as a finished reproduction leaves them (the
    model path absolute, as a trained config.json has it); the working directory tmp_path."""
    monkeypatch.chdir(tmp_path)
    source = tmp_path / "runs" / "study"
    for name in ("baseline-seed0", "lcr1-seed0"):
        run = source / name
        run.mkdir(parents=True)
        for file in ("config.json", "training.json", "metrics.csv", "model.npz"):
            shutil.copy(COMMITTED / name / file, run / file)
        config = json.loads((run / "config.json").read_text())
        config["model"] = str(ROOT / config["model"])
        (run / "config.json").write_text(json.dumps(config, indent=2) + "\n")
        (run / "checkpoint").mkdir()
        (run / "checkpoint" / "replay_buffer.npz").write_bytes(b"big")  # never published
    return source


def run_publish(source, into, **options):
    options.setdefault("agents", ["baseline", "lcr1"])
    options.setdefault("evaluate", fake_evaluate)
    return publishing.publish([source], into, log=lambda *_: None, **options)


def leftovers(parent: Path) -> list:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def test_publish_builds_the_whole_folder_and_then_replaces_only_its_own(
    study, tmp_path, monkeypatch
):
    target = tmp_path / "docs" / "results" / "study"
    readme = tmp_path / "docs" / "results" / "README.md"
    readme.parent.mkdir(parents=True)
    readme.write_text(README)
    before = tree(study)
    run_publish(study, target, readme=readme)
    assert tree(study) == before  # the reproduction's folder is only read
    files = set(tree(target))
    assert {
        "PUBLISHED.json",
        "report.md",
        "findings.md",
        "fig4_training_return.png",
        "evaluation.csv",
        "runs/lcr1-seed0/model.npz",
        "runs/baseline-seed0/evaluation.json",
    } <= files
    assert not any("checkpoint" in name for name in files)
    config = json.loads((target / "runs" / "lcr1-seed0" / "config.json").read_text())
    assert config["model"] == "models/slc.mx"  # not this machine's path
    assert (target / "evaluation.csv").read_text().splitlines()[
        1
    ] == "docs/results/study/runs/baseline-seed0"  # named as published, not as built
    marker = json.loads((target / "PUBLISHED.json").read_text())
    assert marker["complete"] and marker["runs"] == ["baseline-seed0", "lcr1-seed0"]
    # the README's block filled, everything around it kept
    text = readme.read_text()
    assert text.startswith("# Results\n\nkept\n\n<!-- dlreward publish: study -->\n")
    assert text.endswith("<!-- /dlreward publish: study -->\n\nkept too\n")
    assert "placeholder" not in text and "**Published**: 2 of 2 runs" in text
    assert "| 1 | The baseline agent has the highest" in text
    # publishing again replaces the folder whole: a file the new study lacks is gone with it
    (target / "stale.txt").write_text("from the old study")
    monkeypatch.setattr("dlreward.experiments.report.write_report", no_report)
    run_publish(study, target)
    assert not (target / "stale.txt").exists() and (target / "PUBLISHED.json").is_file()
    assert leftovers(target.parent) == []  # no temporary or old folder left beside it


@pytest.mark.parametrize("made", ["hand-written", "a marker of another tool"])
def test_publish_refuses_a_folder_it_did_not_make(study, tmp_path, made):
    # `reproduce.sh 12000 0` replaced the committed docs/results/: its README, report, runs
    results = tmp_path / "docs" / "results"
    (results / "runs" / "baseline-seed0").mkdir(parents=True)
    (results / "README.md").write_text("# the committed results, written by hand\n")
    (results / "runs" / "baseline-seed0" / "metrics.csv").write_text("epoch\n10\n")
    if made != "hand-written":
        (results / "PUBLISHED.json").write_text('{"made_by": "someone else"}')
    before, inputs = tree(results), tree(study)
    with pytest.raises(ExperimentError, match="not a study folder that `dlreward publish` made"):
        run_publish(study, results)
    assert tree(results) == before and tree(study) == inputs
    assert leftovers(results.parent) == []


def test_publish_refuses_a_mixed_study(study, tmp_path, monkeypatch):
    # the "15 runs in 10 groups" report: a 12,000-step run beside 10^6-step ones
    monkeypatch.setattr("dlreward.experiments.report.write_report", no_report)
    target = tmp_path / "docs" / "results" / "study"
    run_publish(study, target)  # a first, whole version
    run = study / "lcr1-seed0"
    for name in ("config.json", "training.json"):
        data = json.loads((run / name).read_text())
        data["steps"] = 12_000
        (run / name).write_text(json.dumps(data))
    before, inputs = tree(target), tree(study)
    with pytest.raises(ExperimentError, match="a mixed study: the runs differ in steps"):
        run_publish(study, target)
    assert tree(target) == before and tree(study) == inputs


def test_publish_refuses_an_incomplete_study_unless_asked(study, tmp_path, monkeypatch):
    monkeypatch.setattr("dlreward.experiments.report.write_report", no_report)
    (study / "lcr1-seed0" / "training.json").unlink()  # still training
    target = tmp_path / "docs" / "results" / "study"
    inputs = tree(study)
    with pytest.raises(ExperimentError, match=r"incomplete: .*lcr1-seed0: still training"):
        run_publish(study, target)
    with pytest.raises(ExperimentError, match="incomplete: .*Baseline seed 1: no finished run"):
        run_publish(study, target, seeds=[0, 1])
    assert not target.parent.exists() and tree(study) == inputs  # nothing written at all
    run_publish(study, target, allow_incomplete=True)
    marker = json.loads((target / "PUBLISHED.json").read_text())
    assert marker["runs"] == ["baseline-seed0"] and not marker["complete"]
    assert marker["not_published"] == [
        f"{study / 'lcr1-seed0'}: still training or stopped (no training.json)"
    ]
    assert tree(study) == inputs


def test_a_publish_that_fails_half_way_leaves_the_target_as_it_was(study, tmp_path, monkeypatch):
    # `reproduce.sh 3000 0` overwrote 5 files and then died (cp: cannot stat ...metrics.csv)
    monkeypatch.setattr("dlreward.experiments.report.write_report", no_report)
    target = tmp_path / "docs" / "results" / "study"
    run_publish(study, target)
    before, inputs = tree(target), tree(study)

    def dies_half_way(paths, out, **options):
        (find_runs(paths)[0] / "evaluation.json").write_text("{")  # written, then it dies
        raise FileNotFoundError("cannot stat metrics.csv")

    with pytest.raises(ExperimentError, match="failed, nothing was replaced.*cannot stat"):
        run_publish(study, target, evaluate=dies_half_way)
    assert tree(target) == before and tree(study) == inputs
    assert leftovers(target.parent) == []


def test_a_swap_that_fails_puts_the_old_folder_back(study, tmp_path, monkeypatch):
    monkeypatch.setattr("dlreward.experiments.report.write_report", no_report)
    target = tmp_path / "docs" / "results" / "study"
    run_publish(study, target)
    before = tree(target)
    renames = []

    def second_rename_fails(source, destination):
        renames.append((Path(source).name, Path(destination).name))
        if len(renames) == 2:  # the old folder is aside, the new one cannot go in
            raise OSError("disk gone")
        os.replace(source, destination)

    monkeypatch.setattr(publishing.os, "rename", second_rename_fails)
    with pytest.raises(ExperimentError, match="nothing was replaced.*disk gone"):
        run_publish(study, target)
    assert renames[0][0] == "study" and renames[2][1] == "study"  # aside, then back
    assert tree(target) == before and leftovers(target.parent) == []


def test_publish_refuses_to_write_over_its_own_runs_or_without_the_readmes_block(study, tmp_path):
    inputs = tree(study)
    with pytest.raises(ExperimentError, match="overlap"):
        run_publish(study, study / "published")
    with pytest.raises(ExperimentError, match="overlap"):
        run_publish(study / "lcr1-seed0", study.parent)
    readme = tmp_path / "README.md"
    readme.write_text("# no placeholder here\n")
    with pytest.raises(ExperimentError, match="has no placeholder for study"):
        run_publish(study, tmp_path / "docs" / "study", readme=readme)
    assert tree(study) == inputs and not (tmp_path / "docs").exists()
    assert readme.read_text() == "# no placeholder here\n"


def test_the_command_line_reports_a_refusal_as_one_line(study, tmp_path, capsys):
    results = tmp_path / "docs" / "results"
    results.mkdir(parents=True)
    (results / "README.md").write_text("hand-written\n")
    assert (
        main(["publish", str(study), "--into", str(results), "--agents", "baseline", "lcr1"]) == 1
    )
    err = capsys.readouterr().err
    assert err.startswith("dlreward publish: error: --into ") and err.count("\n") == 1
    assert (results / "README.md").read_text() == "hand-written\n"


# ------------------------------------------------------------------------- reproduce.sh


@pytest.fixture()
def checkout(tmp_path):
    """A copy of scripts/reproduce.sh in a folder of its own, with a docs/results/ to guard and
    a stand-in `dlreward` that logs its arguments."""
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "reproduce.sh", tmp_path / "scripts" / "reproduce.sh")
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "docs" / "results" / "README.md").write_text("committed\n")
    fake = tmp_path / "dlreward"
    fake.write_text('#!/bin/sh\necho "$@" >> "$LOG"\n')
    fake.chmod(0o755)
    return tmp_path


def reproduce(checkout, *arguments, **environment):
    env = os.environ | {"DLREWARD": str(checkout / "dlreward"), "LOG": str(checkout / "log")}
    return subprocess.run(
        ["bash", str(checkout / "scripts" / "reproduce.sh"), *arguments],
        env=env | environment,
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize("protocol", ["sb3", "paper", "detached"])
def test_reproduce_writes_only_under_runs_and_names_the_publish_step(checkout, protocol):
    before = tree(checkout / "docs")
    done = reproduce(checkout, "3000", "0", PROTOCOL=protocol)
    assert done.returncode == 0, done.stderr
    calls = (checkout / "log").read_text().splitlines()
    assert [call.split()[0] for call in calls] == ["sweep", "evaluate", "report", "findings"]
    folder = {"sb3": "runs/reduced-3000", "paper": "runs/paper-3000"}.get(
        protocol, "runs/detached-3000"
    )
    assert all(folder in call and "docs" not in call for call in calls), calls
    sweep = calls[0].split()
    if protocol != "sb3":  # which of the two the policy loss does is said, not left to a default
        expected = (
            "--policy-loss-trains-critics"
            if protocol == "paper"
            else "--no-policy-loss-trains-critics"
        )
        assert expected in sweep, sweep
    assert tree(checkout / "docs") == before
    assert f"dlreward publish {folder} --into docs/results/" in done.stdout


def test_reproduce_refuses_to_train_into_the_results(checkout):
    before = tree(checkout / "docs")
    done = reproduce(checkout, "3000", "0", RUNS="docs/results")
    assert done.returncode == 2 and "never into docs/results" in done.stderr
    assert not (checkout / "log").exists() and tree(checkout / "docs") == before
