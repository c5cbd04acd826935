"""The paper's figures and a table of the metrics, from run folders (Sect. 5, "Results").

    dlreward report runs/ --out runs/report

- `fig4_training_return.png`: the evaluation return per epoch during training, under the reward
  each agent trained on, smoothed with the exponential moving average (Fig. 4); one line per group
  of seeds (the mean over its runs, the band its 95% bootstrap interval over seeds). As in the
  paper, the magnitudes of different rewards are not directly comparable.
- `fig5a_baseline_reward.png`: the accumulated baseline reward (2) over the track position in the
  final evaluation, one line per agent (Fig. 5a); comparable across agents.
- `fig5b_speed_gap.png`: v_des - v in km/h over position (Fig. 5b); above 0 the car is slower
  than the limit, below 0 it speeds.
- `report.md`: the metrics table of `dlreward evaluate` per group, each number the mean over seeds
  with its 95% bootstrap interval (`intervals.py`), and the figures.

Runs are grouped by their full training configuration (`groups.py`): seeds of one setting are
averaged, runs of one agent with different settings are separate groups labelled by what differs,
and every legend and table row says how many runs it stands for. A figure without data says so
on the figure.

Fig. 5 and most of the table need `dlreward evaluate` to have run; without it the report holds
Fig. 4 and the convergence column only, and says so.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Optional

import numpy as np

from dlreward.experiments.config import load_config, protocol_text
from dlreward.experiments.evaluate import (
    DEFAULT_CONVERGENCE_BAND,
    DEFAULT_SMOOTHING,
    epochs_until_convergence,
    exponential_moving_average,
    find_runs,
    read_metrics,
    read_trajectory,
    summarize_runs,
)
from dlreward.experiments.groups import differing_settings, group_runs, plural
from dlreward.experiments.intervals import bootstrap_curve, bootstrap_mean

POSITION_GRID = np.linspace(0.0, 1000.0, 1001)  # m, for averaging runs over position
# (key, column title, format); every number but the counts is "mean [95% interval]"
TABLE_COLUMNS = (
    ("label", "agent", "{}"),
    ("runs", "runs", "{}"),
    ("baseline_return", "accumulated reward (2)", "{:.1f}"),
    ("speeding_steps", "speeding steps", "{:.1f}"),
    ("speeding_events", "speeding events", "{:.1f}"),
    ("max_kmh_over", "max km/h over (max over runs)", "{:.1f}"),
    ("monitor_violations", "monitor violations", "{:.1f}"),
    ("mean_kmh_below_limit", "mean v_des - v (km/h)", "{:.1f}"),
    ("reached_end", "reached end", "{:.0%}"),
    ("epochs_until_convergence", "epochs until convergence", "{:.0f}"),
    ("final_smoothed_return", "final smoothed eval return", "{:.1f}"),
)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def training_curve(runs: list, smoothing: float) -> Optional[tuple]:
    """(epochs, smoothed mean, 95% low, 95% high, runs with metrics) over the runs' common
    evaluation epochs; None if no run has any."""
    curves = [read_metrics(run) for run in runs]
    curves = [c for c in curves if c.get("epoch")]
    if not curves:
        return None
    common = sorted(set.intersection(*(set(c["epoch"]) for c in curves)))
    if not common:
        return None
    smoothed = []
    for curve in curves:
        by_epoch = dict(zip(curve["epoch"], curve["eval_return"]))
        smoothed.append(exponential_moving_average([by_epoch[e] for e in common], smoothing))
    mean, low, high = bootstrap_curve(np.array(smoothed))
    return np.array(common), mean, low, high, len(curves)


def over_position(runs: list, column: str, cumulative: bool = False) -> Optional[tuple]:
    """(the mean over runs of a trajectory column on `POSITION_GRID`, NaN past a run's end;
    the number of runs with a trajectory), or None."""
    lines = []
    for run in runs:
        if not (run / "evaluation_trajectory.csv").is_file():
            continue
        trajectory = read_trajectory(run)
        if not trajectory:
            continue
        values = np.cumsum(trajectory[column]) if cumulative else trajectory[column]
        position = trajectory["position"]
        # positions never decrease (the car cannot reverse); keep the last value at each position
        keep = np.append(np.diff(position) > 0, True)
        lines.append(np.interp(POSITION_GRID, position[keep], values[keep],
                               left=np.nan, right=np.nan))
    if not lines:
        return None
    with warnings.catch_warnings():  # positions no run reached: NaN, drawn as a gap
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(np.array(lines), axis=0) if len(lines) > 1 else lines[0]
    return mean, len(lines)


def _legend_label(group, used: int) -> str:
    """`LCR(1) (2 runs)`, or `(1 of 2 runs)` where some runs of the group have no data."""
    total = len(group.runs)
    count = plural(used, "run") if used == total else f"{used} of {plural(total, 'run')}"
    return f"{group.label} ({count})"


def draw_training_return(groups: list, path: Path, smoothing: float) -> bool:
    plt = _pyplot()
    configs = [load_config(run / "config.json") for group in groups for run in group.runs]
    epoch_sizes = {config.epoch_steps for config in configs}
    origins = {config.epoch_origin for config in configs}
    figure, axes = plt.subplots(figsize=(7, 4.2))
    drawn = False
    for group in groups:
        curve = training_curve(group.runs, smoothing)
        if curve is None:
            continue
        epochs, mean, low, high, used = curve
        (line,) = axes.plot(epochs, mean, label=_legend_label(group, used))
        if used > 1:
            axes.fill_between(epochs, low, high, color=line.get_color(), alpha=0.2)
        drawn = True
    notes = [f"{epoch_sizes.pop()} steps"] if len(epoch_sizes) == 1 else []
    learning = len(origins) == 1 and origins != {0}  # epochs counted after the warm-up
    if learning:
        notes.append(f"after {origins.pop():,} warm-up steps")
    axes.set_xlabel(("learning epoch" if learning else "epoch")
                    + (f" ({'; '.join(notes)})" if notes else ""))
    axes.set_ylabel("evaluation return (training reward)")
    axes.set_title(f"Fig. 4: accumulated reward across evaluations (EMA, w = {smoothing})")
    return _save(plt, figure, axes, path, drawn,
                 "no training evaluations yet (metrics.csv is empty: steps < one evaluation "
                 "interval?)")


def draw_over_position(groups: list, path: Path, column: str, cumulative: bool,
                       ylabel: str, title: str, zero_line: bool = False) -> bool:
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 4.2))
    drawn = False
    for group in groups:
        result = over_position(group.runs, column, cumulative)
        if result is None:
            continue
        line, used = result
        axes.plot(POSITION_GRID, line, label=_legend_label(group, used))
        drawn = True
    if zero_line:
        axes.axhline(0.0, color="black", linewidth=0.8)
    axes.set_xlim(POSITION_GRID[0], POSITION_GRID[-1])
    axes.set_xlabel("position (m)")
    axes.set_ylabel(ylabel)
    axes.set_title(title)
    return _save(plt, figure, axes, path, drawn,
                 "no evaluation trajectories yet (run `dlreward evaluate` first)")


def _save(plt, figure, axes, path: Path, drawn: bool, no_data: str) -> bool:
    """Grid, a legend if any line was drawn (else `no_data` across the axes), then write the
    PNG and free the figure."""
    axes.grid(alpha=0.3)
    if drawn:
        axes.legend()
    else:
        axes.text(0.5, 0.5, no_data, transform=axes.transAxes, ha="center", va="center",
                  wrap=True, fontsize=10, color="0.3")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return drawn


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def _cell(row: dict, key: str, pattern: str) -> str:
    """`mean [low, high]` where the row has an interval over several runs, else the value."""
    text_of = row.get(f"{key}_text")
    if text_of is not None:
        return text_of
    value = row.get(key)
    if _missing(value):
        return "n/a"
    low, high = row.get(f"{key}_low"), row.get(f"{key}_high")
    if row.get("runs", 1) > 1 and not _missing(low) and not _missing(high):
        return f"{pattern.format(value)} [{pattern.format(low)}, {pattern.format(high)}]"
    return pattern.format(value)


def _training_columns(group, smoothing: float, band: float) -> dict:
    """Convergence and final smoothed return of a group, from the runs' metrics.csv."""
    convergence, finals = [], []
    for run in group.runs:
        metrics = read_metrics(run)
        if not metrics.get("epoch"):
            continue
        convergence.append(epochs_until_convergence(metrics["epoch"], metrics["eval_return"],
                                                    smoothing, band))
        finals.append(exponential_moving_average(metrics["eval_return"], smoothing)[-1])
    columns = {}
    converged = [epoch for epoch in convergence if epoch is not None]
    estimate = bootstrap_mean(converged)
    if not convergence:
        columns["epochs_until_convergence_text"] = "n/a (no evaluations)"
    elif not converged:
        columns["epochs_until_convergence_text"] = "not converged"
    else:
        columns.update(epochs_until_convergence=estimate.mean,
                       epochs_until_convergence_low=estimate.low,
                       epochs_until_convergence_high=estimate.high)
        if len(converged) < len(convergence):
            columns["epochs_until_convergence_text"] = (
                f"{estimate.mean:.0f} ({len(converged)} of {plural(len(convergence), 'run')} "
                "converged)")
    final = bootstrap_mean(finals)
    if final is not None:
        columns.update(final_smoothed_return=final.mean, final_smoothed_return_low=final.low,
                       final_smoothed_return_high=final.high)
    return columns


