"""The run folder of a `--library jax` run: the jitted loop of `jax_sac` behind the harness.

`train_session` is `train._train_session` for this library: the same `metrics.csv` rows at the
same steps, a resumable `checkpoint/` (the networks, optimiser states, replay buffer, car and
random key in `state.npz`, beside `state.json`), and the final policy as `model.npz`, which
`JaxPolicy` loads for `dlreward evaluate`. Evaluation there runs the Gymnasium environment and
the numba reward, not this loop's jnp ones: every evaluated run also checks that the two
environments agree.

As the paper's public training code keeps the model of its best evaluation beside the last
one, every evaluation whose mean return beats all earlier ones of the run writes its actor to
`best_model.npz` (with its epoch, step and return); the checkpoint keeps a copy, so a resumed
run goes on from the best of the evaluations before its checkpoint. `model.npz` is always the
final policy.

Only the deterministic-track id (`dlreward/LongiControl-v0`) and the shield off are supported:
a stochastic track would need its sampler in jnp, and the shield is a Gymnasium wrapper.
"""

from __future__ import annotations

import functools
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import dlreward
from dlreward.compiler.reward_kinds import reward_kind
from dlreward.envs import LONGICONTROL_ID, MAX_EPISODE_STEPS
from dlreward.envs.jax_longicontrol import LongiControlJax
from dlreward.envs.longicontrol import DEFAULT_WEIGHT_SAFE
from dlreward.experiments.agents import AGENTS, option_overrides
from dlreward.experiments.config import ExperimentError, TrainConfig
from dlreward.experiments.groups import settings_of
from dlreward.experiments.jax_networks import (
    ACTIVATIONS,
    OBSERVATION_SIZE,
    Hyper,
    deterministic_action,
    init_actor,
    xavier_dense,
)
from dlreward.experiments.jax_sac import (
    AgentReward,
    Carry,
    carry_of,
    compile_loop,
    init_carry,
    metrics_of,
    stack_carries,
)
from dlreward.mappings import load_mapping

STATE_FILE = "state.npz"
MODEL_FILE = "model.npz"
BEST_MODEL_FILE = "best_model.npz"


def check_supported(config: TrainConfig) -> None:
    if config.env_id != LONGICONTROL_ID:
        raise ExperimentError(
            f"--library jax trains on {LONGICONTROL_ID} only (its track is "
            f"fixed in the jitted loop), not {config.env_id}"
        )
    if config.shield:
        raise ExperimentError("--library jax has no shield (a Gymnasium wrapper): use sb3 or sbx")
    if config.train_freq != 1 or config.gradient_steps != 1:
        raise ExperimentError(
            "--library jax does one gradient step per environment step "
            "(--train-freq 1 --gradient-steps 1)"
        )


def agent_reward(config: TrainConfig) -> AgentReward:
    """The agent's reward and recorded monitor from the model compiled for JAX."""
    module = dlreward.load(config.model, target="jax")
    agent = AGENTS[config.agent]
    assert config.mapping is not None  # a resolved config names the agent's mapping
    mapping = load_mapping(config.mapping)
    if agent.reward is None:
        monitor = next(iter(module.MONITORS))
        kind, reward, arguments, options = None, None, (), {}
    else:
        description = module.REWARDS[agent.reward]
        monitor, kind = description["monitor"], reward_kind(description["kind"])
        arguments = tuple(module.MONITORS[monitor]["arguments"])
        # a kind that reads the previous transition is computed here from its R_S
        role = "reward" if kind.previous is None else kind.safety_role
        reward = getattr(module, description["functions"][role] + "_checked")
        options = kind.options_of(description, **option_overrides(kind.keyword, config))
    monitors = module.MONITORS[monitor]
    mapping.check(monitor, monitors["arguments"], monitors["pre_state"], monitors["post_state"])
    verdict = getattr(module, monitors["functions"]["verdict"] + "_checked")
    return AgentReward(
        kind,
        reward,
        verdict,
        arguments,
        tuple(monitors["arguments"]),
        mapping,
        options,
        DEFAULT_WEIGHT_SAFE,
    )


