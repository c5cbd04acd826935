"""SAC, LongiControl and the compiled reward in one jitted loop (`dlreward train --library jax`).

stable-baselines3 spends most of a training step in Python: the environment call, the replay
buffer, the policy call and the update call each cross the interpreter. Here the whole step runs
inside one `jax.lax.scan`: the environment (`dlreward.envs.jax_longicontrol`), the agent's reward
from the monitor compiled for JAX (`dlreward.load(model, target="jax")`, the same Def. 3 and
Example 5 as the Gymnasium wrappers), the replay buffer as arrays, and the SAC update. Python
only runs between scans of `CHUNK` steps, whose transitions are written into the buffer after
each scan (`_one_step` says why and why that changes nothing); `evaluate` plays the
deterministic policy.

One step of the loop (`_one_step`), as in Algorithm 1 of Haarnoja et al. 2018
(arXiv:1801.01290), one gradient step per environment step:

1. collect a step: the actor's sampled action, the environment's transition, the agent's
   reward;
2. store it in the replay buffer;
3. sample a batch uniformly with replacement from everything stored, the new transition
   included (SB3 and the paper's code do);
4. update every network on it: `ALGORITHMS[hyper.algorithm].update`.

The first `learning_starts` steps are a warm-up (1 and 2 only, `Loop.warm_up`) with uniformly
random actions: Uniform(0, 1) ("forward", the paper's: the car drives the whole track) or
Uniform(-1, 1) ("symmetric", SB3's). The first update follows the storing of step
`learning_starts + 1`'s transition.

Two algorithms (`Hyper.algorithm`, `--algorithm`), each a module with the same interface
(`init_learner`, `update`, `update_with_noise`) over its own network set (`jax_networks`):

- "sac-v1", `--library jax`'s default: the paper's SAC, the original algorithm with a
  state-value network, as its public training code trains it (`jax_sac_v1`).
- "sac": stable-baselines3's SAC, step for step, with its defaults where the paper names none
  (`jax_sac_sb3`).

With `epoch_reset` (the paper's) the environment is also reset at the start of every epoch of
the learning phase, inside the step (`_one_step`), so that any scan length gives the same run;
episodes always reset at their end. Time-limit truncation is not termination (the critics
bootstrap there), as SB3's buffer does; in a run with epoch resets an episode never reaches the
1800-step limit anyway. Networks are float32; the environment and the reward are float64, as in
the numba harness. Every hyperparameter comes from `Hyper` (from `TrainConfig`).

One difference from SB3's callbacks: an evaluation at step k sees the policy after step k's
update (SB3's sees it just before), a shift of one gradient step in 10,000.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from dlreward.compiler.reward_kinds import ArrayOps, RewardKind
from dlreward.envs.jax_longicontrol import KMH_PER_MS, CarState, LongiControlJax
from dlreward.experiments import jax_sac_sb3, jax_sac_v1
from dlreward.experiments.jax_networks import (
    ACTION_SIZE,
    ACTIVATIONS,
    F32,
    OBSERVATION_SIZE,
    Hyper,
    deterministic_action,
    sample_action,
)
from dlreward.mappings import VariableMapping

# `--algorithm` -> its module: `init_learner(key, hyper, hidden) -> learner` and
# `update(learner, batch, key, hyper) -> learner` (one gradient step of every network).
ALGORITHMS = {"sac-v1": jax_sac_v1, "sac": jax_sac_sb3}

WARMUP_LOW = {"symmetric": -1.0, "forward": 0.0}  # the lower end of the warm-up's Uniform(·, 1)

JNP = ArrayOps(jnp)  # the reward kinds' formulas over jnp arrays


# --- the agent's environment: LongiControl, the monitor record, the agent's reward ----------------
class AgentReward(NamedTuple):
    """The agent's reward in jnp, from the JAX module of the model (what `agents.make_env`'s
    wrappers compute with the numba module): `kind` None (the baseline reward (2)) or the
    `RewardKind` of the agent's reward (`dlreward.compiler.reward_kinds`): Def. 3's
    `logical_constraint`, Example 5's `potential_shaping`.

    A kind that reads no previous transition is its generated function (`LCR_checked`), called
    with its base. For one that does (PBRS), `reward` is the generated R_S
    (`PBRS_potential_checked`), Φ(s') is 0 at termination and Φ(s) the previous step's, so the
    reward is the kind's `combine` over them, in jnp, with the compiled options
    (`--pbrs-gamma` replacing γ where given)."""

    kind: RewardKind | None
    reward: Callable | None  # LCR_checked / PBRS_potential_checked of the module; None: baseline
    verdict: Callable  # the recorded monitor's verdict_checked
    arguments: tuple  # the reward monitor's arguments
    record_arguments: tuple
    mapping: VariableMapping  # the agent's
    options: dict[str, float | None]  # the reward's options: {"gamma": 1.0}
    weight_safe: float

    def compiled_reward(self) -> Callable:
        """The module's reward function (an agent with a `kind`: the baseline has none)."""
        assert self.reward is not None
        return self.reward

    def start_potential(self, env: LongiControlJax, car: CarState):
        """Φ of the reset state's (s0, s1 = s0) (the Gymnasium wrapper's convention)."""
        if self.kind is None or self.kind.previous is None:
            return jnp.zeros(())
        keys = env.state_keys(car)
        return self.compiled_reward()(*self.mapping.values(self.arguments, keys, keys))[0]

    def base(self, step):
        """The reward the kind builds on: R_G (the baseline reward (2) without its speeding
        term, as `wrappers.longicontrol_goal_reward`) or the baseline reward R itself."""
        if self.kind.base == "goal_reward":
            return step.baseline_reward + self.weight_safe * step.reward_safe
        return step.baseline_reward

    def __call__(self, step, previous_potential) -> tuple:
        """(reward, Φ(s') for the next step, verdict, valid) of one transition."""
        verdict, verdict_valid = self.verdict(
            *self.mapping.values(self.record_arguments, step.s0, step.s1)
        )
        if self.kind is None:
            return step.baseline_reward, previous_potential, verdict, verdict_valid
        values = self.mapping.values(self.arguments, step.s0, step.s1)
        if self.kind.previous is None:
            reward, valid = self.compiled_reward()(*values, self.base(step))
            return reward, previous_potential, verdict, valid & verdict_valid
        potential, valid = self.compiled_reward()(*values)
        potential = jnp.where(step.terminated, 0.0, potential)
        reward = self.kind.combine(
            JNP, self.base(step), potential, previous_potential, None, self.options
        )
        return reward, potential, verdict, valid & verdict_valid


# --- the loop -------------------------------------------------------------------------------------
# The field order is the order of a checkpoint's leaves (`jax_train._flat`): never reorder.
class Carry(NamedTuple):
    learner: jax_sac_v1.SacV1Learner | jax_sac_sb3.Sb3SacLearner  # the algorithm's
    buffer: dict  # obs, action, reward, next_obs, terminated: arrays of buffer_size rows
    stored: jnp.ndarray  # transitions stored so far (the buffer holds min(stored, size))
    car: CarState
    observation: jnp.ndarray
    potential: jnp.ndarray
    key: jnp.ndarray
    invalid: jnp.ndarray  # transitions whose reward was NaN or infinite (must stay 0)


def init_carry(
    seed: int, hyper: Hyper, hidden: tuple, env: LongiControlJax, agent: AgentReward
) -> Carry:
    key, net_key = jax.random.split(jax.random.PRNGKey(seed))
    size = hyper.buffer_size
    buffer = {
        "obs": jnp.zeros((size, OBSERVATION_SIZE), F32),
        "action": jnp.zeros((size, ACTION_SIZE), F32),
        "reward": jnp.zeros((size,), F32),
        "next_obs": jnp.zeros((size, OBSERVATION_SIZE), F32),
        "terminated": jnp.zeros((size,), F32),
    }
    car, observation = env.reset()
    learner = ALGORITHMS[hyper.algorithm].init_learner(net_key, hyper, hidden)
    carry = Carry(
        learner,
        buffer,
        jnp.zeros((), jnp.int64),
        car,
        observation,
        agent.start_potential(env, car),
        key,
        jnp.zeros((), jnp.int64),
    )
    # every leaf its own buffer: the loop donates the carry, and one array must not be two leaves
    return jax.tree_util.tree_map(lambda leaf: jnp.array(leaf, copy=True), carry)


# Transitions a scan collects before they are written into the replay buffer (see `_one_step`).
# Not a hyperparameter: any value gives the same run (a scan's length is part of its program).
CHUNK = 1000


def _one_step(
    state: tuple,
    _,
    buffer: dict,
    start,
    env: LongiControlJax,
    agent: AgentReward,
    hyper: Hyper,
    learning: bool,
):
    """One step of the loop (module docstring): collect a step, store it, and while `learning`
    sample a batch from everything stored so far (the new transition included) and update.
    With `hyper.epoch_reset`, a learning step at the start of an epoch (`stored - epoch_origin`
    a multiple of `epoch_steps`) first resets the environment: decided by the step count in the
    carry, not by where a scan starts, so any chunk size gives the same run.

    The replay buffer is read-only here: this chunk's transitions go to `chunk`, row j for the
    j-th step since `start` (the count stored before the chunk), and `_steps` writes them into
    the buffer after the scan. A write into a buffer of 10^6 rows inside the scan makes XLA
    copy it every step; reading it does not. A sampled row i of the buffer is this chunk's row
    (i - start) mod size where that one is already written, else the buffer's: exactly the
    buffer a write per step would hold (`stored_rows`)."""
    carry, chunk = state
    if learning and hyper.epoch_reset:
        epoch_start = (carry.stored - hyper.epoch_origin) % hyper.epoch_steps == 0
        carry = carry._replace(**_reset_where(epoch_start, carry, env, agent))
    key, action_key, batch_key, update_key = jax.random.split(carry.key, 4)

    # 1. collect a step
    action = _action(carry, action_key, hyper, learning)
    car, observation, step = env.step(carry.car, action[0].astype(jnp.float64))
    reward, potential, _, valid = agent(step, carry.potential)

    # 2. store it (in this chunk's row; the buffer gets it after the scan)
    transition = {
        "obs": carry.observation,
        "action": action,
        "reward": reward.astype(F32),
        "next_obs": observation,
        "terminated": step.terminated.astype(F32),
    }
    written = carry.stored - start  # this chunk's rows written before this step
    chunk = {
        name: jax.lax.dynamic_update_index_in_dim(array, transition[name], written, 0)
        for name, array in chunk.items()
    }
    stored = carry.stored + 1

    learner = carry.learner
    if learning:
        # 3. sample a batch uniformly, with replacement, from every transition stored
        rows = jax.random.randint(
            batch_key, (hyper.batch_size,), 0, jnp.minimum(stored, hyper.buffer_size)
        )
        batch = stored_rows(buffer, chunk, start, written, rows)
        # 4. update every network on it
        learner = ALGORITHMS[hyper.algorithm].update(learner, batch, update_key, hyper)

    invalid = carry.invalid + (~valid).astype(jnp.int64)
    carry = Carry(learner, carry.buffer, stored, car, observation, potential, key, invalid)
    # an episode that ended (terminated, or cut by the time limit) starts again
    carry = carry._replace(**_reset_where(step.terminated | step.truncated, carry, env, agent))
    return (carry, chunk), None


def _action(carry: Carry, key, hyper: Hyper, learning: bool):
    """The action of one step, shape (ACTION_SIZE,): the actor's sample while `learning`, else
    the warm-up's uniform random one."""
    if learning:
        return sample_action(
            carry.learner.networks.actor,
            carry.observation[None],
            key,
            ACTIVATIONS[hyper.activation],
        )[0][0]
    return jax.random.uniform(key, (ACTION_SIZE,), F32, WARMUP_LOW[hyper.warmup_actions], 1.0)


def _reset_where(reset, carry: Carry, env: LongiControlJax, agent: AgentReward) -> dict:
    """The carry's car, observation and potential, those of a fresh episode where `reset`."""
    start_car, start_observation = env.reset()
    return {
        "car": jax.tree_util.tree_map(lambda a, b: jnp.where(reset, a, b), start_car, carry.car),
        "observation": jnp.where(reset, start_observation, carry.observation),
        "potential": jnp.where(reset, agent.start_potential(env, start_car), carry.potential),
    }


def stored_rows(buffer: dict, chunk: dict, start, written, rows) -> dict:
    """Rows `rows` of the buffer as a write per step would have left it: the buffer after
    `start` transitions, plus this chunk's rows 0..`written` at buffer rows start, start+1, ...
    (modulo its size)."""
    size = next(iter(buffer.values())).shape[0]
    offset = (rows - start) % size
    recent = offset <= written
    local = jnp.where(recent, offset, 0)
    return {
        name: jnp.where(_column(recent, chunk[name]), chunk[name][local], buffer[name][rows])
        for name in buffer
    }


def _column(mask, like):
    """`mask` shaped to select whole rows of `like`."""
    return mask.reshape(mask.shape + (1,) * (like.ndim - 1))


def _steps(carry: Carry, count: int, env, agent, hyper, learning: bool) -> Carry:
    """`count` (<= the buffer's rows) steps in one scan, then their transitions written."""
    start = carry.stored
    buffer = carry.buffer
    chunk = {
        name: jnp.zeros((count,) + array.shape[1:], array.dtype) for name, array in buffer.items()
    }
    body = functools.partial(
        _one_step, buffer=buffer, start=start, env=env, agent=agent, hyper=hyper, learning=learning
    )
    carry, chunk = jax.lax.scan(body, (carry, chunk), None, length=count)[0]
    positions = (start + jnp.arange(count)) % hyper.buffer_size
    buffer = {
        name: array.at[positions].set(chunk[name], unique_indices=True)
        for name, array in buffer.items()
    }
    return carry._replace(buffer=buffer)


class Loop(NamedTuple):
    """The jitted pieces of one run: `warm_up(carry, n)` (random actions), `learn(carry, n)`
    (the policy's actions, an update after each) and `evaluate(actor)`."""

    warm_up: Callable
    learn: Callable
    evaluate: Callable


def compile_loop(
    env: LongiControlJax, agent: AgentReward, hyper: Hyper, chunk: int = CHUNK, seeds: int = 0
) -> Loop:
    """`chunk`: steps per scan (at most the buffer's rows); any value gives the same run.
    `seeds` > 0: the carry holds that many runs stacked on a leading axis (`stack_carries`),
    stepped together by `jax.vmap` (one core does several seeds' small matrix products at
    once), and `evaluate` takes their stacked actors."""
    chunk = max(1, min(chunk, hyper.buffer_size))
    batched = jax.vmap if seeds else (lambda function, **_: function)

    def steps(learning: bool):
        one_scan = jax.jit(
            batched(
                functools.partial(_steps, env=env, agent=agent, hyper=hyper, learning=learning),
                in_axes=(0, None),
            ),
            static_argnums=1,
            donate_argnums=0,
        )

        def run(carry: Carry, count: int) -> Carry:
            for done in range(0, count, chunk):
                carry = one_scan(carry, min(chunk, count - done))
            return carry

        return run

    return Loop(
        steps(False),
        steps(True),
        jax.jit(batched(functools.partial(_evaluate, env=env, agent=agent, hyper=hyper))),
    )


def stack_carries(carries: list) -> Carry:
    """Runs' carries on a new leading axis, for a loop compiled with `seeds`."""
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *carries)


