"""Reporting results honestly (issue 10, "Fix what misleads"): convergence that can say "not
converged", intervals over seeds, runs grouped by their full configuration, counts in every
legend and row, and warnings for runs that cannot learn or be evaluated. No training here:
run folders are written by hand."""

from __future__ import annotations

import csv
import math
import dataclasses

import numpy as np
import pytest

from dlreward.experiments.config import TrainConfig, save_config
from dlreward.experiments.evaluate import epochs_until_convergence
from dlreward.experiments.groups import differing_settings, group_runs, plural
from dlreward.experiments.intervals import bootstrap_curve, bootstrap_mean
from dlreward.experiments.report import write_report
from dlreward.experiments.train import warnings_for


# ------------------------------------------------------------------------- convergence


def test_a_curve_that_settles_converges_where_it_enters_the_band():
    # no smoothing (w = 0): the band is 5% of the range 1 around the final 1; 10 evaluations
    # at 0 lie outside it, so the curve converges at its 11th evaluation
    epochs = list(range(10, 1010, 10))
    returns = [0.0] * 10 + [1.0] * 90
    assert epochs_until_convergence(epochs, returns, smoothing=0.0) == 110
    assert epochs_until_convergence(epochs, [3.0] * 100, smoothing=0.0) == 10  # flat


def test_a_curve_still_rising_at_its_end_has_not_converged():
    epochs = list(range(100))
    # band 0.05 * 99 = 4.95 around 99: only the last 5 of 100 evaluations are in it, fewer than
    # a tenth of the curve, so this is no convergence (the old rule answered epoch 95)
    assert epochs_until_convergence(epochs, [float(k) for k in epochs], smoothing=0.0) is None
    assert epochs_until_convergence([10, 20], [0.0, 1.0], smoothing=0.0) is None  # too short
    assert epochs_until_convergence([], []) is None


# -------------------------------------------------------------------------- intervals


def test_the_bootstrap_interval_of_two_seeds_is_their_range_and_of_one_is_the_value():
    # resampling 2 seeds gives the means a, (a+b)/2, b with probabilities 1/4, 1/2, 1/4: the
    # 2.5th and 97.5th percentiles are a and b
    estimate = bootstrap_mean([0.0, 10.0])
    assert (estimate.mean, estimate.low, estimate.high, estimate.runs) == (5.0, 0.0, 10.0, 2)
    single = bootstrap_mean([-3.5])
    assert (single.mean, single.low, single.high) == (-3.5, -3.5, -3.5)
    assert bootstrap_mean([]) is None and bootstrap_mean([None]) is None


def test_the_bootstrap_interval_matches_the_normal_approximation_for_many_seeds():
    values = np.random.default_rng(1).normal(2.0, 3.0, size=400)
    estimate = bootstrap_mean(values)
    half_width = 1.96 * values.std(ddof=1) / np.sqrt(values.size)  # independent: the CLT
    assert estimate.mean == pytest.approx(values.mean())
    assert estimate.high - estimate.mean == pytest.approx(half_width, rel=0.1)
    assert estimate.mean - estimate.low == pytest.approx(half_width, rel=0.1)


def test_the_curve_band_resamples_whole_runs():
    curves = np.array([[0.0, 0.0, 0.0], [2.0, 4.0, 6.0]])
    mean, low, high = bootstrap_curve(curves)
    assert mean.tolist() == [1.0, 2.0, 3.0]
    assert low.tolist() == [0.0, 0.0, 0.0] and high.tolist() == [2.0, 4.0, 6.0]


# ----------------------------------------------------------------------------- groups


