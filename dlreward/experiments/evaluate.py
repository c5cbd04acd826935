"""Scoring trained agents as the paper's Sect. 5 ("Evaluation metrics") does.

For every run folder: run the deterministic policy for several evaluation episodes and measure

- the accumulated baseline reward (2), whatever reward the agent trained on;
- speed-limit violations: steps with v > v_lim (as r_safe counts them), events (maximal runs of
  such steps) and the largest excess in km/h;
- monitor violations under one reference monitor for every agent (`reference_monitor_violations`:
  steps whose transition (s0, s1) violates Configuration 2's slc, the monitor of the paper's
  finding "LCR(2) and PBRS(2) do not violate the monitor"), recorded by `VectorRecordVerdict`
  under that mapping whatever mapping the agent trained with; and, as a second column, under the
  agent's own training monitor (`monitor_violations`: its own mapping, the baseline agent's
  Configuration 1, on which it did not train). Counts under different monitors are not
  comparable across agents; the reference column is;
- the mean of v_des - v over the episode's steps, in km/h (positive: slower than the limit);
- epochs until convergence, from the training curve in `metrics.csv`: the first evaluation epoch
  from which the smoothed evaluation return stays within a band of its final value. Smoothing is
  the exponential moving average of Fig. 4 (s_0 = x_0, s_k = w s_(k-1) + (1 - w) x_k, w = 0.9);
  the band is ±5 % of the range (max - min) of the smoothed curve. A range-relative band does not
  depend on the reward's scale or sign, which differ between agents. A curve has converged only
  if it then stays in the band for at least 3 evaluations and a tenth of the curve; one that is
  still rising or falling at its end has "not converged" (None), whatever its last epoch.

Episodes are run on a `gymnasium.vector` environment, one sub-environment per episode, with the
vector wrappers: one batched policy call per time step for all episodes.

Files: `<run>/evaluation.json` (per-episode and mean metrics, and `reference_monitor`: the model,
mapping, monitor and source hash of the reference monitor), `<run>/evaluation_trajectory.csv`
(the first episode step by step, for Fig. 5; its last column `reference_monitor_verdict` is the
reference monitor's verdict), and in the output folder `evaluation.csv` (one row
per run) and `evaluation_summary.csv` / `.json` (one row per agent, over its runs), all of the
final policy. A run that also kept the policy of its best training evaluation (`best_model.npz`,
`--library jax`, as the paper's training code keeps its best model) has it evaluated the same
way into `<run>/evaluation_best.json` and `evaluation_best_trajectory.csv`, its metrics in
`best_*` columns of `evaluation.csv` and its summary in `evaluation_best_summary.csv` / `.json`;
runs without one have none of these.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dlreward.binding import BoundMonitor, load_reward_module
from dlreward.experiments.agents import AGENTS, make_vector_env
from dlreward.experiments.config import ExperimentError, load_config, resolve_model_path
from dlreward.experiments.groups import group_runs
from dlreward.experiments.intervals import bootstrap_mean
from dlreward.experiments.sac import load_sac, numerics
from dlreward.experiments.wrappers import VectorRecordVerdict
from dlreward.mappings import load_mapping

KMH_PER_MS = 3.6
EVALUATION_SEED_OFFSET = 1_000_000  # evaluation episodes never reuse a training seed
DEFAULT_SMOOTHING = 0.9
DEFAULT_CONVERGENCE_BAND = 0.05
MIN_SETTLED_EVALUATIONS = 3  # a converged curve stays in its band this long at least ...
MIN_SETTLED_FRACTION = 0.1  # ... and for this fraction of its evaluations
STEP_KEYS = (
    "position",
    "speed",
    "speed_limit",
    "baseline_reward",
    "monitor_verdict",
    "monitor_robustness",
    "monitor_atom_text",
)
# The reference monitor: one monitor under one mapping for every agent (`VectorRecordVerdict`)
REFERENCE_MODEL = "models/slc.mx"
REFERENCE_MAPPING = "configuration2"
REFERENCE_KEY = "reference_monitor_verdict"
OPTIONAL_STEP_KEYS = (REFERENCE_KEY,)  # recorded where the environment reports them
# metrics whose aggregate over episodes or runs is the maximum, not the mean
MAXIMUM_METRICS = ("max_kmh_over",)


# --- running episodes ---------------------------------------------------------------------------
@dataclass
class Episode:
    """One evaluation episode, step by step (arrays of equal length)."""

    training_return: float  # return under the reward the agent trained on
    terminated: bool  # reached the end of the track (not cut by the time limit)
    steps: dict  # STEP_KEYS + "reward" -> array over the episode's steps

    @property
    def length(self) -> int:
        return len(self.steps["reward"])


def run_episodes(policy: Callable, envs, seed: int) -> list:
    """Run the first episode of every sub-environment of `envs` with `policy(observations)`."""
    count = envs.num_envs
    observations, _ = envs.reset(seed=[seed + i for i in range(count)])
    finished = np.zeros(count, dtype=bool)
    terminated_at_end = np.zeros(count, dtype=bool)
    records: list[dict[str, list]] = [
        {key: [] for key in STEP_KEYS + ("reward",)} for _ in range(count)
    ]
    while not finished.all():
        observations, rewards, terminations, truncations, infos = envs.step(policy(observations))
        keys = STEP_KEYS + tuple(key for key in OPTIONAL_STEP_KEYS if key in infos)
        for row in np.flatnonzero(~finished):
            for key in keys:
                records[row].setdefault(key, []).append(infos[key][row])
            records[row]["reward"].append(rewards[row])
        terminated_at_end |= terminations & ~finished
        finished |= terminations | truncations
    episodes = []
    for index in range(count):
        steps = {key: np.asarray(values) for key, values in records[index].items()}
        episodes.append(
            Episode(float(steps["reward"].sum()), bool(terminated_at_end[index]), steps)
        )
    return episodes


def deterministic_policy(model) -> Callable:
    """The SAC actor's mean action (what the paper evaluates)."""
    return lambda observations: model.predict(observations, deterministic=True)[0]


