"""The networks of both SAC algorithms of `--library jax`, their initialisation, and `Hyper`.

Every network is a float32 MLP of dicts {"w", "b"} (pytrees, so optax and `jax.grad` see them
as they are):

- the actor, a tanh-squashed Gaussian (Haarnoja et al. 2018, arXiv:1801.01290, Appendix C,
  "Enforcing Action Bounds"): a trunk, a mean head and a log-std head clamped to [-20, 2] as
  stable-baselines3's is, log π with SB3's 1e-6 guard in the tanh correction;
- a critic Q(s, a), an MLP on the concatenation (s, a), used in pairs (the two Q-functions of
  Sect. 4.2 there, the minimum taken against overestimation);
- a state value V(s), only the paper's SAC has.

Each algorithm has its network set, named after it: `SacV1Networks` (the paper's: actor, Q1,
Q2, V and a target V, every layer Xavier-uniform with bias 0.1, `xavier_dense`) and
`Sb3SacNetworks` (stable-baselines3's: actor, twin Q and target copies of them, PyTorch's
default initialisation, `torch_default_dense`). Both start log α at 0. Their updates are
`jax_sac_v1.py` and `jax_sac_sb3.py`; the loop (`jax_sac.py`) plays the actor.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp

OBSERVATION_SIZE, ACTION_SIZE = 8, 1  # LongiControl's observation and action
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's clamp of the actor's log std
TANH_EPSILON = 1e-6  # SB3's guard in the tanh correction of log π
XAVIER_BIAS = 0.1  # the paper's code sets every bias to this constant
F32 = jnp.float32


# --- layers ---------------------------------------------------------------------------------------
def torch_default_dense(key, fan_in: int, fan_out: int) -> dict:
    """PyTorch's default `nn.Linear` initialisation (SB3's): W and b uniform in
    ±1/sqrt(fan_in)."""
    bound = 1.0 / math.sqrt(fan_in)
    w_key, b_key = jax.random.split(key)
    return {
        "w": jax.random.uniform(w_key, (fan_in, fan_out), F32, -bound, bound),
        "b": jax.random.uniform(b_key, (fan_out,), F32, -bound, bound),
    }


def xavier_dense(key, fan_in: int, fan_out: int) -> dict:
    """The paper's initialisation of a linear layer: W Xavier-uniform in
    ±sqrt(6 / (fan_in + fan_out)), b = 0.1."""
    bound = math.sqrt(6.0 / (fan_in + fan_out))
    return {
        "w": jax.random.uniform(key, (fan_in, fan_out), F32, -bound, bound),
        "b": jnp.full((fan_out,), XAVIER_BIAS, F32),
    }


def mlp_init(key, sizes, layer: Callable) -> list:
    """Layers of the sizes given, each initialised by `layer(key, fan_in, fan_out)`."""
    keys = jax.random.split(key, len(sizes) - 1)
    return [layer(k, a, b) for k, a, b in zip(keys, sizes[:-1], sizes[1:], strict=True)]


def mlp(layers: list, x, activation: Callable, last_activation: bool):
    for index, layer in enumerate(layers):
        x = x @ layer["w"] + layer["b"]
        if last_activation or index < len(layers) - 1:
            x = activation(x)
    return x


ACTIVATIONS = {"relu": jax.nn.relu, "tanh": jnp.tanh}


# --- the actor: a tanh-squashed Gaussian ----------------------------------------------------------
def init_actor(trunk_key, mean_key, log_std_key, hidden: tuple, layer: Callable) -> dict:
    return {
        "trunk": mlp_init(trunk_key, (OBSERVATION_SIZE, *hidden), layer),
        "mean": layer(mean_key, hidden[-1], ACTION_SIZE),
        "log_std": layer(log_std_key, hidden[-1], ACTION_SIZE),
    }


def gaussian_head(actor: dict, observations, activation):
    latent = mlp(actor["trunk"], observations, activation, last_activation=True)
    mean = latent @ actor["mean"]["w"] + actor["mean"]["b"]
    log_std = latent @ actor["log_std"]["w"] + actor["log_std"]["b"]
    return mean, jnp.clip(log_std, LOG_STD_MIN, LOG_STD_MAX)


def sample_action(actor: dict, observations, key, activation) -> tuple:
    """(action in (-1, 1), log π(action)) of the squashed Gaussian, one row per observation."""
    noise = jax.random.normal(key, (observations.shape[0], actor["mean"]["b"].shape[0]), F32)
    return squashed_action(actor, observations, noise, activation)


def squashed_action(actor: dict, observations, noise, activation) -> tuple:
    """`sample_action` with its standard normal `noise` given (the reparameterisation
    ã = tanh(μ + σ·noise) that lets a loss's gradient reach the actor): ã and its log π with
    SB3's tanh correction."""
    mean, log_std = gaussian_head(actor, observations, activation)
    pre_tanh = mean + jnp.exp(log_std) * noise
    action = jnp.tanh(pre_tanh)
    log_prob = jnp.sum(-0.5 * noise**2 - log_std - 0.5 * math.log(2 * math.pi), axis=-1)
    log_prob -= jnp.sum(jnp.log(1.0 - action**2 + TANH_EPSILON), axis=-1)
    return action, log_prob


def deterministic_action(actor: dict, observations, activation):
    """The actor's mean through the tanh: what SB3's `predict(deterministic=True)` plays."""
    return jnp.tanh(gaussian_head(actor, observations, activation)[0])


# --- critics Q(s, a) and the state value V(s) -----------------------------------------------------
def init_critic(key, hidden: tuple, layer: Callable) -> list:
    return mlp_init(key, (OBSERVATION_SIZE + ACTION_SIZE, *hidden, 1), layer)


def q_values(critics: list, observations, actions, activation) -> jnp.ndarray:
    """Every critic's Q(s, a), stacked on a leading axis (one row per critic)."""
    inputs = jnp.concatenate([observations, actions], axis=-1)
    return jnp.stack([mlp(c, inputs, activation, last_activation=False)[..., 0] for c in critics])


def init_state_value(key, hidden: tuple, layer: Callable) -> list:
    return mlp_init(key, (OBSERVATION_SIZE, *hidden, 1), layer)


def state_value(value: list, observations, activation) -> jnp.ndarray:
    return mlp(value, observations, activation, last_activation=False)[..., 0]


# --- each algorithm's network set -----------------------------------------------------------------
# The field order is the order of a checkpoint's leaves (`jax_train._flat`): never reorder.
class SacV1Networks(NamedTuple):
    """The paper's SAC (`--algorithm sac-v1`, `jax_sac_v1`)."""

    actor: dict  # {"trunk": layers, "mean": layer, "log_std": layer}
    critics: list  # Q1, Q2: each a list of layers on (s, a)
    value: list  # V: layers on s
    target_value: list  # its Polyak-averaged copy
    log_alpha: jnp.ndarray


def init_sac_v1_networks(key, hidden: tuple) -> SacV1Networks:
    """Every layer `xavier_dense`; the target V an exact copy of V."""
    trunk_key, mean_key, std_key, q1_key, q2_key, value_key = jax.random.split(key, 6)
    value = init_state_value(value_key, hidden, xavier_dense)
    return SacV1Networks(
        actor=init_actor(trunk_key, mean_key, std_key, hidden, xavier_dense),
        critics=[init_critic(k, hidden, xavier_dense) for k in (q1_key, q2_key)],
        value=value,
        target_value=jax.tree_util.tree_map(jnp.copy, value),
        log_alpha=jnp.zeros((), F32),
    )


class Sb3SacNetworks(NamedTuple):
    """stable-baselines3's SAC (`--algorithm sac`, `jax_sac_sb3`)."""

    actor: dict  # {"trunk": layers, "mean": layer, "log_std": layer}
    critics: list  # two critics, each a list of layers on (s, a)
    target_critics: list  # their Polyak-averaged copies
    log_alpha: jnp.ndarray


def init_sb3_sac_networks(key, hidden: tuple) -> Sb3SacNetworks:
    """Every layer `torch_default_dense`; the target critics exact copies of the critics."""
    trunk_key, mean_key, std_key, critics_key = jax.random.split(key, 4)
    critics = [
        init_critic(k, hidden, torch_default_dense) for k in jax.random.split(critics_key, 2)
    ]
    return Sb3SacNetworks(
        actor=init_actor(trunk_key, mean_key, std_key, hidden, torch_default_dense),
        critics=critics,
        target_critics=jax.tree_util.tree_map(jnp.copy, critics),
        log_alpha=jnp.zeros((), F32),
    )


# --- hyperparameters ------------------------------------------------------------------------------
class Hyper(NamedTuple):
    """The hyperparameters of the loop and of both updates (`jax_train.hyper_of` copies them from
    `TrainConfig`), static inside `jit`. Here, beside the networks, because the loop and every
    update read it and the loop imports the updates."""

    learning_rate: float
    gamma: float
    tau: float
    target_entropy: float
    batch_size: int
    activation: str
    buffer_size: int
    learning_starts: int
    eval_episodes: int
    algorithm: str = "sac"  # a key of `jax_sac.ALGORITHMS`: "sac-v1" or "sac"
    warmup_actions: str = "symmetric"  # "symmetric": Uniform(-1, 1), "forward": Uniform(0, 1)
    epoch_steps: int = 1000
    epoch_origin: int = 0  # the step where epoch 1 starts (`TrainConfig.epoch_origin`)
    epoch_reset: bool = False  # reset the environment at each learning epoch's start
    policy_loss_trains_critics: bool = True  # sac-v1: the paper's code lets it (`jax_sac_v1`)
