"""The paper's figures and a table of the metrics, from run folders (Sect. 5, "Results").

    dlreward report runs/ --out runs/report

- `fig4_training_return.png`: the evaluation return per epoch during training, under the reward
  each agent trained on, smoothed with the exponential moving average (Fig. 4); one line per agent
  (the mean over its runs, the band spans the runs' smoothed minimum and maximum). As in the paper,
  the magnitudes of different rewards are not directly comparable.
- `fig5a_baseline_reward.png`: the accumulated baseline reward (2) over the track position in the
  final evaluation, one line per agent (Fig. 5a); comparable across agents.
- `fig5b_speed_gap.png`: v_des - v in km/h over position (Fig. 5b); above 0 the car is slower
  than the limit, below 0 it speeds.
- `report.md`: the metrics table of `dlreward evaluate` per agent, and the figures.

Fig. 5 and most of the table need `dlreward evaluate` to have run; without it the report holds
Fig. 4 and the convergence column only, and says so.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np

from dlreward.experiments.agents import AGENTS
from dlreward.experiments.config import load_config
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

POSITION_GRID = np.linspace(0.0, 1000.0, 1001)  # m, for averaging runs over position
TABLE_COLUMNS = (
    ("label", "agent", "{}"),
    ("runs", "runs", "{}"),
    ("baseline_return", "accumulated reward (2)", "{:.1f}"),
    ("baseline_return_std", "± (runs)", "{:.1f}"),
    ("speeding_steps", "speeding steps", "{:.1f}"),
    ("speeding_events", "speeding events", "{:.1f}"),
    ("max_kmh_over", "max km/h over", "{:.1f}"),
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


def _runs_by_agent(runs: list) -> dict:
    """agent name -> its run folders, in the order of `AGENTS`."""
    agent_of = {run: load_config(run / "config.json").agent for run in runs}
    return {name: [run for run in runs if agent_of[run] == name]
            for name in AGENTS if name in agent_of.values()}


def training_curve(runs: list, smoothing: float) -> Optional[tuple]:
    """(epochs, smoothed mean, smoothed min, smoothed max) over runs, on their common epochs."""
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
    smoothed = np.array(smoothed)
    return np.array(common), smoothed.mean(axis=0), smoothed.min(axis=0), smoothed.max(axis=0)


def over_position(runs: list, column: str, cumulative: bool = False) -> Optional[np.ndarray]:
    """The mean over runs of a trajectory column on `POSITION_GRID` (NaN past a run's end)."""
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
    with np.errstate(invalid="ignore"):
        return np.nanmean(np.array(lines), axis=0) if len(lines) > 1 else lines[0]


def draw_training_return(by_agent: dict, path: Path, smoothing: float) -> bool:
    plt = _pyplot()
    epoch_sizes = {load_config(run / "config.json").epoch_steps
                   for runs in by_agent.values() for run in runs}
    figure, axes = plt.subplots(figsize=(7, 4.2))
    drawn = False
    for name, runs in by_agent.items():
        curve = training_curve(runs, smoothing)
        if curve is None:
            continue
        epochs, mean, low, high = curve
        (line,) = axes.plot(epochs, mean, label=f"{AGENTS[name].label} ({len(runs)} runs)")
        if len(runs) > 1:
            axes.fill_between(epochs, low, high, color=line.get_color(), alpha=0.2)
        drawn = True
    axes.set_xlabel("epoch" + (f" ({epoch_sizes.pop()} steps)" if len(epoch_sizes) == 1 else ""))
    axes.set_ylabel("evaluation return (training reward)")
    axes.set_title(f"Fig. 4: accumulated reward across evaluations (EMA, w = {smoothing})")
    return _save(plt, figure, axes, path, drawn)


def draw_over_position(by_agent: dict, path: Path, column: str, cumulative: bool,
                       ylabel: str, title: str, zero_line: bool = False) -> bool:
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7, 4.2))
    drawn = False
    for name, runs in by_agent.items():
        line = over_position(runs, column, cumulative)
        if line is None:
            continue
        axes.plot(POSITION_GRID, line, label=AGENTS[name].label)
        drawn = True
    if zero_line:
        axes.axhline(0.0, color="black", linewidth=0.8)
    axes.set_xlim(POSITION_GRID[0], POSITION_GRID[-1])
    axes.set_xlabel("position (m)")
    axes.set_ylabel(ylabel)
    axes.set_title(title)
    return _save(plt, figure, axes, path, drawn)