# --- metrics ------------------------------------------------------------------------------------
def episode_metrics(episode: Episode) -> dict:
    steps = episode.steps
    excess_kmh = (steps["speed"] - steps["speed_limit"]) * KMH_PER_MS
    speeding = steps["speed"] > steps["speed_limit"]
    violated = ~steps["monitor_verdict"].astype(bool)
    speeding_starts = speeding & ~np.concatenate(([False], speeding[:-1]))
    metrics = {
        "training_return": episode.training_return,
        "baseline_return": float(steps["baseline_reward"].sum()),
        "episode_steps": episode.length,
        "reached_end": float(episode.terminated),
        "speeding_steps": int(speeding.sum()),
        "speeding_events": int(speeding_starts.sum()),
        "max_kmh_over": float(max(0.0, excess_kmh.max())),
        "monitor_violations": int(violated.sum()),
        "mean_kmh_below_limit": float(-excess_kmh.mean()),
    }
    if REFERENCE_KEY in steps:  # the reference monitor, where `play` recorded it
        metrics["reference_monitor_violations"] = int((~steps[REFERENCE_KEY].astype(bool)).sum())
    return metrics


def aggregate(rows: list) -> dict:
    """Mean of every metric over `rows` (the maximum for `MAXIMUM_METRICS`), plus the standard
    deviation of the returns."""
    result: dict[str, float | None] = {}
    for key in rows[0]:
        values = [row[key] for row in rows if row[key] is not None]
        if not values:
            result[key] = None
        elif key in MAXIMUM_METRICS:
            result[key] = float(max(values))
        else:
            result[key] = float(np.mean(values))
    for key in ("training_return", "baseline_return"):
        if key in rows[0]:
            result[f"{key}_std"] = float(np.std([row[key] for row in rows]))
    return result


def violation_atoms(episodes: list) -> dict:
    """How often each atom decided a violated monitor (the atom to blame), over all episodes."""
    counts: Counter[object] = Counter()
    for episode in episodes:
        violated = ~episode.steps["monitor_verdict"].astype(bool)
        counts.update(episode.steps["monitor_atom_text"][violated].tolist())
    return dict(counts.most_common())


def exponential_moving_average(values, smoothing: float = DEFAULT_SMOOTHING) -> np.ndarray:
    """s_0 = x_0, s_k = w s_(k-1) + (1 - w) x_k (Fig. 4's smoothing)."""
    smoothed = np.empty(len(values))
    for k, value in enumerate(values):
        smoothed[k] = value if k == 0 else smoothing * smoothed[k - 1] + (1 - smoothing) * value
    return smoothed


