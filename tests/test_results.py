"""Reporting results honestly (issue 10, "Fix what misleads"): convergence that can say "not
converged", intervals over seeds, runs grouped by their full configuration, counts in every
legend and row, and warnings for runs that cannot learn or be evaluated. No training here:
run folders are written by hand."""

from __future__ import annotations

import csv
import dataclasses
import math

import gymnasium as gym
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
    runs = [
        make_run(tmp_path / "a0", agent="lcr1", seed=0, steps=20_000),
        make_run(tmp_path / "a1", agent="lcr1", seed=1, steps=20_000, torch_threads=2),
        make_run(tmp_path / "b0", agent="lcr1", seed=0, steps=3_000_000),
        make_run(tmp_path / "c0", agent="baseline", seed=0, steps=20_000),
    ]
    groups = group_runs(runs)
    assert [(g.agent, len(g.runs)) for g in groups] == [("baseline", 1), ("lcr1", 2), ("lcr1", 1)]
    assert differing_settings(groups) == ["steps"]  # mapping, learning rate: the agents' own
    assert [g.label for g in groups] == [
        "Baseline [steps=20000]",
        "LCR(1) [steps=20000]",
        "LCR(1) [steps=3000000]",
    ]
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
    rows = {
        line.split(" | ")[0].strip("| "): line
        for line in text.splitlines()
        if line.startswith("| ") and "---" not in line
    }
    assert "not converged" in rows["Baseline"]
    assert "n/a (no evaluations)" in rows["PBRS(2)"]
    # both LCR(1) runs converge at epoch 10 * 11 ... after smoothing: whatever the epoch, both
    # seeds agree, so the interval is that epoch exactly
    titles = next(line for line in text.splitlines() if line.startswith("| agent")).split(" | ")
    converged = rows["LCR(1)"].split(" | ")[titles.index("epochs until convergence")]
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
    assert most_over_in(trajectory, 40.0) == 9.0  # 49 at 510 m; 90 at 760 m is later
    slow = {**trajectory, "speed_kmh": np.full(8, 30.0)}
    assert math.isnan(first_position_reaching(slow, 80.0))
    assert most_over_in(slow, 40.0) == 0.0
    assert top_speed_in(trajectory, 80.0) == 80.0 and top_speed_in(slow, 40.0) == 30.0


# ------------------------------------------------------------- tests over seeds (verdicts)


def test_the_permutation_p_value_counts_the_splits_by_hand():
    from fractions import Fraction

    from dlreward.experiments.significance import permutation_p_value, smallest_p_value

    # pooled {0, ..., 5}, 3 against 3: C(6, 3) = 20 splits, and the difference of means is
    # (2S - 15)/3 for the first group's sum S. Observed S = 1 + 4 + 5 = 10; the splits with
    # S >= 10 are {5,4,3}, {5,4,2}, {5,4,1}, {5,3,2}: p = 4/20. With S <= 10: all but the two
    # of S >= 11 ({5,4,3}, {5,4,2}): 18/20.
    assert permutation_p_value([1, 4, 5], [0, 2, 3]) == Fraction(4, 20)
    assert permutation_p_value([1, 4, 5], [0, 2, 3], "less") == Fraction(18, 20)
    # every seed above every other: the one split of S = 12, the smallest p 3 seeds allow
    assert permutation_p_value([3, 4, 5], [0, 1, 2]) == Fraction(1, 20) == smallest_p_value(3, 3)
    assert smallest_p_value(5, 5) == Fraction(1, 252)
    # 2 against 3 from {0, ..., 4}: 10 splits, difference (5S - 20)/6 for the pair's sum S;
    # observed S = 5: the pairs with S >= 5 are (1,4), (2,3), (2,4), (3,4)
    assert permutation_p_value([2, 3], [0, 1, 4]) == Fraction(4, 10)
    # ties (the same value everywhere): every split is as extreme, p = 1 both ways
    assert permutation_p_value([0, 0, 0], [0, 0, 0]) == 1
    assert permutation_p_value([0, 0, 0], [0, 0, 0], "less") == 1
    with pytest.raises(ValueError):
        permutation_p_value([1.0, float("nan")], [0.0])