def _save(plt, figure, axes, path: Path, drawn: bool) -> bool:
    """Grid, a legend if any line was drawn, then write the PNG and free the figure."""
    axes.grid(alpha=0.3)
    if drawn:
        axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return drawn


def _format(value, pattern: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return pattern.format(value)


def metrics_table(by_agent: dict, smoothing: float, band: float) -> list:
    """One row per agent: `dlreward evaluate`'s summary (where evaluated) and the training
    curve's convergence and final smoothed return."""
    rows = []
    for name, runs in by_agent.items():
        evaluations = [json.loads((run / "evaluation.json").read_text()) for run in runs
                       if (run / "evaluation.json").is_file()]
        row = summarize_runs(evaluations)[0] if evaluations else {
            "label": AGENTS[name].label, "runs": len(runs)}
        row["runs"] = len(runs)
        convergence, finals = [], []
        for run in runs:
            metrics = read_metrics(run)
            if metrics.get("epoch"):
                convergence.append(epochs_until_convergence(
                    metrics["epoch"], metrics["eval_return"], smoothing, band))
                finals.append(exponential_moving_average(metrics["eval_return"], smoothing)[-1])
        row["epochs_until_convergence"] = float(np.mean(convergence)) if convergence else None
        row["final_smoothed_return"] = float(np.mean(finals)) if finals else None
        row["evaluated_runs"] = len(evaluations)
        rows.append(row)
    return rows


def write_report(paths, out: Optional[Path] = None, smoothing: float = DEFAULT_SMOOTHING,
                 band: float = DEFAULT_CONVERGENCE_BAND) -> Path:
    """`dlreward report`: the figures and `report.md` into `out` (default `<first path>/report`)."""
    runs = find_runs(paths)
    out = Path(out) if out is not None else Path(paths[0]) / "report"
    out.mkdir(parents=True, exist_ok=True)
    by_agent = _runs_by_agent(runs)

    figures = {
        "fig4_training_return.png": draw_training_return(
            by_agent, out / "fig4_training_return.png", smoothing),
        "fig5a_baseline_reward.png": draw_over_position(
            by_agent, out / "fig5a_baseline_reward.png", "baseline_reward", True,
            "accumulated baseline reward (2)",
            "Fig. 5a: accumulated baseline reward in the final evaluation"),
        "fig5b_speed_gap.png": draw_over_position(
            by_agent, out / "fig5b_speed_gap.png", "vdes_minus_v_kmh", False,
            "v_des - v (km/h)", "Fig. 5b: distance to the speed limit", zero_line=True),
    }
    rows = metrics_table(by_agent, smoothing, band)

    counts = ", ".join(f"{AGENTS[name].label}: {len(agent_runs)}"
                       for name, agent_runs in by_agent.items())
    lines = ["# Results", "",
             f"Runs: {len(runs)} ({counts}).",
             "Metrics of the final policy per `dlreward evaluate` (mean per episode, then mean "
             "over runs; max km/h over: the maximum). Convergence: first evaluation epoch from "
             f"which the EMA-smoothed (w = {smoothing}) evaluation return stays within "
             f"±{band:.0%} of the smoothed curve's range of its final value.", ""]
    lines.append("| " + " | ".join(title for _, title, _ in TABLE_COLUMNS) + " |")
    lines.append("|" + "---|" * len(TABLE_COLUMNS))
    for row in rows:
        lines.append("| " + " | ".join(_format(row.get(key), pattern)
                                       for key, _, pattern in TABLE_COLUMNS) + " |")
    missing = [row["label"] for row in rows if row["evaluated_runs"] < row["runs"]]
    if missing:
        lines += ["", f"Not evaluated (run `dlreward evaluate` first): {', '.join(missing)}."]
    lines.append("")
    for name, drawn in figures.items():
        if drawn:
            lines += [f"![{name}]({name})", ""]
        else:
            lines += [f"{name}: no data yet.", ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out / "report.md"