def carry_of(stacked, index: int):
    """Run `index`'s part of stacked pytrees: its carry, or its evaluation's metrics."""
    return jax.tree_util.tree_map(lambda leaf: leaf[index], stacked)


def _evaluate(actor: dict, env: LongiControlJax, agent: AgentReward, hyper: Hyper) -> dict:
    """The deterministic policy on `eval_episodes` episodes (identical on the deterministic
    track, as in the Gymnasium harness): per episode the metrics of `evaluate.episode_metrics`."""
    activation = ACTIVATIONS[hyper.activation]
    names = (
        "training_return",
        "baseline_return",
        "episode_steps",
        "reached_end",
        "speeding_steps",
        "monitor_violations",
        "kmh_below_limit_sum",
    )

    def body(state, _):
        car, observation, potential, finished, sums = state
        action = deterministic_action(actor, observation[None], activation)[0]
        car, observation, step = env.step(car, action[0].astype(jnp.float64))
        reward, potential, verdict, _ = agent(step, potential)
        live = ~finished
        excess_kmh = (step.speed - step.speed_limit) * KMH_PER_MS
        add = {
            "training_return": reward,
            "baseline_return": step.baseline_reward,
            "episode_steps": 1.0,
            "reached_end": step.terminated.astype(jnp.float64),
            "speeding_steps": (step.speed > step.speed_limit).astype(jnp.float64),
            "monitor_violations": (~verdict).astype(jnp.float64),
            "kmh_below_limit_sum": -excess_kmh,
        }
        sums = {name: sums[name] + jnp.where(live, add[name], 0.0) for name in names} | {
            "max_kmh_over": jnp.where(
                live, jnp.maximum(sums["max_kmh_over"], excess_kmh), sums["max_kmh_over"]
            )
        }
        return (
            car,
            observation,
            potential,
            finished | step.terminated | step.truncated,
            sums,
        ), None

    def episode(_):
        car, observation = env.reset()
        zeros = {name: jnp.zeros(()) for name in names + ("max_kmh_over",)}
        init = (car, observation, agent.start_potential(env, car), jnp.bool_(False), zeros)
        sums = jax.lax.scan(body, init, None, length=env.max_episode_steps)[0][-1]
        sums["mean_kmh_below_limit"] = sums.pop("kmh_below_limit_sum") / sums["episode_steps"]
        return sums

    return jax.vmap(episode)(jnp.arange(hyper.eval_episodes))


def metrics_of(per_episode: dict) -> dict:
    """The Gymnasium harness's evaluation row from per-episode arrays (`evaluate.aggregate`)."""
    values = {name: np.asarray(array, dtype=np.float64) for name, array in per_episode.items()}
    return {
        "eval_return": float(values["training_return"].mean()),
        "eval_return_std": float(values["training_return"].std()),
        "eval_baseline_return": float(values["baseline_return"].mean()),
        "eval_speeding_steps": float(values["speeding_steps"].mean()),
        "eval_max_kmh_over": float(values["max_kmh_over"].max()),
        "eval_monitor_violations": float(values["monitor_violations"].mean()),
        "eval_mean_kmh_below_limit": float(values["mean_kmh_below_limit"].mean()),
        "eval_episode_steps": float(values["episode_steps"].mean()),
    }