def hyper_of(config: TrainConfig) -> Hyper:
    """The loop's hyperparameters. A run of N steps never stores more than N transitions, so its
    buffer gets min(buffer_size, N) rows: the same samples as a buffer of buffer_size (nothing is
    overwritten either way) in less memory (10^6 rows are 76 MB, in the checkpoint too)."""
    rows = min(int(config.buffer_size), int(config.steps))
    # a resolved config: the agent's learning rate, the library's algorithm and warm-up
    assert config.learning_rate is not None
    assert config.algorithm is not None and config.warmup_actions is not None
    return Hyper(
        float(config.learning_rate),
        float(config.gamma),
        float(config.tau),
        float(config.target_entropy),
        int(config.batch_size),
        config.activation,
        rows,
        int(config.learning_starts),
        int(config.eval_episodes),
        algorithm=config.algorithm,
        warmup_actions=config.warmup_actions,
        epoch_steps=int(config.epoch_steps),
        epoch_origin=int(config.epoch_origin),
        epoch_reset=bool(config.epoch_reset),
        policy_loss_trains_critics=bool(config.policy_loss_trains_critics),
    )


class JaxRun:
    """What `train._train_session` returns: the steps taken (`num_timesteps`) and the best
    evaluation (`best`: its epoch, step and eval_return; None before any)."""

    def __init__(self, num_timesteps: int, best: dict | None = None):
        self.num_timesteps = num_timesteps
        self.best = best


class Session(NamedTuple):
    """One run of a training session: its folder and configuration, the checkpoint to resume
    from (None: a new run), its `run_folder.RunClock`, and the harness's `append_row(row)` and
    `write_checkpoint(write, step)` for it (`run_folder.append_metrics_row`,
    `run_folder.write_checkpoint`)."""

    config: TrainConfig
    run: Path
    checkpoint: Path | None
    clock: object
    append_row: Callable
    write_checkpoint: Callable


def train_session(
    config: TrainConfig,
    run: Path,
    checkpoint: Path | None,
    clock,
    log,
    append_row,
    write_checkpoint,
) -> JaxRun:
    """Train (or resume) one run up to `config.steps`, in chunks that end at evaluations and
    checkpoints."""
    return train_sessions(
        [Session(config, run, checkpoint, clock, append_row, write_checkpoint)], log
    )[0]