def epochs_until_convergence(
    epochs, returns, smoothing: float = DEFAULT_SMOOTHING, band: float = DEFAULT_CONVERGENCE_BAND
) -> int | None:
    """The first evaluation epoch from which the smoothed return stays within ±band*(range of the
    smoothed curve) of its final value, if it stays there for at least `MIN_SETTLED_EVALUATIONS`
    evaluations and `MIN_SETTLED_FRACTION` of the curve; None when it has not converged (also
    for no evaluations: `read_metrics` tells those apart)."""
    count = len(returns)
    if count == 0:
        return None
    smoothed = exponential_moving_average(returns, smoothing)
    width = band * (smoothed.max() - smoothed.min())
    outside = np.flatnonzero(np.abs(smoothed - smoothed[-1]) > width)
    first_inside = 0 if len(outside) == 0 else int(outside[-1]) + 1
    settled = count - first_inside
    if settled < max(MIN_SETTLED_EVALUATIONS, math.ceil(MIN_SETTLED_FRACTION * count)):
        return None
    return int(epochs[first_inside])


def convergence_text(result: dict) -> str:
    if not result.get("evaluations"):
        return "no training evaluations (convergence n/a)"
    epoch = result["epochs_until_convergence"]
    return "not converged" if epoch is None else f"converged at epoch {epoch}"