def metrics_table(groups: list, smoothing: float, band: float) -> list:
    """One row per group of seeds: `dlreward evaluate`'s summary (where evaluated) and the
    training curve's convergence and final smoothed return."""
    rows = []
    for group in groups:
        # each evaluation belongs to the folder it is read from: `run` inside it names where
        # the run was when evaluated, which a copied folder (docs/results) no longer is
        evaluations = [json.loads((run / "evaluation.json").read_text()) | {"run": str(run)}
                       for run in group.runs if (run / "evaluation.json").is_file()]
        row = summarize_runs(evaluations)[0] if evaluations else {}
        row.update(label=group.label, runs=len(group.runs), evaluated_runs=len(evaluations))
        # the evaluation's intervals are over the evaluated runs: say so where that is fewer
        if 0 < len(evaluations) < len(group.runs):
            row["runs"] = f"{len(group.runs)} ({len(evaluations)} evaluated)"
        row.update(_training_columns(group, smoothing, band))
        rows.append(row)
    return rows


def training_caption(groups: list) -> str:
    """The algorithm and training protocol of the groups, in one line (`config.protocol_text`):
    one text for all, or one per group where they differ."""
    texts = {group.label: protocol_text(load_config(group.runs[0] / "config.json"))
             for group in groups}
    if len(set(texts.values())) == 1:
        return f"Training: {next(iter(texts.values()))}."
    return "Training: " + "; ".join(f"{label}: {text}" for label, text in texts.items()) + "."