def train_sessions(sessions: list, log) -> list:
    """Train several runs that differ in their seed only, stepped together: one run is the
    plain loop, several are one loop `jax.vmap`ped over their stacked carries (every run's
    rows, checkpoints and policy still go to its own folder). Returns one `JaxRun` each."""
    config = sessions[0].config
    check_supported(config)
    _check_together(sessions)
    env = LongiControlJax.make(max_episode_steps=config.max_episode_steps or MAX_EPISODE_STEPS)
    agent, hyper = agent_reward(config), hyper_of(config)
    together = len(sessions) > 1
    loop = compile_loop(env, agent, hyper, seeds=len(sessions) if together else 0)
    carries = []
    for session in sessions:
        carry = init_carry(session.config.seed, hyper, tuple(config.hidden_layers), env, agent)
        if session.checkpoint is not None:
            carry = load_state(carry, session.checkpoint / STATE_FILE)
            log(
                f"{session.run}: resuming {config.agent} at step {int(carry.stored)} of "
                f"{config.steps}"
            )
        else:
            log(
                f"{session.run}: training {config.agent} (seed {session.config.seed}) for "
                f"{config.steps} steps in one jitted loop (library jax, {config.algorithm}"
                + (f", {len(sessions)} seeds together)" if together else ")")
            )
        carries.append(carry)
    bests = [_restore_best(session) for session in sessions]
    if len({int(c.stored) for c in carries}) > 1:
        raise ExperimentError(
            "runs trained together must resume from the same step: "
            + ", ".join(
                f"{s.run} at {int(c.stored)}" for s, c in zip(sessions, carries, strict=True)
            )
        )
    carry = stack_carries(carries) if together else carries[0]

    def own(stacked, index: int):
        """Run `index`'s part of a result (carry, evaluation) of the possibly stacked loop."""
        return carry_of(stacked, index) if together else stacked

    step = int(carries[0].stored)
    del carries  # the stacked copy is the one trained
    while step < config.steps:
        target = min(_next_boundary(step, config), config.steps)
        warm = max(0, min(target, config.learning_starts) - step)
        if warm:
            carry = loop.warm_up(carry, warm)
        if target - step - warm:
            if step + warm == config.learning_starts:
                log(
                    f"step {config.learning_starts + 1}: {config.learning_starts} warm-up steps "
                    "of random actions done, learning begins"
                )
            carry = loop.learn(carry, target - step - warm)
        step = target
        invalid = np.atleast_1d(np.asarray(carry.invalid))
        for session, count in zip(sessions, invalid, strict=True):
            if count:
                raise ExperimentError(
                    f"{session.run}: {int(count)} transitions up to step "
                    f"{step} had a NaN or infinite reward (the numba reward "
                    "would raise)"
                )
        if config.evaluates_at(step):
            per_episode = loop.evaluate(carry.learner.networks.actor)
            for i, session in enumerate(sessions):
                row = {
                    "epoch": config.epoch_of(step),
                    "step": step,
                    **metrics_of(own(per_episode, i)),
                    "wall_seconds": round(session.clock.elapsed(), 3),
                }
                session.append_row(row)
                best = bests[i]
                if best is None or row["eval_return"] > best["eval_return"]:
                    best = bests[i] = {name: row[name] for name in ("epoch", "step", "eval_return")}
                    save_actor(
                        own(carry, i).learner.networks.actor,
                        session.run / BEST_MODEL_FILE,
                        config,
                        step,
                        **best,
                    )
        if config.checkpoints_at(step) or step == config.steps:
            for i, session in enumerate(sessions):
                session.write_checkpoint(
                    functools.partial(_write_state, own(carry, i), session.run), step
                )
    for i, session in enumerate(sessions):
        save_actor(own(carry, i).learner.networks.actor, session.run / MODEL_FILE, config, step)
    return [JaxRun(step, best) for best in bests]


def _write_state(carry: Carry, run: Path, folder: Path) -> None:
    """A checkpoint's files: the whole carry, and a copy of the run's best model so far."""
    np.savez(folder / STATE_FILE, **_flat(carry))
    if (run / BEST_MODEL_FILE).is_file():
        shutil.copy2(run / BEST_MODEL_FILE, folder / BEST_MODEL_FILE)


def _restore_best(session: Session) -> dict | None:
    """The best evaluation before the session's checkpoint (None for a new run), its model put
    back as the run's `best_model.npz`: one written after the checkpoint belongs to steps that
    this session takes again."""
    kept = session.checkpoint / BEST_MODEL_FILE if session.checkpoint is not None else None
    if kept is None or not kept.is_file():
        (session.run / BEST_MODEL_FILE).unlink(missing_ok=True)
        return None
    shutil.copy2(kept, session.run / BEST_MODEL_FILE)
    return read_best(kept)


def _check_together(sessions: list) -> None:
    first = settings_of(sessions[0].config)
    for session in sessions[1:]:
        if settings_of(session.config) != first:
            raise ExperimentError(
                f"runs trained together must differ in their seed only: "
                f"{session.run} differs from {sessions[0].run}"
            )