def test_the_bootstrap_of_a_difference_resamples_within_each_agent():
    from dlreward.experiments.significance import bootstrap_difference

    # the second agent's seeds all 0: the difference is the first agent's resampled mean, whose
    # extremes 1 and 6 (all three draws the same seed) each come with probability 1/27 = 3.7%
    # > 2.5%: the 95% interval is exactly [1, 6], the mean difference 3
    assert bootstrap_difference([1.0, 2.0, 6.0], [0.0, 0.0, 0.0]) == (3.0, 1.0, 6.0)
    # and one agent's 95% interval over 3 seeds is its lowest and highest seed
    estimate = bootstrap_mean([-178.1, -262.7, -194.2])
    assert (estimate.low, estimate.high) == (-262.7, -178.1)


def test_the_verdict_rule_cannot_reproduce_with_three_seeds_and_can_with_five():
    from dlreward.experiments.significance import (
        CONSISTENT,
        CONTRADICTED,
        NOT_SEEN,
        REPRODUCED,
        compare,
        comparison_verdict,
        zero_verdict,
    )

    three = compare("a", [3, 4, 5], "b", [0, 1, 2], "greater")
    assert comparison_verdict([three]) == CONSISTENT  # p = 1/20 is not < 0.05
    five = compare("a", [5, 6, 7, 8, 9], "b", [0, 1, 2, 3, 4], "greater")
    assert five.p_paper == five.smallest_p and comparison_verdict([five]) == REPRODUCED
    # an intersection: one comparison short of the threshold keeps the finding unestablished
    assert comparison_verdict([five, three]) == CONSISTENT
    backwards = compare("a", [0, 1, 2, 3, 4], "b", [5, 6, 7, 8, 9], "greater")
    assert comparison_verdict([backwards]) == CONTRADICTED
    assert comparison_verdict([five, backwards]) == CONTRADICTED
    # "less" is the paper's direction for "converges first"
    first = compare("a", [10, 20, 30, 40, 50], "b", [60, 70, 80, 90, 100], "less")
    assert comparison_verdict([first]) == REPRODUCED
    tied = compare("a", [1, 2, 3], "b", [1, 2, 3], "greater")
    assert comparison_verdict([tied]) == NOT_SEEN
    assert zero_verdict({"x": [0, 0], "y": [0.0]}) == REPRODUCED
    assert zero_verdict({"x": [0, 0], "y": [1.0]}) == CONTRADICTED


# ------------------------------------------------------------------- figures to trust


def test_bands_warmups_and_the_papers_epochs_are_named_for_what_they_are():
    from dlreward.experiments.report import _band_name, _learning_epoch_offset, _warmup_epochs

    assert "lowest to the highest seed" in _band_name(3)
    assert "lowest to the highest seed" not in _band_name(5)  # 5 seeds: a narrower interval
    from_zero = TrainConfig(
        library="jax",
        algorithm="sac",
        warmup_actions="symmetric",
        epoch_reset=False,
        epochs_after_warmup=False,
    ).resolved()
    paper = TrainConfig(library="jax").resolved()  # the paper's protocol: epochs after warm-up
    # epochs counted from step 0: the warm-up is epochs 0-100, and learning epoch 1,250 is
    # epoch 1,350 on the axis
    assert _warmup_epochs([from_zero]) == 100 and _learning_epoch_offset([from_zero]) == 100
    assert _warmup_epochs([paper]) is None and _learning_epoch_offset([paper]) == 0
    assert _learning_epoch_offset([paper, from_zero]) is None


def _trajectory(run, positions):
    """An evaluation_trajectory.csv with the given positions (the rest made up)."""
    with (run / "evaluation_trajectory.csv").open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(
            [
                "step",
                "position",
                "speed_kmh",
                "speed_limit_kmh",
                "vdes_minus_v_kmh",
                "baseline_reward",
                "reward",
                "monitor_verdict",
                "monitor_robustness",
                "monitor_atom_text",
            ]
        )
        for k, position in enumerate(positions):
            writer.writerow([k + 1, position, 30.0, 50.0, 20.0, -1.0, -1.0, 1, 0.5, "x"])