def write_report(paths, out: Optional[Path] = None, smoothing: float = DEFAULT_SMOOTHING,
                 band: float = DEFAULT_CONVERGENCE_BAND) -> Path:
    """`dlreward report`: the figures and `report.md` into `out` (default `<first path>/report`)."""
    runs = find_runs(paths)
    out = Path(out) if out is not None else Path(paths[0]) / "report"
    out.mkdir(parents=True, exist_ok=True)
    groups = group_runs(runs)

    figures = {
        "fig4_training_return.png": draw_training_return(
            groups, out / "fig4_training_return.png", smoothing),
        "fig5a_baseline_reward.png": draw_over_position(
            groups, out / "fig5a_baseline_reward.png", "baseline_reward", True,
            "accumulated baseline reward (2)",
            "Fig. 5a: accumulated baseline reward in the final evaluation"),
        "fig5b_speed_gap.png": draw_over_position(
            groups, out / "fig5b_speed_gap.png", "vdes_minus_v_kmh", False,
            "v_des - v (km/h)", "Fig. 5b: distance to the speed limit", zero_line=True),
    }
    rows = metrics_table(groups, smoothing, band)
    lines = ["# Results", "", f"{plural(len(runs), 'run')} in {plural(len(groups), 'group')}:"]
    for group in groups:
        seeds = " ".join(map(str, group.seeds))
        lines.append(f"- {group.label}: {plural(len(group.runs), 'run')} (seeds {seeds})")
    varying = differing_settings(groups)
    if varying:
        lines += ["", f"**Mixed settings**: the groups were trained with different "
                      f"{', '.join(varying)} (in the labels); compare them with care."]
    lines += ["", training_caption(groups)]
    lines += ["", "Metrics of the final policy per `dlreward evaluate` (mean per episode, then "
              "the mean over runs with its 95% percentile-bootstrap interval over seeds in "
              "brackets; with 2 seeds the interval is their range). Convergence: first "
              f"evaluation epoch from which the EMA-smoothed (w = {smoothing}) evaluation return "
              f"stays within ±{band:.0%} of the smoothed curve's range of its final value, for "
              "at least 3 evaluations and a tenth of the curve; \"not converged\" otherwise.",
              ""]
    lines.append("| " + " | ".join(title for _, title, _ in TABLE_COLUMNS) + " |")
    lines.append("|" + "---|" * len(TABLE_COLUMNS))
    for row in rows:
        lines.append("| " + " | ".join(_cell(row, key, pattern)
                                       for key, _, pattern in TABLE_COLUMNS) + " |")
    missing = [row["label"] for row in rows if row["evaluated_runs"] < len(
        next(g for g in groups if g.label == row["label"]).runs)]
    if missing:
        lines += ["", f"Not evaluated (run `dlreward evaluate` first): {', '.join(missing)}."]
    lines.append("")
    for name, drawn in figures.items():
        lines += [f"![{name}]({name})" if drawn else f"{name}: no data yet.", ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out / "report.md"