def make_run(folder, returns=None, **config):
    """A run folder with its config.json and, given returns, a metrics.csv (no training)."""
    folder.mkdir(parents=True)
    save_config(TrainConfig(**config).resolved(), folder / "config.json")
    if returns is not None:
        with (folder / "metrics.csv").open("w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(["epoch", "step", "eval_return"])
            for k, value in enumerate(returns):
                writer.writerow([10 * (k + 1), 10_000 * (k + 1), value])
    return folder


def test_runs_are_seeds_only_when_every_setting_agrees(tmp_path):
    runs = [make_run(tmp_path / "a0", agent="lcr1", seed=0, steps=20_000),
            make_run(tmp_path / "a1", agent="lcr1", seed=1, steps=20_000, torch_threads=2),
            make_run(tmp_path / "b0", agent="lcr1", seed=0, steps=3_000_000),
            make_run(tmp_path / "c0", agent="baseline", seed=0, steps=20_000)]
    groups = group_runs(runs)
    assert [(g.agent, len(g.runs)) for g in groups] == [("baseline", 1), ("lcr1", 2),
                                                          ("lcr1", 1)]
    assert differing_settings(groups) == ["steps"]  # mapping, learning rate: the agents' own
    assert [g.label for g in groups] == ["Baseline [steps=20000]", "LCR(1) [steps=20000]",
                                         "LCR(1) [steps=3000000]"]
    same = group_runs(runs[:2])
    assert [g.label for g in same] == ["LCR(1)"] and same[0].seeds == [0, 1]
    assert plural(1, "run") == "1 run" and plural(2, "run") == "2 runs"


# ----------------------------------------------------------------------------- report


def test_the_report_counts_runs_and_says_what_has_not_converged(tmp_path):
    rising = [float(k) for k in range(100)]
    settled = [0.0] * 10 + [1.0] * 90
    make_run(tmp_path / "runs" / "lcr1-0", settled, agent="lcr1", seed=0)
    make_run(tmp_path / "runs" / "lcr1-1", [v + 0.5 for v in settled], agent="lcr1", seed=1)
    make_run(tmp_path / "runs" / "base-0", rising, agent="baseline", seed=0)
    make_run(tmp_path / "runs" / "pbrs-0", None, agent="pbrs2", seed=0)  # no metrics yet
    text = write_report([tmp_path / "runs"], out=tmp_path / "report").read_text()
    assert "4 runs in 3 groups:" in text
    assert "- LCR(1): 2 runs (seeds 0 1)" in text and "- Baseline: 1 run (seeds 0)" in text
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines()
            if line.startswith("| ") and "---" not in line}
    assert "not converged" in rows["Baseline"]
    assert "n/a (no evaluations)" in rows["PBRS(2)"]
    # both LCR(1) runs converge at epoch 10 * 11 ... after smoothing: whatever the epoch, both
    # seeds agree, so the interval is that epoch exactly
    converged = rows["LCR(1)"].split(" | ")[9]
    value, interval = converged.split(" [")
    assert interval == f"{value}, {value}]"
    assert "Mixed settings" not in text
    assert "fig5a_baseline_reward.png: no data yet." in text  # nothing evaluated


def test_mixed_settings_are_labelled_and_announced(tmp_path):
    make_run(tmp_path / "runs" / "a", [1.0] * 5, agent="lcr1", steps=50_000)
    make_run(tmp_path / "runs" / "b", [1.0] * 5, agent="baseline", steps=3_000_000)
    text = write_report([tmp_path / "runs"], out=tmp_path / "report").read_text()
    assert "**Mixed settings**: the groups were trained with different steps" in text
    assert "- LCR(1) [steps=50000]: 1 run" in text


# ------------------------------------------------------------------------ train warnings


def test_runs_that_cannot_learn_or_be_evaluated_are_warned_about():
    paper = TrainConfig().resolved()
    assert warnings_for(paper) == []
    short = dataclasses.replace(paper, steps=50_000)
    (warning,) = warnings_for(short)
    assert "--steps 50000 <= --learning-starts 100000" in warning and "never learns" in warning
    tiny = dataclasses.replace(paper, steps=5_000, learning_starts=1_000)
    (warning,) = warnings_for(tiny)
    assert "never evaluated" in warning and "10000 steps" in warning


def test_paper_findings_read_the_zones_of_the_track():
    """Positions and speeds made up by hand: the zone metrics of `findings` on them."""
    from dlreward.experiments.findings import first_position_reaching, most_over_in, top_speed_in

    # 50 zone to 250 m, 80 zone to 500 m, 40 zone to 750 m (the deterministic track)
    position = np.array([100.0, 260.0, 300.0, 350.0, 490.0, 510.0, 600.0, 760.0])
    speed = np.array([55.0, 60.0, 75.0, 77.0, 80.0, 49.0, 41.0, 90.0])
    limit = np.array([50.0, 80.0, 80.0, 80.0, 80.0, 40.0, 40.0, 50.0])
    trajectory = {"position": position, "speed_kmh": speed, "speed_limit_kmh": limit}
    assert first_position_reaching(trajectory, 80.0) == 350.0  # 77 >= 0.95 * 80 = 76
    assert most_over_in(trajectory, 40.0) == 9.0               # 49 at 510 m; 90 at 760 m is later
    slow = {**trajectory, "speed_kmh": np.full(8, 30.0)}
    assert math.isnan(first_position_reaching(slow, 80.0))
    assert most_over_in(slow, 40.0) == 0.0
    assert top_speed_in(trajectory, 80.0) == 80.0 and top_speed_in(slow, 40.0) == 30.0