def _next_boundary(step: int, config: TrainConfig) -> int:
    """The next step at which the loop must stop: an evaluation, a checkpoint (both counted in
    epochs from `config.epoch_origin`), the end of the warm-up (the two phases are two compiled
    loops)."""
    origin = config.epoch_origin
    if step < origin:
        return origin  # no evaluation or checkpoint before epoch 1 (origin <= learning_starts)
    candidates = [config.eval_every_steps, config.checkpoint_every_steps]
    boundary = min(origin + ((step - origin) // every + 1) * every for every in candidates)
    if step < config.learning_starts:
        boundary = min(boundary, config.learning_starts)
    return boundary


# --- files ----------------------------------------------------------------------------------------
def _flat(carry: Carry) -> dict:
    leaves, _ = jax.tree_util.tree_flatten(carry)
    return {f"leaf{i:04d}": np.asarray(leaf) for i, leaf in enumerate(leaves)}


def load_state(template: Carry, path: Path) -> Carry:
    """A saved carry, in the structure of `template` (the same config builds the same one)."""
    with np.load(path) as saved:
        leaves = [saved[f"leaf{i:04d}"] for i in range(len(saved.files))]
    templates, structure = jax.tree_util.tree_flatten(template)
    if structure.num_leaves != len(leaves):  # type: ignore[attr-defined]  # jaxlib's, untyped
        raise ExperimentError(f"{path} does not match this run's configuration")
    return jax.tree_util.tree_unflatten(
        structure,
        [jnp.asarray(_grown(leaf, like)) for leaf, like in zip(leaves, templates, strict=True)],
    )


def _grown(saved: np.ndarray, like) -> np.ndarray:
    """A replay-buffer field saved by a shorter session, padded to this session's rows (see
    `hyper_of`): the shorter run stored at most its own step count, so nothing had wrapped round
    and the padded buffer samples exactly as one of full size would have."""
    if saved.ndim and saved.shape[1:] == like.shape[1:] and saved.shape[0] < like.shape[0]:
        return np.concatenate(
            [saved, np.zeros((like.shape[0] - saved.shape[0],) + saved.shape[1:], saved.dtype)]
        )
    return saved


def save_actor(actor: dict, path: Path, config: TrainConfig, steps: int, **best) -> None:
    """The actor after `steps` steps as a policy file; `best`: the epoch, step and eval_return
    of the evaluation that made it the best model."""
    leaves, _ = jax.tree_util.tree_flatten(jax.tree_util.tree_map(np.asarray, actor))
    arrays: dict[str, Any] = {
        "num_timesteps": np.int64(steps),
        "activation": config.activation,
        "hidden": np.array(config.hidden_layers),
        **{f"best_{name}": np.asarray(value) for name, value in best.items()},
        **{f"leaf{i:04d}": leaf for i, leaf in enumerate(leaves)},
    }
    np.savez(path, **arrays)


def read_best(path: Path) -> dict | None:
    """The epoch, step and eval_return that a policy file was saved as the best model with."""
    with np.load(path) as saved:
        best = {
            name[len("best_") :]: saved[name].item()
            for name in saved.files
            if name.startswith("best_")
        }
    return best or None


class JaxPolicy:
    """A `model.npz` (or `best_model.npz`) as `dlreward evaluate` uses a model:
    `predict(observations, deterministic=True)`, `num_timesteps`, and `best` (the epoch, step
    and eval_return of a best model, else None). The actor is the same for both algorithms."""

    def __init__(self, path: Path):
        with np.load(path) as saved:
            self.num_timesteps = int(saved["num_timesteps"])
            activation = str(saved["activation"])
            hidden = tuple(int(n) for n in saved["hidden"])
            leaves = [saved[name] for name in sorted(saved.files) if name.startswith("leaf")]
        self.best = read_best(path)
        # the actor's structure (the same for both algorithms; the values are the file's)
        trunk_key, mean_key, log_std_key = jax.random.split(jax.random.PRNGKey(0), 3)
        template = init_actor(trunk_key, mean_key, log_std_key, hidden, xavier_dense)
        structure = jax.tree_util.tree_structure(template)
        self.actor = jax.tree_util.tree_unflatten(structure, [jnp.asarray(x) for x in leaves])
        self._act = jax.jit(
            lambda actor, obs: deterministic_action(actor, obs, ACTIVATIONS[activation])
        )

    def predict(self, observations, deterministic: bool = True):
        if not deterministic:
            raise ValueError("a saved jax policy plays its deterministic action only")
        observations = np.asarray(observations, dtype=np.float32)
        single = observations.ndim == 1
        actions = np.asarray(self._act(self.actor, observations.reshape(-1, OBSERVATION_SIZE)))
        return (actions[0] if single else actions), None