def test_a_car_that_never_moves_says_so_in_the_legend(tmp_path, monkeypatch):
    from dlreward.experiments import report

    moving = make_run(tmp_path / "runs" / "lcr1-0", agent="lcr1", seed=0)
    still = make_run(tmp_path / "runs" / "lcr1-1", agent="lcr1", seed=1)
    _trajectory(moving, [1.0 * k for k in range(1, 1001)])
    _trajectory(still, [0.0] * 1800)
    lines, used, stopped = report.position_lines([moving, still], "speed_kmh")
    assert (len(lines), used, stopped) == (1, 2, 1)
    shown = []
    monkeypatch.setattr(
        report,
        "_save",
        lambda plt, figure, axes, *rest, **kw: (
            shown.extend(axes.get_legend_handles_labels()[1]) or plt.close(figure) or True
        ),
    )
    (group,) = group_runs([moving, still])
    report.draw_over_position([group], tmp_path / "a.png", "speed_kmh", False, "y", "t")
    assert shown == ["LCR(1) (2 runs; 1 never moves: no line)"]
    shown.clear()
    (alone,) = group_runs([still])
    report.draw_over_position([alone], tmp_path / "b.png", "speed_kmh", False, "y", "t")
    assert shown == ["LCR(1) (1 run; 1 never moves: no line)"]


# ----------------------------------------------------------- the reference monitor's wrapper


class _Transitions(gym.Env):
    """A made-up environment that reports fixed (s0, s1) states: no dynamics, no numba."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self, s0, s1, length=3):
        self.s0, self.s1, self.length, self.k = s0, s1, length, 0

    def reset(self, *, seed=None, options=None):
        self.k = 0
        return np.zeros(1, np.float32), {"s0": dict(self.s0), "s1": dict(self.s0)}

    def step(self, action):
        self.k += 1
        return (
            np.zeros(1, np.float32),
            -1.0,
            self.k >= self.length,
            False,
            {"s0": dict(self.s0), "s1": dict(self.s1)},
        )


def test_the_reference_wrapper_records_one_verdict_under_the_mapping_it_is_given():
    from gymnasium.vector import SyncVectorEnv

    import dlreward
    from dlreward.experiments.wrappers import RecordVerdict, VectorRecordVerdict

    slc = dlreward.load("models/slc.mx")
    # 10 m before a 40 km/h sign at 46.8 km/h in a 50 km/h zone, accelerating (a+ = 2): with
    # Configuration 1 (d = the next limit, 40 km/h) S = (13^2 - 11.11^2)/6 + 2(0.015 + 1.3) =
    # 10.2 >= e - p = 10, so only the braking branch (a+ = -B) could hold: violated. With
    # Configuration 2 (d = the current limit, 50 km/h) S = -1.35 < 10 and v <= vdes: holds.
    s0 = {
        "position": 240.0,
        "speed": 13.0,
        "acceleration": 0.0,
        "speed_limit": 50 / 3.6,
        "next_limit": 40 / 3.6,
        "next_limit_distance": 10.0,
        "second_limit": 40 / 3.6,
        "second_limit_distance": 150.0,
    }
    s1 = s0 | {"acceleration": 2.0}
    assert not slc.slc_verdict(240.0, 13.0, 50 / 3.6, 40 / 3.6, 250.0, 2.0)
    assert slc.slc_verdict(240.0, 13.0, 50 / 3.6, 50 / 3.6, 250.0, 2.0)
    for mapping, expected in (("configuration1", False), ("configuration2", True)):
        env = RecordVerdict(_Transitions(s0, s1), slc, mapping, key="judged")
        env.reset()
        _, reward, _, _, info = env.step(np.zeros(1))
        assert info["judged"] is expected and reward == -1.0 and "monitor_verdict" not in info
        envs = VectorRecordVerdict(
            SyncVectorEnv([lambda: _Transitions(s0, s1)] * 2), slc, mapping, key="judged"
        )
        envs.reset(seed=0)
        for step in range(4):  # the episode ends at step 3; step 4 is the autoreset row
            _, rewards, _, _, infos = envs.step(np.zeros((2, 1)))
            reset_row = step == 3
            assert infos["_judged"].tolist() == [not reset_row] * 2
            if not reset_row:
                assert infos["judged"].tolist() == [expected] * 2
                assert rewards.tolist() == [-1.0, -1.0]
