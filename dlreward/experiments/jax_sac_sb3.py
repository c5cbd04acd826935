"""stable-baselines3's SAC, step for step, for the jitted loop of `jax_sac` (`--algorithm sac`).

SB3's defaults where the paper names none: the actor of `jax_networks` (a tanh-squashed Gaussian
whose log std is a linear head clamped to [-20, 2]), two critics with target copies updated by
Polyak averaging every step, the entropy coefficient learned in log space from 1 towards the
target entropy, PyTorch's default initialisation (uniform in ±1/sqrt(fan in)) and Adam. Per
step: the entropy coefficient (with the actor's current sample), then the critics (targets
r + γ(1 - terminated)(min Q' - α log π)), then the actor (against the updated critics), then the
targets.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from dlreward.experiments.jax_networks import (
    ACTIVATIONS,
    F32,
    Hyper,
    Networks,
    init_networks,
    q_values,
    squashed_action,
)


class Learner(NamedTuple):
    networks: Networks
    actor_opt: tuple
    critic_opt: tuple
    alpha_opt: tuple


def init_learner(key, hyper: Hyper, hidden: tuple) -> Learner:
    networks = init_networks(key, 8, 1, hidden)
    adam = optax.adam(hyper.learning_rate)
    return Learner(networks, adam.init(networks.actor), adam.init(networks.critics),
                   adam.init(networks.log_alpha))


def sac_update(learner: Learner, batch: dict, key, hyper: Hyper) -> Learner:
    """One gradient step of every part, in SB3's order (module docstring)."""
    shape = (hyper.batch_size, learner.networks.actor["mean"]["b"].shape[0])
    pi_key, next_key = jax.random.split(key)
    return sac_update_with_noise(learner, batch, jax.random.normal(pi_key, shape, F32),
                                 jax.random.normal(next_key, shape, F32), hyper)


def sac_update_with_noise(learner: Learner, batch: dict, noise, next_noise,
                          hyper: Hyper) -> Learner:
    """`sac_update` with the actor's noise on the batch and on its next observations given."""
    activation = ACTIVATIONS[hyper.activation]
    adam = optax.adam(hyper.learning_rate)
    nets = learner.networks
    obs, actions, next_obs = batch["obs"], batch["action"], batch["next_obs"]

    # entropy coefficient, with the actor's current sample; α of this step is the one before
    _, log_pi = squashed_action(nets.actor, obs, noise, activation)
    alpha = jnp.exp(nets.log_alpha)
    alpha_grad = jax.grad(lambda log_alpha: -jnp.mean(
        log_alpha * jax.lax.stop_gradient(log_pi + hyper.target_entropy)))(nets.log_alpha)
    alpha_step, alpha_opt = adam.update(alpha_grad, learner.alpha_opt)
    log_alpha = optax.apply_updates(nets.log_alpha, alpha_step)

    # critics
    next_actions, next_log_pi = squashed_action(nets.actor, next_obs, next_noise, activation)
    next_q = jnp.min(q_values(nets.targets, next_obs, next_actions, activation), axis=0)
    target = batch["reward"] + (1.0 - batch["terminated"]) * hyper.gamma * (
        next_q - alpha * next_log_pi)
    target = jax.lax.stop_gradient(target)

    def critic_loss(critics):
        q = q_values(critics, obs, actions, activation)
        return 0.5 * jnp.sum(jnp.mean((q - target) ** 2, axis=1))

    critic_step, critic_opt = adam.update(jax.grad(critic_loss)(nets.critics), learner.critic_opt)
    critics = optax.apply_updates(nets.critics, critic_step)

    # actor, against the updated critics, with the same noise as above
    def actor_loss(actor):
        actions_pi, log_prob = squashed_action(actor, obs, noise, activation)
        q_pi = jnp.min(q_values(critics, obs, actions_pi, activation), axis=0)
        return jnp.mean(alpha * log_prob - q_pi)

    actor_step, actor_opt = adam.update(jax.grad(actor_loss)(nets.actor), learner.actor_opt)
    actor = optax.apply_updates(nets.actor, actor_step)
    targets = optax.incremental_update(critics, nets.targets, hyper.tau)
    return Learner(Networks(actor, critics, targets, log_alpha), actor_opt, critic_opt, alpha_opt)
