"""What both SAC algorithms of `--library jax` share: the networks, the actor and `Hyper`.

The actor is a tanh-squashed Gaussian: a trunk, a mean head and a log-std head clamped to
[-20, 2] as SB3's is, with SB3's tanh correction of log π. Critics are MLPs on the
concatenation (s, a). Every network is float32. `jax_sac_sb3.py` and `jax_sac_v1.py` build their
updates on these; the loop (`jax_sac.py`) plays the actor.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # SB3's clamp of the actor's log std
TANH_EPSILON = 1e-6  # SB3's guard in the tanh correction of log π
F32 = jnp.float32


def dense(key, fan_in: int, fan_out: int) -> dict:
    """PyTorch's default `nn.Linear` initialisation: W and b uniform in ±1/sqrt(fan_in)."""
    bound = 1.0 / math.sqrt(fan_in)
    w_key, b_key = jax.random.split(key)
    return {"w": jax.random.uniform(w_key, (fan_in, fan_out), F32, -bound, bound),
            "b": jax.random.uniform(b_key, (fan_out,), F32, -bound, bound)}


def mlp_init(key, sizes, layer: Callable = dense) -> list:
    """Layers of the sizes given, each initialised by `layer(key, fan_in, fan_out)`."""
    keys = jax.random.split(key, len(sizes) - 1)
    return [layer(k, a, b) for k, a, b in zip(keys, sizes[:-1], sizes[1:])]


def mlp(layers: list, x, activation: Callable, last_activation: bool):
    for index, layer in enumerate(layers):
        x = x @ layer["w"] + layer["b"]
        if last_activation or index < len(layers) - 1:
            x = activation(x)
    return x


ACTIVATIONS = {"relu": jax.nn.relu, "tanh": jnp.tanh}


class Networks(NamedTuple):
    actor: dict    # {"trunk": layers, "mean": layer, "log_std": layer}
    critics: list  # two critics, each a list of layers
    targets: list  # their Polyak-averaged copies
    log_alpha: jnp.ndarray


def init_networks(key, observation_size: int, action_size: int, hidden: tuple) -> Networks:
    trunk_key, mean_key, std_key, critic_key = jax.random.split(key, 4)
    actor = {"trunk": mlp_init(trunk_key, (observation_size, *hidden)),
             "mean": dense(mean_key, hidden[-1], action_size),
             "log_std": dense(std_key, hidden[-1], action_size)}
    critics = [mlp_init(k, (observation_size + action_size, *hidden, 1))
               for k in jax.random.split(critic_key, 2)]
    return Networks(actor, critics, jax.tree_util.tree_map(jnp.copy, critics),
                    jnp.zeros((), F32))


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
    """`sample_action` with its standard normal `noise` given: tanh(μ + σ·noise) and its log π
    with SB3's tanh correction."""
    mean, log_std = gaussian_head(actor, observations, activation)
    pre_tanh = mean + jnp.exp(log_std) * noise
    action = jnp.tanh(pre_tanh)
    log_prob = jnp.sum(-0.5 * noise ** 2 - log_std - 0.5 * math.log(2 * math.pi), axis=-1)
    log_prob -= jnp.sum(jnp.log(1.0 - action ** 2 + TANH_EPSILON), axis=-1)
    return action, log_prob


def deterministic_action(actor: dict, observations, activation):
    """The actor's mean through the tanh: what SB3's `predict(deterministic=True)` plays."""
    return jnp.tanh(gaussian_head(actor, observations, activation)[0])


def q_values(critics: list, observations, actions, activation) -> jnp.ndarray:
    inputs = jnp.concatenate([observations, actions], axis=-1)
    return jnp.stack([mlp(c, inputs, activation, last_activation=False)[..., 0]
                      for c in critics])


class Hyper(NamedTuple):
    """The hyperparameters of the loop and of both updates (from `TrainConfig`), static inside
    `jit`."""

    learning_rate: float
    gamma: float
    tau: float
    target_entropy: float
    batch_size: int
    activation: str
    buffer_size: int
    learning_starts: int
    eval_episodes: int
    algorithm: str = "sac"             # "sac" (`jax_sac_sb3`) or "sac-v1" (`jax_sac_v1`)
    warmup_actions: str = "symmetric"  # "symmetric": Uniform(-1, 1), "forward": Uniform(0, 1)
    epoch_steps: int = 1000
    epoch_origin: int = 0              # the step where epoch 1 starts (`TrainConfig.epoch_origin`)
    epoch_reset: bool = False          # reset the environment at each learning epoch's start
