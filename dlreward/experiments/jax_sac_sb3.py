"""stable-baselines3's SAC (`--algorithm sac`), step for step, for the jitted loop of `jax_sac`.

SB3's `SAC.train` (`stable_baselines3/sac/sac.py`), which implements the second version of SAC
(Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", arXiv:1812.05905: no
state-value network, twin soft Q-functions with target copies, the temperature α learned
towards a target entropy), with SB3's defaults where the paper names none:

- networks (`jax_networks.Sb3SacNetworks`): the squashed Gaussian actor, two critics and their
  target copies, PyTorch's default initialisation (uniform in ±1/sqrt(fan in)), log α from 0;
- Adam: one for the actor, one for both critics, one for α, all with the one learning rate.

One update on a replay batch (s, a, r, s', terminated), in SB3's order:

1. α, with the actor's current sample ã at s: the loss -mean(log α · stopgrad(log π(ã|s) +
   target entropy)); this update uses α = exp(log α) from *before* its step, as SB3 does.
2. The critics: targets y = r + γ(1 - terminated)(min of the target critics at (s', ã') -
   α log π(ã'|s')), ã' sampled at s', no gradient; loss ½ Σ_i mean((Qi(s, a) - y)²).
3. The actor, against the critics just updated (detached from them), with the same ã noise as
   in step 1: loss mean(α log π(ã|s) - min(Q1, Q2)(s, ã)).
4. The target critics ← (1 - τ)·targets + τ·critics.

`tests/test_jax_sac.py` checks two updates weight for weight against SB3's own torch code.

The interface is that of every algorithm of `jax_sac.ALGORITHMS`: `init_learner(key, hyper,
hidden)`, `update(learner, batch, key, hyper)`, `update_with_noise(learner, batch, noise,
hyper)`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from dlreward.experiments.jax_networks import (
    ACTION_SIZE,
    ACTIVATIONS,
    F32,
    Hyper,
    Sb3SacNetworks,
    init_sb3_sac_networks,
    q_values,
    squashed_action,
)


class Sb3SacLearner(NamedTuple):
    """The networks and their optimiser states (field order: a checkpoint's leaf order)."""

    networks: Sb3SacNetworks
    actor_opt: tuple
    critic_opt: tuple  # one Adam state over both critics, as SB3's one optimiser for them
    alpha_opt: tuple


def init_learner(key, hyper: Hyper, hidden: tuple) -> Sb3SacLearner:
    networks = init_sb3_sac_networks(key, hidden)
    adam = optax.adam(hyper.learning_rate)
    return Sb3SacLearner(
        networks,
        adam.init(networks.actor),
        adam.init(networks.critics),
        adam.init(networks.log_alpha),
    )


def update(learner: Sb3SacLearner, batch: dict, key, hyper: Hyper) -> Sb3SacLearner:
    """One update of every network on a replay batch (module docstring), the noise of the
    actor's samples drawn from `key`."""
    shape = (hyper.batch_size, ACTION_SIZE)
    obs_key, next_obs_key = jax.random.split(key)
    noise = {
        "obs": jax.random.normal(obs_key, shape, F32),
        "next_obs": jax.random.normal(next_obs_key, shape, F32),
    }
    return update_with_noise(learner, batch, noise, hyper)


def update_with_noise(
    learner: Sb3SacLearner, batch: dict, noise: dict, hyper: Hyper
) -> Sb3SacLearner:
    """`update` with the standard normal noise of the actor's reparameterised samples given, by
    the batch field each is drawn at: {"obs": ε (steps 1 and 3), "next_obs": ε' (step 2)}."""
    activation = ACTIVATIONS[hyper.activation]
    adam = optax.adam(hyper.learning_rate)
    nets = learner.networks
    obs, actions, next_obs = batch["obs"], batch["action"], batch["next_obs"]

    # 1. entropy coefficient, with the actor's current sample; α of this update is the one before
    _, log_pi = squashed_action(nets.actor, obs, noise["obs"], activation)
    alpha = jnp.exp(nets.log_alpha)
    alpha_grad = jax.grad(
        lambda log_alpha: (
            -jnp.mean(log_alpha * jax.lax.stop_gradient(log_pi + hyper.target_entropy))
        )
    )(nets.log_alpha)
    alpha_step, alpha_opt = adam.update(alpha_grad, learner.alpha_opt)
    log_alpha = optax.apply_updates(nets.log_alpha, alpha_step)

    # 2. critics, against the target critics at the actor's sample at s'
    next_actions, next_log_pi = squashed_action(nets.actor, next_obs, noise["next_obs"], activation)
    next_q = jnp.min(q_values(nets.target_critics, next_obs, next_actions, activation), axis=0)
    target = batch["reward"] + (1.0 - batch["terminated"]) * hyper.gamma * (
        next_q - alpha * next_log_pi
    )
    target = jax.lax.stop_gradient(target)

    def critic_loss(critics):
        q = q_values(critics, obs, actions, activation)
        return 0.5 * jnp.sum(jnp.mean((q - target) ** 2, axis=1))

    critic_step, critic_opt = adam.update(jax.grad(critic_loss)(nets.critics), learner.critic_opt)
    critics = optax.apply_updates(nets.critics, critic_step)

    # 3. actor, against the updated critics, with the same noise as step 1
    def actor_loss(actor):
        actions_pi, log_prob = squashed_action(actor, obs, noise["obs"], activation)
        q_pi = jnp.min(q_values(critics, obs, actions_pi, activation), axis=0)
        return jnp.mean(alpha * log_prob - q_pi)

    actor_step, actor_opt = adam.update(jax.grad(actor_loss)(nets.actor), learner.actor_opt)
    actor = optax.apply_updates(nets.actor, actor_step)
    # 4. the target critics follow the critics
    target_critics = optax.incremental_update(critics, nets.target_critics, hyper.tau)
    return Sb3SacLearner(
        Sb3SacNetworks(actor, critics, target_critics, log_alpha), actor_opt, critic_opt, alpha_opt
    )
