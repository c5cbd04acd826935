"""The paper's SAC (`--algorithm sac-v1`): soft actor-critic with a state-value network.

The first version of SAC (Haarnoja, Zhou, Abbeel, Levine 2018, "Soft Actor-Critic: Off-Policy
Maximum Entropy Deep Reinforcement Learning with a Stochastic Actor", ICML, arXiv:1801.01290,
Sect. 4.2 and Algorithm 1: a state value V trained by J_V, two soft Q-functions by J_Q against
a target V, the policy by the reparameterised J_π), with the temperature α learned towards a
target entropy as in its second version (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms
and Applications", arXiv:1812.05905, Sect. 5). It is what the paper's public training code (its
fork of LongiControl, `rl/pytorch/sac.py`) trains; written here from that code's equations for
the jitted loop of `jax_sac`:

- networks (`jax_networks.SacV1Networks`), all float32 with the hidden layers of `TrainConfig`
  (64x64 ReLU), output linear: the squashed Gaussian actor, two critics Q1(s, a), Q2(s, a), a
  state value V(s), and a target V that starts as an exact copy of V. Every linear layer, the
  log-std head included, is initialised Xavier-uniform with every bias 0.1; log α starts at 0.
- one Adam per network (actor, Q1, Q2, V, α: PyTorch's defaults β = (0.9, 0.999), ε = 1e-8),
  all with the one learning rate.

One update on a replay batch (s, a, r, s', done), with one standard normal noise ε for the
reparameterised sample ã = tanh(μ(s) + σ(s)·ε) (`update_with_noise`):

1. α first: the loss -mean(log α · stopgrad(log π(ã|s) + target entropy)); its Adam steps now,
   and α = exp(updated log α) is what the rest of the update uses.
2. Q targets y = r + (1 - done)·γ·V_target(s'), no gradient; Q losses mean((Qi(s, a) - y)²).
3. V's target stopgrad(min(Q1, Q2)(s, ã) - α·log π); V loss mean((V(s) - target)²).
4. Policy loss mean(α·log π - min(Q1, Q2)(s, ã)), *not* detached from the critics: its
   gradient reaches Q1 and Q2 too (through the min), added to that of their own losses. With
   `--no-policy-loss-trains-critics` the critics are detached here, as in Haarnoja et al.'s
   algorithm (J_π trains φ only) and in LongiControl's original code, which steps each
   optimiser right after its own backward pass (the fork reordered those steps).

Why the choice matters: the leak raises Q at whatever action the policy takes now. A car
standing at the start returns to the same state every step, so the excess accumulates there,
and runs of the paper's full protocol learn to drive, then settle on standing still for good
(docs/experiments.md, "The policy loss and the critics").
5. All four losses are differentiated at the parameters before the update, then the actor,
   Q1, Q2 and V take their Adam steps together; then target V ← (1 - τ)·target V + τ·V.

The paper's code back-propagates the four losses one after another into the same gradient
buffers before any optimiser steps; a parameter's gradient is then the sum of every loss's
gradient with respect to it. That is the gradient of the sum of the four losses (`_losses`):
Q's losses reach only their Q (the batch's actions and the targets are constants), V's loss only
V, and the policy loss the actor, Q1 and Q2. `tests/test_jax_sac_v1.py` checks two updates
weight for weight against an independent torch implementation that follows the paper's
structure literally (separate losses, a backward pass each, simultaneous steps).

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
    SacV1Networks,
    init_sac_v1_networks,
    q_values,
    squashed_action,
    state_value,
)


class SacV1Learner(NamedTuple):
    """The networks and their optimiser states (field order: a checkpoint's leaf order)."""

    networks: SacV1Networks
    actor_opt: tuple
    critic_opts: list  # one Adam state per critic
    value_opt: tuple
    alpha_opt: tuple


def init_learner(key, hyper: Hyper, hidden: tuple) -> SacV1Learner:
    networks = init_sac_v1_networks(key, hidden)
    adam = optax.adam(hyper.learning_rate)
    return SacV1Learner(
        networks,
        adam.init(networks.actor),
        [adam.init(c) for c in networks.critics],
        adam.init(networks.value),
        adam.init(networks.log_alpha),
    )


def update(learner: SacV1Learner, batch: dict, key, hyper: Hyper) -> SacV1Learner:
    """One update of every network on a replay batch (module docstring), the noise of the
    actor's sample drawn from `key`."""
    noise = {"obs": jax.random.normal(key, (hyper.batch_size, ACTION_SIZE), F32)}
    return update_with_noise(learner, batch, noise, hyper)


def update_with_noise(
    learner: SacV1Learner, batch: dict, noise: dict, hyper: Hyper
) -> SacV1Learner:
    """`update` with the standard normal noise of the actor's reparameterised sample given, by
    the batch field it is drawn at: {"obs": ε} (this algorithm samples at s only)."""
    activation = ACTIVATIONS[hyper.activation]
    adam = optax.adam(hyper.learning_rate)
    nets = learner.networks

    # 1. α first: the rest of the update uses the updated one
    log_alpha, alpha_opt = _alpha_step(
        nets, learner.alpha_opt, batch["obs"], noise["obs"], hyper, adam
    )
    alpha = jnp.exp(log_alpha)
    # 2.-4. the Q, V and policy losses, differentiated at the parameters before the update
    q_target = jax.lax.stop_gradient(
        batch["reward"]
        + (1.0 - batch["terminated"])
        * hyper.gamma
        * state_value(nets.target_value, batch["next_obs"], activation)
    )
    actor_grad, critic_grads, value_grad = jax.grad(_losses, argnums=(0, 1, 2))(
        nets.actor,
        nets.critics,
        nets.value,
        batch,
        noise["obs"],
        alpha,
        q_target,
        activation,
        hyper.policy_loss_trains_critics,
    )

    # 5. every network steps together, then the target V follows V
    actor_step, actor_opt = adam.update(actor_grad, learner.actor_opt)
    steps_opts = [
        adam.update(g, state) for g, state in zip(critic_grads, learner.critic_opts, strict=True)
    ]
    value_step, value_opt = adam.update(value_grad, learner.value_opt)
    value = optax.apply_updates(nets.value, value_step)
    networks = SacV1Networks(
        actor=optax.apply_updates(nets.actor, actor_step),
        critics=[
            optax.apply_updates(c, step)
            for c, (step, _) in zip(nets.critics, steps_opts, strict=True)
        ],
        value=value,
        target_value=optax.incremental_update(value, nets.target_value, hyper.tau),
        log_alpha=log_alpha,
    )
    return SacV1Learner(
        networks, actor_opt, [state for _, state in steps_opts], value_opt, alpha_opt
    )


def _alpha_step(nets: SacV1Networks, alpha_opt, observations, noise, hyper: Hyper, adam) -> tuple:
    """Step 1: (updated log α, its Adam state), from log π of the current actor's sample."""
    _, log_pi = squashed_action(nets.actor, observations, noise, ACTIVATIONS[hyper.activation])
    target = jax.lax.stop_gradient(log_pi + hyper.target_entropy)
    gradient = jax.grad(lambda log_alpha: -jnp.mean(log_alpha * target))(nets.log_alpha)
    step, alpha_opt = adam.update(gradient, alpha_opt)
    return optax.apply_updates(nets.log_alpha, step), alpha_opt


def _losses(
    actor: dict,
    critics: list,
    value: list,
    batch: dict,
    noise,
    alpha,
    q_target,
    activation,
    policy_loss_trains_critics: bool = True,
):
    """Steps 2-4: the Q, V and policy losses, summed (the module docstring says why the sum's
    gradient is the paper's, and what `policy_loss_trains_critics` changes)."""
    q = q_values(critics, batch["obs"], batch["action"], activation)
    q_losses = jnp.sum(jnp.mean((q - q_target) ** 2, axis=1))
    new_actions, log_pi = squashed_action(actor, batch["obs"], noise, activation)
    judges = critics if policy_loss_trains_critics else jax.lax.stop_gradient(critics)
    q1_new, q2_new = q_values(judges, batch["obs"], new_actions, activation)
    q_new = jnp.minimum(q1_new, q2_new)
    value_target = jax.lax.stop_gradient(q_new - alpha * log_pi)
    value_loss = jnp.mean((state_value(value, batch["obs"], activation) - value_target) ** 2)
    policy_loss = jnp.mean(alpha * log_pi - q_new)  # reaches the critics unless detached
    return q_losses + value_loss + policy_loss
