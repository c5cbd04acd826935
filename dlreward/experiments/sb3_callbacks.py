"""The callbacks of a stable-baselines3 or SBX run (`train._train_session`): periodic
evaluation into `metrics.csv`, the announcement that learning begins, periodic checkpoints.

Apart from `train.py` because they subclass stable-baselines3's `BaseCallback`: importing
`dlreward.experiments.train` must not need the train extra, which a `--library jax` run does
without.
"""

from __future__ import annotations

from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback

from dlreward.experiments.agents import make_vector_env
from dlreward.experiments.config import TrainConfig
from dlreward.experiments.evaluate import (
    EVALUATION_SEED_OFFSET,
    aggregate,
    deterministic_policy,
    episode_metrics,
    run_episodes,
)
from dlreward.experiments.run_folder import (
    METRIC_COLUMNS,
    RunClock,
    append_metrics_row,
    save_checkpoint,
)


class PeriodicEvaluation(BaseCallback):
    """Every `config.eval_every_steps` steps: run the deterministic policy on
    `config.eval_episodes` episodes and append one row to `metrics.csv` (and TensorBoard)."""

    def __init__(self, config: TrainConfig, run: Path, clock: RunClock):
        super().__init__()
        self.config = config
        self.metrics_path = run / "metrics.csv"
        self.clock = clock
        self.envs = make_vector_env(config, config.eval_episodes)

    def _on_step(self) -> bool:
        if self.num_timesteps % self.config.eval_every_steps == 0:
            self.evaluate()
        return True

    def evaluate(self) -> dict:
        # the same episodes (tracks, for the stochastic id) at every evaluation
        episodes = run_episodes(
            deterministic_policy(self.model),
            self.envs,
            seed=self.config.seed + EVALUATION_SEED_OFFSET,
        )
        mean = aggregate([episode_metrics(episode) for episode in episodes])
        row = {
            "epoch": self.num_timesteps // self.config.epoch_steps,
            "step": self.num_timesteps,
            "eval_return": mean["training_return"],
            "eval_return_std": mean["training_return_std"],
            "eval_baseline_return": mean["baseline_return"],
            "eval_speeding_steps": mean["speeding_steps"],
            "eval_max_kmh_over": mean["max_kmh_over"],
            "eval_monitor_violations": mean["monitor_violations"],
            "eval_mean_kmh_below_limit": mean["mean_kmh_below_limit"],
            "eval_episode_steps": mean["episode_steps"],
            "wall_seconds": round(self.clock.elapsed(), 3),
        }
        append_metrics_row(self.metrics_path, row)
        for key in METRIC_COLUMNS[2:-1]:
            self.logger.record(f"eval/{key[len('eval_') :]}", row[key])
        self.logger.dump(self.num_timesteps)
        return row

    def _on_training_end(self) -> None:
        self.envs.close()


class AnnounceLearning(BaseCallback):
    """Say once when the warm-up of random actions ends and SAC's gradient steps begin (SAC
    learns from step `learning_starts + 1` on): a short run that never gets there is no
    mystery."""

    def __init__(self, learning_starts: int, log):
        super().__init__()
        self.learning_starts = learning_starts
        self.log = log
        self.announced = False

    def _on_training_start(self) -> None:
        self.announced = self.num_timesteps > self.learning_starts  # a resumed, learning run

    def _on_step(self) -> bool:
        if not self.announced and self.num_timesteps > self.learning_starts:
            self.log(
                f"step {self.num_timesteps}: {self.learning_starts} warm-up steps of random "
                "actions done, learning begins"
            )
            self.announced = True
        return True


class PeriodicCheckpoint(BaseCallback):
    """Every `config.checkpoint_every_steps` steps: save model, replay buffer and step count."""

    def __init__(self, config: TrainConfig, run: Path, clock: RunClock):
        super().__init__()
        self.config = config
        self.run = run
        self.clock = clock

    def _on_step(self) -> bool:
        if self.num_timesteps % self.config.checkpoint_every_steps == 0:
            save_checkpoint(self.model, self.run, self.clock)
        return True
