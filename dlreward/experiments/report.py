"""The paper's figures and a table of the metrics, from run folders (Sect. 5, "Results").

    dlreward report runs/ --out runs/report

Every figure draws each seed as a thin line beside the thick mean over seeds, names in its
legend and caption what every line, band and mark is, and says in the legend how many runs a
line stands for (and how many of them never move, so draw no line):

- `fig4_training_return.png`: the evaluation return per epoch during training, under the reward
  each agent trained on, smoothed with the exponential moving average (Fig. 4); the band is the
  95% percentile-bootstrap interval of the mean over seeds (with 2 or 3 seeds: the lowest to the
  highest seed). Marked: the warm-up where epochs count from step 0, the learning epochs at which
  the paper reports convergence (1,250-3,000), and each agent's converged level and epoch in the
  paper (`findings.PAPER_LEVELS`). As in the paper, the magnitudes of different rewards are not
  directly comparable.
- `fig5a_baseline_reward.png`: the accumulated baseline reward (2) over the track position in the
  final evaluation (Fig. 5a); comparable across agents.
- `fig5b_speed_gap.png`: v_des - v in km/h over position (Fig. 5b); above 0 the car is slower
  than the limit, below 0 it speeds; v = 80 km/h and 95% of it drawn over the 80 km/h zone.
- `fig5c_speed.png` (not in the paper): the speed over position with the limit and 95% of
  80 km/h, where "reaches 80 km/h" is judged.
  Fig. 5a-5c mark the speed-limit signs (50/80/40/50 km/h from 0/250/500/750 m).
- `report.md`: the metrics table of `dlreward evaluate` per group, each number the mean over seeds
  with its 95% bootstrap interval (`intervals.py`), the same for the best models where runs kept
  them, and the figures with their captions.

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
import textwrap
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dlreward.envs.track import DETERMINISTIC_LIMITS_KMH, DETERMINISTIC_SIGN_POSITIONS_M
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
from dlreward.experiments.findings import PAPER_LEVELS, REACHED
from dlreward.experiments.groups import differing_settings, group_runs, plural
from dlreward.experiments.intervals import bootstrap_curve, bootstrap_mean

if TYPE_CHECKING:  # matplotlib is loaded where a figure is drawn
    from matplotlib.artist import Artist

POSITION_GRID = np.linspace(0.0, 1000.0, 1001)  # m, for averaging runs over position
NEVER_MOVES_M = 1.0  # a car whose trajectory stays within this of the start never moves
# (key, column title, format); every number but the counts is "mean [95% interval]"
TABLE_COLUMNS = (
    ("label", "agent", "{}"),
    ("runs", "runs", "{}"),
    ("baseline_return", "accumulated reward (2)", "{:.1f}"),
    ("speeding_steps", "speeding steps", "{:.1f}"),
    ("speeding_events", "speeding events", "{:.1f}"),
    ("max_kmh_over", "max km/h over (max over runs)", "{:.1f}"),
    ("reference_monitor_violations", "violations of Configuration 2's slc (every agent)", "{:.1f}"),
    ("monitor_violations", "violations of its own training monitor", "{:.1f}"),
    ("mean_kmh_below_limit", "mean v_des - v (km/h)", "{:.1f}"),
    ("reached_end", "reached end", "{:.0%}"),
    ("epochs_until_convergence", "epochs until convergence", "{:.0f}"),
    ("final_smoothed_return", "final smoothed eval return", "{:.1f}"),
)
SEED_LINE: dict[str, Any] = {"linewidth": 0.7, "alpha": 0.45}  # matplotlib line options
MEAN_LINE: dict[str, Any] = {"linewidth": 2.0}
BAND_ALPHA = 0.15
CAPTION_FONT = 7.5
PAPER_SPAN_COLOR = "#f2e3b3"
FIGURE_SIZE = (11, 6.4)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def training_curves(runs: list, smoothing: float) -> tuple | None:
    """(epochs, smoothed curves: runs x epochs) over the runs' common evaluation epochs; None if
    no run has any."""
    curves = [read_metrics(run) for run in runs]
    curves = [c for c in curves if c.get("epoch")]
    if not curves:
        return None
    common = sorted(set.intersection(*(set(c["epoch"]) for c in curves)))
    if not common:
        return None
    smoothed = []
    for curve in curves:
        by_epoch = dict(zip(curve["epoch"], curve["eval_return"], strict=True))
        smoothed.append(exponential_moving_average([by_epoch[e] for e in common], smoothing))
    return np.array(common), np.array(smoothed)


def position_lines(runs: list, column: str, cumulative: bool = False) -> tuple:
    """(each moving run's trajectory column on `POSITION_GRID`, NaN where it was not; the number
    of runs with a trajectory; how many of them never move, so draw no line)."""
    lines, used, still = [], 0, 0
    for run in runs:
        if not (run / "evaluation_trajectory.csv").is_file():
            continue
        trajectory = read_trajectory(run)
        if not trajectory:
            continue
        used += 1
        position = trajectory["position"]
        if position.max() - position.min() < NEVER_MOVES_M:
            still += 1
            continue
        values = np.cumsum(trajectory[column]) if cumulative else trajectory[column]
        # positions never decrease (the car cannot reverse); keep the last value at each position
        keep = np.append(np.diff(position) > 0, True)
        lines.append(
            np.interp(POSITION_GRID, position[keep], values[keep], left=np.nan, right=np.nan)
        )
    return lines, used, still


def _nanmean(lines: list) -> np.ndarray:
    with warnings.catch_warnings():  # positions no run reached: NaN, drawn as a gap
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(np.array(lines), axis=0) if len(lines) > 1 else lines[0]


def _legend_label(group, used: int, still: int = 0) -> str:
    """`LCR(1) (2 runs)`, `(1 of 2 runs)` where some runs of the group have no data, and how many
    cars never move (they draw no line)."""
    total = len(group.runs)
    count = plural(used, "run") if used == total else f"{used} of {plural(total, 'run')}"
    if still:
        count += (
            f"; {still} never moves: no line" if still == 1 else f"; {still} never move: no line"
        )
    return f"{group.label} ({count})"


def _warmup_epochs(configs: list) -> float | None:
    """Where epochs count from step 0, the warm-up's length in epochs (the same for every run),
    else None (epochs counted after the warm-up, or runs that differ)."""
    spans = {(c.learning_starts / c.epoch_steps) if c.epoch_origin == 0 else None for c in configs}
    if len(spans) != 1:
        return None
    span = spans.pop()
    return span if span else None


def _learning_epoch_offset(configs: list) -> float | None:
    """What to add to a learning epoch (the paper's count) to place it on these runs' epoch
    axis; None where the runs count differently."""
    offsets = {(c.learning_starts - c.epoch_origin) / c.epoch_steps for c in configs}
    return offsets.pop() if len(offsets) == 1 else None


def draw_training_return(groups: list, path: Path, smoothing: float) -> bool:
    """Fig. 4: each group's EMA-smoothed evaluation return over epochs, mean and seeds, with the
    warm-up and the paper's convergence marked."""
    plt = _pyplot()
    configs = [load_config(run / "config.json") for group in groups for run in group.runs]
    figure, axes = plt.subplots(figsize=FIGURE_SIZE)
    offset = _learning_epoch_offset(configs)
    drawn, most_seeds, last_epoch = _draw_return_curves(axes, groups, smoothing, offset)
    handles = _mark_warmup_and_paper(axes, configs, offset if drawn else None, last_epoch)
    if drawn:
        handles += _seed_legend(most_seeds)
    axes.set_xlabel(_epoch_label(configs))
    axes.set_ylabel("evaluation return (training reward)")
    axes.set_title(f"Fig. 4: accumulated reward across evaluations (EMA, w = {smoothing})")
    caption = (
        "Thick: the mean over seeds of each agent's EMA-smoothed evaluation return, in its "
        "own training reward (not comparable across agents); thin: each seed; "
        + (f"band: {_band_name(most_seeds)}." if most_seeds > 1 else "one seed: no band.")
    )
    return _save(
        plt,
        figure,
        axes,
        path,
        drawn,
        "no training evaluations yet (metrics.csv is empty: steps < one evaluation interval?)",
        handles,
        caption,
    )


def _draw_return_curves(axes, groups: list, smoothing: float, offset) -> tuple:
    """Each group's mean curve, its seeds' thin curves and band, and its paper level (a star,
    where the epochs line up with the paper's: `offset`); (any drawn, most seeds, last epoch)."""
    drawn, most_seeds, last_epoch = False, 0, 0.0
    for group in groups:
        found = training_curves(group.runs, smoothing)
        if found is None:
            continue
        epochs, curves = found
        mean, low, high = bootstrap_curve(curves)
        (line,) = axes.plot(epochs, mean, label=_legend_label(group, len(curves)), **MEAN_LINE)
        color = line.get_color()
        for curve in curves:
            axes.plot(epochs, curve, color=color, **SEED_LINE)
        if len(curves) > 1:
            axes.fill_between(epochs, low, high, color=color, alpha=BAND_ALPHA, linewidth=0)
        if offset is not None and group.agent in PAPER_LEVELS:
            level, epoch = PAPER_LEVELS[group.agent]
            axes.plot(
                [epoch + offset],
                [level],
                marker="*",
                markersize=13,
                color=color,
                markeredgecolor="black",
                linestyle="none",
            )
        drawn, most_seeds = True, max(most_seeds, len(curves))
        last_epoch = max(last_epoch, float(epochs[-1]))
    return drawn, most_seeds, last_epoch


def _mark_warmup_and_paper(axes, configs: list, offset, last_epoch: float) -> list:
    """Shade the warm-up and (with an `offset` onto the paper's learning epochs) the paper's
    convergence span; their legend handles."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Artist] = []
    warmup = _warmup_epochs(configs)
    if warmup:
        axes.axvspan(0, warmup, color="0.6", alpha=0.25, linewidth=0)
        handles.append(
            Patch(
                color="0.6",
                alpha=0.25,
                label=f"warm-up: epochs 0-{warmup:.0f} (random actions, no learning)",
            )
        )
    if offset is None:
        return handles
    first = min(epoch for _, epoch in PAPER_LEVELS.values())
    last = max(epoch for _, epoch in PAPER_LEVELS.values())
    if last_epoch < first + offset:  # a short run: its epochs, not the paper's 3,000
        axes.set_xlim(0, last_epoch * 1.02)
        handles.append(
            Patch(
                color="none",
                label=f"the paper's convergence (learning epochs "
                f"{first:,}-{last:,}) lies beyond these "
                f"runs' {last_epoch:,.0f} epochs",
            )
        )
        return handles
    axes.axvspan(first + offset, last + offset, color=PAPER_SPAN_COLOR, alpha=0.35, linewidth=0)
    shift = f", here epochs {first + offset:,.0f}-{last + offset:,.0f}" if offset else ""
    handles.append(
        Patch(
            color=PAPER_SPAN_COLOR,
            alpha=0.35,
            label=f"the paper's convergence: learning epochs {first:,}-{last:,}{shift}",
        )
    )
    handles.append(
        Line2D(
            [],
            [],
            marker="*",
            markersize=11,
            color="0.5",
            markeredgecolor="black",
            linestyle="none",
            label="the paper's converged level and epoch, per agent",
        )
    )
    axes.set_xlim(0, max(last_epoch, last + offset) * 1.02)
    return handles


def _seed_legend(most_seeds: int) -> list:
    """Legend handles for the thin seed curves and (with several seeds) the band."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Artist] = [Line2D([], [], color="0.3", label="thin: each seed", **SEED_LINE)]
    if most_seeds > 1:
        handles.append(
            Patch(color="0.3", alpha=BAND_ALPHA, label="band: " + _band_name(most_seeds))
        )
    return handles


def _epoch_label(configs: list) -> str:
    """The x axis: learning epochs where every run counts its epochs after the warm-up, with
    the epoch size where the runs share one."""
    epoch_sizes = {config.epoch_steps for config in configs}
    origins = {config.epoch_origin for config in configs}
    notes = [f"{epoch_sizes.pop()} steps"] if len(epoch_sizes) == 1 else []
    learning = len(origins) == 1 and origins != {0}  # epochs counted after the warm-up
    if learning:
        notes.append(f"after {origins.pop():,} warm-up steps")
    return ("learning epoch" if learning else "epoch") + (f" ({'; '.join(notes)})" if notes else "")


def _band_name(seeds: int) -> str:
    """What the band of a curve over `seeds` seeds is, in words."""
    name = "95% percentile-bootstrap interval of the mean over seeds"
    if seeds <= 3:  # each extreme seed is resampled n times running with probability > 2.5%
        name += f" (with {seeds} seeds: the lowest to the highest seed)"
    return name


ZONE_EDGES_M = tuple(DETERMINISTIC_SIGN_POSITIONS_M) + (POSITION_GRID[-1],)


def _draw_zones(axes, speed_gap: bool) -> list:
    """The deterministic track's speed-limit zones; in Fig. 5b also v = 80 km/h and 95% of it
    over the 80 km/h zone. Returns legend handles."""
    from matplotlib.lines import Line2D

    for edge in DETERMINISTIC_SIGN_POSITIONS_M[1:]:
        axes.axvline(edge, color="0.35", linestyle=":", linewidth=1.0)
    for k, limit in enumerate(DETERMINISTIC_LIMITS_KMH):
        middle = (ZONE_EDGES_M[k] + ZONE_EDGES_M[k + 1]) / 2
        axes.text(
            middle,
            1.01,
            f"{limit:.0f} km/h",
            transform=axes.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
            color="0.25",
        )
    handles = [Line2D([], [], color="0.35", linestyle=":", label="speed-limit sign (zone edge)")]
    if speed_gap:
        k = DETERMINISTIC_LIMITS_KMH.index(80.0)
        start, end = ZONE_EDGES_M[k], ZONE_EDGES_M[k + 1]
        reached = (1.0 - REACHED) * 80.0  # v_des - v at 95% of 80 km/h
        axes.hlines(0.0, start, end, color="black", linewidth=1.6)
        axes.hlines(reached, start, end, color="black", linewidth=1.2, linestyle="--")
        handles += [
            Line2D(
                [],
                [],
                color="black",
                linewidth=1.6,
                label="v = v_des (in the 80 km/h zone: 80 km/h)",
            ),
            Line2D(
                [],
                [],
                color="black",
                linewidth=1.2,
                linestyle="--",
                label=f"{REACHED:.0%} of 80 km/h (v = {REACHED * 80:.0f} km/h)",
            ),
        ]
    return handles


def draw_over_position(
    groups: list,
    path: Path,
    column: str,
    cumulative: bool,
    ylabel: str,
    title: str,
    zero_line: bool = False,
    speed_gap: bool = False,
    caption: str = "",
) -> bool:
    from matplotlib.lines import Line2D

    plt = _pyplot()
    figure, axes = plt.subplots(figsize=FIGURE_SIZE)
    drawn = False
    for group in groups:
        lines, used, still = position_lines(group.runs, column, cumulative)
        if not used:
            continue
        label = _legend_label(group, used, still)
        if not lines:  # every car of the group stands still: a legend entry that says so
            axes.plot([], [], label=label, **MEAN_LINE)
            drawn = True
            continue
        (line,) = axes.plot(POSITION_GRID, _nanmean(lines), label=label, **MEAN_LINE)
        for each in lines:
            axes.plot(POSITION_GRID, each, color=line.get_color(), **SEED_LINE)
        drawn = True
    if zero_line:
        axes.axhline(0.0, color="black", linewidth=0.8)
    handles = _draw_zones(axes, speed_gap)
    if drawn:
        handles.append(Line2D([], [], color="0.3", label="thin: each seed", **SEED_LINE))
    axes.set_xlim(POSITION_GRID[0], POSITION_GRID[-1])
    axes.set_xlabel("position (m)")
    axes.set_ylabel(ylabel)
    axes.set_title(title, pad=16)
    return _save(
        plt,
        figure,
        axes,
        path,
        drawn,
        "no evaluation trajectories yet (run `dlreward evaluate` first)",
        handles,
        caption,
    )


def _save(
    plt, figure, axes, path: Path, drawn: bool, no_data: str, extra_handles=(), caption: str = ""
) -> bool:
    """Grid, a legend if any line was drawn (else `no_data` across the axes) beside the axes,
    the caption under them, then write the PNG and free the figure."""
    axes.grid(alpha=0.3)
    if drawn:
        handles, _ = axes.get_legend_handles_labels()
        axes.legend(
            handles=handles + list(extra_handles),
            loc="upper center",
            bbox_to_anchor=(0.5, -0.12),
            ncol=2,
            fontsize=8,
            frameon=False,
        )
    else:
        axes.text(
            0.5,
            0.5,
            no_data,
            transform=axes.transAxes,
            ha="center",
            va="center",
            wrap=True,
            fontsize=10,
            color="0.3",
        )
    figure.tight_layout(rect=(0, 0.05 if caption else 0, 1, 1))
    if caption:
        figure.text(
            0.01,
            0.01,
            textwrap.fill(caption, 190),
            fontsize=CAPTION_FONT,
            color="0.2",
            va="bottom",
            ha="left",
        )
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
        convergence.append(
            epochs_until_convergence(metrics["epoch"], metrics["eval_return"], smoothing, band)
        )
        finals.append(exponential_moving_average(metrics["eval_return"], smoothing)[-1])
    columns: dict[str, object] = {}
    converged = [epoch for epoch in convergence if epoch is not None]
    estimate = bootstrap_mean(converged)
    if not convergence:
        columns["epochs_until_convergence_text"] = "n/a (no evaluations)"
    elif not converged:
        columns["epochs_until_convergence_text"] = "not converged"
    else:
        assert estimate is not None  # of a non-empty sample
        columns.update(
            epochs_until_convergence=estimate.mean,
            epochs_until_convergence_low=estimate.low,
            epochs_until_convergence_high=estimate.high,
        )
        if len(converged) < len(convergence):
            columns["epochs_until_convergence_text"] = (
                f"{estimate.mean:.0f} ({len(converged)} of {plural(len(convergence), 'run')} "
                "converged)"
            )
    final = bootstrap_mean(finals)
    if final is not None:
        columns.update(
            final_smoothed_return=final.mean,
            final_smoothed_return_low=final.low,
            final_smoothed_return_high=final.high,
        )
    return columns


def metrics_table(groups: list, smoothing: float, band: float) -> list:
    """One row per group of seeds: `dlreward evaluate`'s summary (where evaluated) and the
    training curve's convergence and final smoothed return."""
    rows = []
    for group in groups:
        # each evaluation belongs to the folder it is read from: `run` inside it names where
        # the run was when evaluated, which a copied folder (docs/results) no longer is
        evaluations = [
            json.loads((run / "evaluation.json").read_text()) | {"run": str(run)}
            for run in group.runs
            if (run / "evaluation.json").is_file()
        ]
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
    texts = {
        group.label: protocol_text(load_config(group.runs[0] / "config.json")) for group in groups
    }
    if len(set(texts.values())) == 1:
        return f"Training: {next(iter(texts.values()))}."
    return "Training: " + "; ".join(f"{label}: {text}" for label, text in texts.items()) + "."


FIGURE_CAPTIONS = {
    "fig4_training_return.png": (
        "Fig. 4. Thick lines: each agent's mean over seeds of the EMA-smoothed evaluation return, "
        "in its own training reward (so not comparable across agents); thin lines: each seed; "
        "band: the 95% percentile-bootstrap interval of the mean over seeds (with 2 or 3 seeds "
        "that is the lowest to the highest seed). Grey: the warm-up, where epochs count from step "
        "0. Shaded (yellow): the learning epochs at which the paper reports convergence "
        "(1,250-3,000); stars: the paper's converged level and epoch per agent."
    ),
    "fig5a_baseline_reward.png": (
        "Fig. 5a. Accumulated baseline reward (2) over position in the final policy's evaluation "
        "episode, comparable across agents. Thick: the mean over seeds; thin: each seed (no band). "
        "Dotted: the speed-limit signs, with each zone's limit above the plot (the 80 km/h line "
        "and its 95% are in Fig. 5b and the speed plot: this axis is reward)."
    ),
    "fig5b_speed_gap.png": (
        "Fig. 5b. v_des - v over position (above 0: slower than the limit; below 0: speeding). "
        "Thick: the mean over seeds; thin: each seed (no band; a mean hides single runs' "
        "overshoots). In the 80 km/h zone the solid line is v = 80 km/h and the dashed one 95% of "
        'it (76 km/h), the threshold of "reaches 80 km/h" in `findings.md`.'
    ),
    "fig5c_speed.png": (
        "Not a figure of the paper: the speed itself over position, the view the finding on "
        'LCRS(2) ("reaches 80 km/h late") is judged in. Thick: the mean over seeds; thin: each '
        "seed; black: the limit; dashed: 95% of 80 km/h."
    ),
}


def draw_speed(groups: list, path: Path) -> bool:
    """Speed over position (not in the paper) with the limit and 95% of 80 km/h."""
    from matplotlib.lines import Line2D

    plt = _pyplot()
    figure, axes = plt.subplots(figsize=FIGURE_SIZE)
    drawn = False
    for group in groups:
        lines, used, still = position_lines(group.runs, "speed_kmh")
        if not used:
            continue
        label = _legend_label(group, used, still)
        if not lines:
            axes.plot([], [], label=label, **MEAN_LINE)
            drawn = True
            continue
        (line,) = axes.plot(POSITION_GRID, _nanmean(lines), label=label, **MEAN_LINE)
        for each in lines:
            axes.plot(POSITION_GRID, each, color=line.get_color(), **SEED_LINE)
        drawn = True
    edges = list(ZONE_EDGES_M)
    limits = list(DETERMINISTIC_LIMITS_KMH)
    axes.step(edges, limits + limits[-1:], where="post", color="black", linewidth=1.4)
    k = DETERMINISTIC_LIMITS_KMH.index(80.0)
    axes.hlines(
        REACHED * 80.0, edges[k], edges[k + 1], color="black", linestyle="--", linewidth=1.2
    )
    handles = _draw_zones(axes, speed_gap=False)
    handles += [
        Line2D([], [], color="black", linewidth=1.4, label="speed limit"),
        Line2D(
            [],
            [],
            color="black",
            linestyle="--",
            linewidth=1.2,
            label=f"{REACHED:.0%} of 80 km/h ({REACHED * 80:.0f} km/h)",
        ),
    ]
    if drawn:
        handles.append(Line2D([], [], color="0.3", label="thin: each seed", **SEED_LINE))
    axes.set_xlim(POSITION_GRID[0], POSITION_GRID[-1])
    axes.set_ylim(bottom=0)
    axes.set_xlabel("position (m)")
    axes.set_ylabel("speed (km/h)")
    axes.set_title("Speed over position in the final evaluation (not in the paper)", pad=16)
    return _save(
        plt,
        figure,
        axes,
        path,
        drawn,
        "no evaluation trajectories yet (run `dlreward evaluate` first)",
        handles,
        FIGURE_CAPTIONS["fig5c_speed.png"],
    )


def _table(rows: list) -> list:
    lines = [
        "| " + " | ".join(title for _, title, _ in TABLE_COLUMNS) + " |",
        "|" + "---|" * len(TABLE_COLUMNS),
    ]
    for row in rows:
        lines.append(
            "| " + " | ".join(_cell(row, key, pattern) for key, _, pattern in TABLE_COLUMNS) + " |"
        )
    return lines


def best_table(groups: list) -> list:
    """`dlreward evaluate`'s summary of the best models (`evaluation_best.json`), one row per
    group that kept them; [] where none did."""
    rows = []
    for group in groups:
        evaluations = [
            json.loads((run / "evaluation_best.json").read_text()) | {"run": str(run)}
            for run in group.runs
            if (run / "evaluation_best.json").is_file()
        ]
        if not evaluations:
            continue
        row = summarize_runs(evaluations)[0]
        epochs = [e.get("best_epoch") for e in evaluations]
        row.update(
            label=group.label,
            runs=len(evaluations),
            epochs_until_convergence_text="n/a (best model)",
            final_smoothed_return_text="best at epochs "
            + ", ".join("?" if e is None else str(e) for e in epochs),
        )
        rows.append(row)
    return rows


def write_report(
    paths,
    out: Path | None = None,
    smoothing: float = DEFAULT_SMOOTHING,
    band: float = DEFAULT_CONVERGENCE_BAND,
) -> Path:
    """`dlreward report`: the figures and `report.md` into `out` (default `<first path>/report`)."""
    runs = find_runs(paths)
    out = Path(out) if out is not None else Path(paths[0]) / "report"
    out.mkdir(parents=True, exist_ok=True)
    groups = group_runs(runs)

    figures = {
        "fig4_training_return.png": draw_training_return(
            groups, out / "fig4_training_return.png", smoothing
        ),
        "fig5a_baseline_reward.png": draw_over_position(
            groups,
            out / "fig5a_baseline_reward.png",
            "baseline_reward",
            True,
            "accumulated baseline reward (2)",
            "Fig. 5a: accumulated baseline reward in the final evaluation",
            caption=FIGURE_CAPTIONS["fig5a_baseline_reward.png"],
        ),
        "fig5b_speed_gap.png": draw_over_position(
            groups,
            out / "fig5b_speed_gap.png",
            "vdes_minus_v_kmh",
            False,
            "v_des - v (km/h)",
            "Fig. 5b: distance to the speed limit",
            zero_line=True,
            speed_gap=True,
            caption=FIGURE_CAPTIONS["fig5b_speed_gap.png"],
        ),
        "fig5c_speed.png": draw_speed(groups, out / "fig5c_speed.png"),
    }
    rows = metrics_table(groups, smoothing, band)
    lines = ["# Results", "", f"{plural(len(runs), 'run')} in {plural(len(groups), 'group')}:"]
    for group in groups:
        seeds = " ".join(map(str, group.seeds))
        lines.append(f"- {group.label}: {plural(len(group.runs), 'run')} (seeds {seeds})")
    varying = differing_settings(groups)
    if varying:
        lines += [
            "",
            f"**Mixed settings**: the groups were trained with different "
            f"{', '.join(varying)} (in the labels); compare them with care.",
        ]
    lines += ["", training_caption(groups)]
    lines += [
        "",
        "Metrics of the final policy per `dlreward evaluate` (mean per episode, then "
        "the mean over runs with its 95% percentile-bootstrap interval over seeds in "
        "brackets; with 2 or 3 seeds that interval is just the lowest and highest seed). "
        "Monitor violations are steps per episode, under one monitor for every agent "
        "(Configuration 2's slc, the monitor of the paper's finding on LCR(2) and "
        "PBRS(2)) and under the agent's own training mapping (the baseline's: "
        "Configuration 1, which it does not train on). Convergence: first "
        f"evaluation epoch from which the EMA-smoothed (w = {smoothing}) evaluation return "
        f"stays within ±{band:.0%} of the smoothed curve's range of its final value, for "
        'at least 3 evaluations and a tenth of the curve; "not converged" otherwise.',
        "",
    ]
    lines += _table(rows)
    missing = [
        row["label"]
        for row in rows
        if row["evaluated_runs"] < len(next(g for g in groups if g.label == row["label"]).runs)
    ]
    if missing:
        lines += ["", f"Not evaluated (run `dlreward evaluate` first): {', '.join(missing)}."]
    best = best_table(groups)
    if best:
        lines += [
            "",
            "The policies of each run's best training evaluation (`best_model.npz`, "
            "as the paper's training code keeps them), evaluated the same way:",
            "",
        ]
        lines += _table(best)
    lines.append("")
    for name, drawn in figures.items():
        lines += [f"![{name}]({name})" if drawn else f"{name}: no data yet.", ""]
        if drawn:
            lines += [FIGURE_CAPTIONS[name], ""]
    (out / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return out / "report.md"
