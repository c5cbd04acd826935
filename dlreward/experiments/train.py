"""Training one agent with SAC, as the paper's Sect. 5 ("Model training") describes.

    dlreward train --agent lcr1 --seed 0 --steps 3000000 --out runs/lcr1-seed0

Method (defaults in `config.py`): the agent's environment (`agents.make_env`: LongiControl, the
monitor record, the agent's reward) is learned by Soft Actor-Critic with the hyperparameters of
the original LongiControl work: 64x64 ReLU networks, batch 256, replay buffer 1e6, γ 0.99,
τ 0.01, automatic entropy tuning with target entropy -1, one gradient step per environment step
after 100,000 warm-up steps with uniformly random actions, learning rate 1e-4 (baseline) or 1e-5
(monitor rewards). Training is counted in epochs of 1000 environment steps; every 10 epochs the
deterministic policy (the actor's mean) is evaluated on 10 episodes. Three implementations:
`--library jax` (`jax_train.py`: environment, reward and SAC in one jitted loop; by default the
paper's SAC with a state-value network and the paper's protocol: forward-only warm-up, a reset
at every epoch, epochs counted after the warm-up, the best evaluation's model kept), and
stable-baselines3 on CPU torch or SBX in JAX (`--library sb3`/`sbx`, `sac.py`: SB3's SAC and
protocol).

The run folder holds

| file | contents |
|---|---|
| `config.json` | the full, resolved `TrainConfig` |
| `metrics.csv` | one row per evaluation: epoch, step, returns, violations, wall time |
| `tensorboard/` | SB3's training scalars and the evaluation scalars (`eval/...`) |
| `checkpoint/` | `model.zip`, `replay_buffer.pkl`, `state.json`: what `--resume` continues from |
| `model.zip` | the final policy, written when the run reaches `steps` (jax: `model.npz`) |
| `best_model.npz` | jax: the policy of the best evaluation so far (its epoch and return inside) |
| `training.json` | steps, wall time, steps/s, algorithm and protocol, versions, best evaluation |

`--resume` continues from `checkpoint/`: the networks, optimisers, replay buffer and step count
are restored; the environment starts a new episode (its state is not saved), and evaluation rows
written after the checkpoint are dropped from `metrics.csv` so that they are not counted twice.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import dlreward
from dlreward.experiments.agents import make_env
from dlreward.experiments.config import (
    RUNTIME_FIELDS,
    ExperimentError,
    TrainConfig,
    load_config,
    save_config,
)
from dlreward.experiments.run_folder import (
    RunClock,
    append_metrics_row,
    checkpoint_folder,
    checkpoint_step,
    drop_metrics_after,
    save_checkpoint,
    write_checkpoint,
)
from dlreward.experiments.sac import (
    build_sac,
    library_versions,
    limit_threads,
    load_sac,
    numerics,
)
from dlreward.experiments.wrappers import load_reward_module


def warnings_for(config: TrainConfig) -> list:
    """What a run of `config` will not do that its user may expect it to."""
    found = []
    if config.steps <= config.learning_starts:
        found.append(
            f"--steps {config.steps} <= --learning-starts {config.learning_starts}: "
            "the run only takes random warm-up actions and never learns"
        )
    first_evaluation = config.epoch_origin + config.eval_every_steps
    if config.steps < first_evaluation:
        after = f" after the {config.epoch_origin}-step warm-up" if config.epoch_origin else ""
        found.append(
            f"--steps {config.steps} < one evaluation interval ({config.eval_every_steps}"
            f" steps = {config.eval_every_epochs} epochs of {config.epoch_steps}"
            f"{after}): the policy is never evaluated and metrics.csv stays empty"
        )
    return found


def _run_config(config: TrainConfig, run: Path, resume: bool) -> TrainConfig:
    """The run's configuration: the given one for a new run, the saved one for a resumed run
    (where only `RUNTIME_FIELDS` may differ)."""
    saved_path = run / "config.json"
    if not saved_path.is_file():
        return config.resolved()
    if not resume:
        raise ExperimentError(
            f"{run} already holds a run; pass --resume to continue it, or choose another --out"
        )
    saved = load_config(saved_path)
    given = config.resolved()
    changed = [
        f.name
        for f in dataclasses.fields(TrainConfig)
        if f.name not in RUNTIME_FIELDS and getattr(given, f.name) != getattr(saved, f.name)
    ]
    if changed:
        raise ExperimentError(
            f"cannot resume {run} with a different {', '.join(changed)} (saved: "
            f"{', '.join(f'{n}={getattr(saved, n)!r}' for n in changed)}); only "
            f"{', '.join(RUNTIME_FIELDS)} may change"
        )
    return dataclasses.replace(saved, **{n: getattr(given, n) for n in RUNTIME_FIELDS})


# --- training -----------------------------------------------------------------------------------
def _train_session(config: TrainConfig, run: Path, checkpoint: Path | None, clock: RunClock, log):
    """Build the model (or restore it from `checkpoint`), learn up to `config.steps`, write the
    checkpoint and the final model; returns the model (anything with `num_timesteps`)."""
    if config.library == "jax":
        from dlreward.experiments import jax_train

        return jax_train.train_session(
            config,
            run,
            checkpoint,
            clock,
            log,
            append_row=lambda row: append_metrics_row(run / "metrics.csv", row),
            write_checkpoint=lambda write, step: write_checkpoint(run, write, step, clock),
        )
    # stable-baselines3 (the train extra) only here: the jax library's runs do without it
    from stable_baselines3.common.logger import configure

    from dlreward.experiments.sb3_callbacks import (
        AnnounceLearning,
        PeriodicCheckpoint,
        PeriodicEvaluation,
    )

    env = make_env(config)
    if checkpoint:
        model = load_sac(config.library, checkpoint / "model.zip", env)
        model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        model.set_random_seed(config.seed + model.num_timesteps)
        log(f"{run}: resuming {config.agent} at step {model.num_timesteps} of {config.steps}")
    else:
        model = build_sac(config, env)
        log(f"{run}: training {config.agent} (seed {config.seed}) for {config.steps} steps")
    model.set_logger(configure(str(run / "tensorboard"), ["tensorboard"]))

    remaining = config.steps - model.num_timesteps
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=[
                AnnounceLearning(config.learning_starts, log),
                PeriodicEvaluation(config, run, clock),
                PeriodicCheckpoint(config, run, clock),
            ],
            reset_num_timesteps=checkpoint is None,
            progress_bar=config.progress_bar,
        )
    if checkpoint_step(run) != model.num_timesteps:
        save_checkpoint(model, run, clock)
    model.save(run / "model.zip")
    if config.shield:  # how often the shield replaced the policy's action in this session
        model.shield_interventions = int(env.get_wrapper_attr("interventions"))
    env.close()
    return model


def train(config: TrainConfig, out, resume: bool = False, log=print) -> dict:
    """Train `config.agent` into the run folder `out`; returns the contents of `training.json`.

    With `resume`, an existing run continues from its last checkpoint (a folder without one
    starts from scratch); the configuration must match the saved one except `RUNTIME_FIELDS`.
    """
    prepared = _prepare(config, Path(out), resume, log)
    if isinstance(prepared, dict):
        return prepared  # already trained
    config, run, checkpoint, state, clock = prepared
    with numerics(config.library):
        model = _train_session(config, run, checkpoint, clock, log)
    return _finish(config, run, state, clock, model, log)


def train_together(configs: list, outs: list, resume: bool = False, log=print) -> list:
    """`train` for runs that differ in their seed only, stepped together in one jitted loop
    (`--library jax`, `jax_train.train_sessions`): one core trains several seeds at once.
    Runs already trained are skipped; the others must be at the same step."""
    from dlreward.experiments import jax_train

    summaries, pending = {}, []
    for index, (config, out) in enumerate(zip(configs, outs, strict=True)):
        if config.library != "jax":
            raise ExperimentError("only --library jax trains several seeds together")
        prepared = _prepare(config, Path(out), resume, log)
        if isinstance(prepared, dict):
            summaries[index] = prepared
        else:
            pending.append((index, prepared))
    if pending:
        sessions = [
            jax_train.Session(
                config,
                run,
                checkpoint,
                clock,
                append_row=lambda row, run=run: append_metrics_row(run / "metrics.csv", row),
                write_checkpoint=lambda write, step, run=run, clock=clock: write_checkpoint(
                    run, write, step, clock
                ),
            )
            for _, (config, run, checkpoint, _state, clock) in pending
        ]
        with numerics("jax"):
            models = jax_train.train_sessions(sessions, log)
        for (index, (config, run, _, state, clock)), model in zip(pending, models, strict=True):
            summaries[index] = _finish(config, run, state, clock, model, log)
    return [summaries[index] for index in range(len(configs))]


def _prepare(config: TrainConfig, run: Path, resume: bool, log):
    """The run folder made ready: (config, run, checkpoint, state, clock), or the run's
    `training.json` contents if it is already trained."""
    run.mkdir(parents=True, exist_ok=True)
    config = _run_config(config, run, resume)
    limit_threads(config.library, config.torch_threads)

    checkpoint = checkpoint_folder(run) if resume else None
    state = json.loads((checkpoint / "state.json").read_text()) if checkpoint else {"step": 0}
    if state["step"] >= config.steps and _has_final_model(run, config):
        log(f"{run}: already trained for {state['step']} steps")
        return json.loads((run / "training.json").read_text())

    for warning in warnings_for(config):
        log(f"{run}: warning: {warning}")
    save_config(config, run / "config.json")
    drop_metrics_after(run / "metrics.csv", state["step"])
    return config, run, checkpoint, state, RunClock(state.get("wall_seconds", 0.0))


def _has_final_model(run: Path, config: TrainConfig) -> bool:
    return (run / ("model.npz" if config.library == "jax" else "model.zip")).is_file() and (
        run / "training.json"
    ).is_file()


def _finish(config: TrainConfig, run: Path, state: dict, clock: RunClock, model, log) -> dict:
    """Write and return the run's `training.json`."""
    session_steps = config.steps - state["step"]
    summary = {
        "agent": config.agent,
        "seed": config.seed,
        "steps": int(model.num_timesteps),
        "session_steps": int(session_steps),
        "session_wall_seconds": round(clock.session(), 3),
        "steps_per_second": round(session_steps / max(clock.session(), 1e-9), 2),
        "total_wall_seconds": round(clock.elapsed(), 3),
        "model_sha256": load_reward_module(config.model).SOURCE_SHA256,
        "library": config.library,
        # the algorithm and training protocol (config.json has them too)
        **config.protocol(),
        # the CPUs this process could run on (a sweep pins each worker to one: sweep.py)
        "cpus": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "versions": {"dlreward": dlreward.__version__, **library_versions(config.library)},
    }
    if config.shield:
        summary["session_shield_interventions"] = model.shield_interventions
    if getattr(model, "best", None) is not None:  # --library jax: its best evaluation's model
        summary["best_model"] = {"file": "best_model.npz", **model.best}
    (run / "training.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    log(f"{run}: done, {summary['steps']} steps, {summary['steps_per_second']} steps/s")
    return summary