def read_metrics(run: Path) -> dict:
    """`metrics.csv` of a run as columns of floats (empty lists if there is none yet)."""
    path = Path(run) / "metrics.csv"
    if not path.is_file():
        return {}
    with path.open(newline="", encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    if not rows:
        return {}
    return {key: [float(row[key]) for row in rows] for key in rows[0]}


# --- run folders --------------------------------------------------------------------------------
def find_runs(paths) -> list:
    """Run folders (those with a `config.json`) among `paths` and their direct subfolders."""
    runs = []
    for path in map(Path, paths):
        if (path / "config.json").is_file():
            runs.append(path)
        elif path.is_dir():
            runs.extend(sorted(p for p in path.iterdir() if (p / "config.json").is_file()))
        else:
            raise ExperimentError(f"{path} is neither a run folder nor a folder of runs")
    if not runs:
        raise ExperimentError(f"no run folders (with config.json) in {', '.join(map(str, paths))}")
    return runs


def trained_model_path(run: Path) -> Path:
    for candidate in (run / "model.zip", run / "checkpoint" / "model.zip", run / "model.npz"):
        if candidate.is_file():
            return candidate
    raise ExperimentError(
        f"{run} has no trained model (model.zip, checkpoint/model.zip or model.npz): train it first"
    )


BEST_MODEL_FILE = "best_model.npz"  # jax_train.BEST_MODEL_FILE


@dataclass(frozen=True)
class Reference:
    """The monitor every agent is judged by, under one mapping (default: Configuration 2's slc)."""

    model: str = REFERENCE_MODEL
    mapping: str = REFERENCE_MAPPING

    def describe(self) -> dict:
        """What `evaluation.json` records of it (the model's source hash names the monitor)."""
        module = load_reward_module(resolve_model_path(self.model))
        monitor = BoundMonitor(module, load_mapping(self.mapping))
        return {
            "model": self.model,
            "mapping": self.mapping,
            "monitor": monitor.name,
            "model_sha256": module.SOURCE_SHA256,
        }


def play(
    config,
    model_path: Path,
    episodes: int,
    seed: int | None,
    reference: Reference | None = Reference(),
) -> tuple:
    """(the model, its `episodes` deterministic evaluation episodes), each step also judged by
    the `reference` monitor (`REFERENCE_KEY`; None: not judged)."""
    envs = make_vector_env(config, episodes)
    if reference is not None:
        envs = VectorRecordVerdict(
            envs, resolve_model_path(reference.model), reference.mapping, REFERENCE_KEY
        )
    try:
        with numerics(config.library):
            model = load_sac(config.library, model_path)
            played = run_episodes(
                deterministic_policy(model),
                envs,
                (config.seed if seed is None else seed) + EVALUATION_SEED_OFFSET,
            )
    finally:
        envs.close()
    return model, played


def evaluate_run(
    run: Path,
    episodes: int = 5,
    seed: int | None = None,
    smoothing: float = DEFAULT_SMOOTHING,
    band: float = DEFAULT_CONVERGENCE_BAND,
    reference: Reference | None = Reference(),
    recorded_as: str | None = None,
) -> dict:
    """Evaluate one run's trained policy on `episodes` episodes; write its evaluation files.
    Where the run kept a best model, that is evaluated too (`result["best"]`, the contents of
    `evaluation_best.json`). `recorded_as`: the run folder's name in the files (default its path;
    `publish` evaluates a copy under the name it is published as)."""
    run = Path(run)
    name = Path(recorded_as) if recorded_as is not None else run
    config = load_config(run / "config.json")
    model_path = trained_model_path(run)
    model, played = play(config, model_path, episodes, seed, reference)
    per_episode = [episode_metrics(episode) for episode in played]
    metrics = read_metrics(run)
    result = {
        "run": str(name),
        "agent": config.agent,
        "label": AGENTS[config.agent].label,
        "seed": config.seed,
        "model": str(name / model_path.relative_to(run)),
        "trained_steps": int(model.num_timesteps),
        "episodes": episodes,
        "mean": aggregate(per_episode),
        "per_episode": per_episode,
        "violation_atoms": violation_atoms(played),
        "epochs_until_convergence": epochs_until_convergence(
            metrics.get("epoch", []), metrics.get("eval_return", []), smoothing, band
        ),
        "evaluations": len(metrics.get("epoch", [])),  # 0: convergence cannot be judged
        "convergence": {"smoothing": smoothing, "band": band},
        "reference_monitor": None if reference is None else reference.describe(),
    }
    (run / "evaluation.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    write_trajectory(played[0], run / "evaluation_trajectory.csv")
    if (run / BEST_MODEL_FILE).is_file():
        result = result | {
            "best": _evaluate_best(run, config, result, episodes, seed, reference, name)
        }
    return result


def _evaluate_best(
    run: Path,
    config,
    final: dict,
    episodes: int,
    seed: int | None,
    reference: Reference | None,
    name: Path,
) -> dict:
    """The final result's fields for the run's best model: `evaluation_best.json` and
    `evaluation_best_trajectory.csv`."""
    model, played = play(config, run / BEST_MODEL_FILE, episodes, seed, reference)
    per_episode = [episode_metrics(episode) for episode in played]
    best = model.best or {}
    result = final | {
        "model": str(name / BEST_MODEL_FILE),
        "trained_steps": int(model.num_timesteps),
        "best_epoch": best.get("epoch"),
        "best_training_eval_return": best.get("eval_return"),
        "mean": aggregate(per_episode),
        "per_episode": per_episode,
        "violation_atoms": violation_atoms(played),
    }
    (run / "evaluation_best.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    write_trajectory(played[0], run / "evaluation_best_trajectory.csv")
    return result


def write_trajectory(episode: Episode, path: Path) -> None:
    """The episode step by step; `monitor_verdict` is the agent's own monitor, the last column
    (where recorded) the reference monitor's verdict."""
    steps = episode.steps
    reference = REFERENCE_KEY in steps
    with path.open("w", newline="", encoding="utf-8") as file:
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
            + ([REFERENCE_KEY] if reference else [])
        )
        for k in range(episode.length):
            writer.writerow(
                [
                    k + 1,
                    f"{steps['position'][k]:.4f}",
                    f"{steps['speed'][k] * KMH_PER_MS:.4f}",
                    f"{steps['speed_limit'][k] * KMH_PER_MS:.4f}",
                    f"{(steps['speed_limit'][k] - steps['speed'][k]) * KMH_PER_MS:.4f}",
                    f"{steps['baseline_reward'][k]:.6f}",
                    f"{steps['reward'][k]:.6f}",
                    int(bool(steps["monitor_verdict"][k])),
                    f"{steps['monitor_robustness'][k]:.6f}",
                    steps["monitor_atom_text"][k],
                ]
                + ([int(bool(steps[REFERENCE_KEY][k]))] if reference else [])
            )


def read_trajectory(run: Path) -> dict:
    """`evaluation_trajectory.csv` as numeric columns (atom texts left out)."""
    with (Path(run) / "evaluation_trajectory.csv").open(newline="", encoding="utf-8") as file:
        rows = list(csv.DictReader(file))
    return (
        {
            key: np.array([float(row[key]) for row in rows])
            for key in rows[0]
            if key != "monitor_atom_text"
        }
        if rows
        else {}
    )


def summarize_runs(results: list) -> list:
    """One row per group of seeds (`groups.group_runs`: one agent, one training configuration),
    in the order of `AGENTS`: each metric's mean over the runs, with its 95% bootstrap interval
    over seeds as `<metric>_low` / `<metric>_high` (`intervals.py`; the maximum for
    `MAXIMUM_METRICS`), and how many runs converged."""
    by_run = {str(Path(r["run"])): r for r in results}
    rows = []
    for group in group_runs([Path(r["run"]) for r in results]):
        mine = [by_run[str(run)] for run in group.runs]
        row = {
            "agent": group.agent,
            "label": group.label,
            "runs": len(mine),
            "seeds": " ".join(str(r["seed"]) for r in mine),
        }
        for key in dict.fromkeys(key for r in mine for key in r["mean"]):
            # a key some runs lack (an evaluation older than the reference monitor): over those
            # that have it
            values = [r["mean"][key] for r in mine if r["mean"].get(key) is not None]
            if key in MAXIMUM_METRICS:
                row[key] = float(max(values)) if values else None
                continue
            estimate = bootstrap_mean(values)
            row[key] = None if estimate is None else estimate.mean
            row[f"{key}_low"] = None if estimate is None else estimate.low
            row[f"{key}_high"] = None if estimate is None else estimate.high
        converged = [
            r["epochs_until_convergence"] for r in mine if r["epochs_until_convergence"] is not None
        ]
        row["converged_runs"] = len(converged)
        row["epochs_until_convergence"] = float(np.mean(converged)) if converged else None
        rows.append(row)
    return rows


def write_rows(rows: list, path: Path) -> None:
    keys = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="", encoding="utf-8") as file:
        writer = csv.DictWriter(file, fieldnames=keys)
        writer.writeheader()
        for row in rows:
            writer.writerow({key: "" if row.get(key) is None else row.get(key) for key in keys})


def evaluate_runs(
    paths,
    out: Path | None = None,
    episodes: int = 5,
    seed: int | None = None,
    smoothing: float = DEFAULT_SMOOTHING,
    band: float = DEFAULT_CONVERGENCE_BAND,
    log=print,
    reference: Reference = Reference(),
    recorded_as: Callable | None = None,
) -> list:
    """`dlreward evaluate`: every run under `paths`, then the per-run and per-agent tables.
    `recorded_as(run)`: the name a run folder has in the files (default its path)."""
    if episodes < 1:
        raise ExperimentError(f"episodes must be at least 1, got {episodes}")
    runs = find_runs(paths)
    out = Path(out if out is not None else paths[0])
    out.mkdir(parents=True, exist_ok=True)
    results: list[dict] = []
    for run in runs:
        result = evaluate_run(
            run,
            episodes,
            seed,
            smoothing,
            band,
            reference,
            None if recorded_as is None else recorded_as(run),
        )
        log(f"{run}: {_summary_text(result['mean'])}, {convergence_text(result)}")
        if "best" in result:
            log(
                f"{run}: best model (epoch {result['best']['best_epoch']}): "
                f"{_summary_text(result['best']['mean'])}"
            )
        results.append(result)
    per_run = [
        {
            "run": r["run"],
            "agent": r["agent"],
            "label": r["label"],
            "seed": r["seed"],
            "trained_steps": r["trained_steps"],
            **r["mean"],
            "epochs_until_convergence": r["epochs_until_convergence"],
            **_best_columns(r),
        }
        for r in results
    ]
    write_rows(per_run, out / "evaluation.csv")
    # grouped by the folders as they are now (a recorded name may not exist yet: publish)
    here: list[dict[str, Any]] = [
        found | {"run": str(run)} for run, found in zip(runs, results, strict=True)
    ]
    _write_summary(summarize_runs(here), out, "evaluation_summary")
    best = [r["best"] | {"run": r["run"]} for r in here if "best" in r]
    if best:
        _write_summary(summarize_runs(best), out, "evaluation_best_summary")
    return results


def _summary_text(mean: dict) -> str:
    reference = mean.get("reference_monitor_violations")
    return (
        f"baseline return {mean['baseline_return']:.1f}, speeding steps "
        f"{mean['speeding_steps']:.1f} (max {mean['max_kmh_over']:.1f} km/h over), monitor "
        f"violations {mean['monitor_violations']:.1f} (own mapping)"
        + ("" if reference is None else f", {reference:.1f} (reference monitor)")
        + f", v_des - v {mean['mean_kmh_below_limit']:.1f} km/h"
    )


def _best_columns(result: dict) -> dict:
    """The best model's columns of `evaluation.csv` (none for a run without one)."""
    if "best" not in result:
        return {}
    best = result["best"]
    return {
        "best_epoch": best["best_epoch"],
        "best_trained_steps": best["trained_steps"],
        **{f"best_{key}": value for key, value in best["mean"].items()},
    }


def _write_summary(summary: list, out: Path, name: str) -> None:
    write_rows(summary, out / f"{name}.csv")
    (out / f"{name}.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
