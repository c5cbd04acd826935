"""The jitted loop's SAC update is stable-baselines3's (issue 10, `--library jax`).

Both start from the same weights; both get the same replay batch and the same Gaussian noise
(SB3's `Normal.rsample` is patched to use it); after each of two gradient steps every weight of
the actor, both critics, their targets and the entropy coefficient must agree to float32
rounding. An independent check: SB3's own torch code is the reference."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

jax = pytest.importorskip("jax")
torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
import jax.numpy as jnp  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402
from stable_baselines3.common.type_aliases import ReplayBufferSamples  # noqa: E402

import dlreward  # noqa: E402, F401  (registers the environment)
from dlreward.experiments.jax_sac import Hyper, init_learner, sac_update_with_noise  # noqa: E402

BATCH, RATE = 16, 1e-3


def copy_into(linear, layer) -> None:
    linear.weight.data = torch.tensor(np.asarray(layer["w"]).T.copy())
    linear.bias.data = torch.tensor(np.asarray(layer["b"]).copy())


def sb3_twin(networks):
    """An SB3 SAC with the paper's structure and `networks`' weights (critic targets too)."""
    model = SAC("MlpPolicy", gym.make("dlreward/LongiControl-v0"), learning_rate=RATE,
                batch_size=BATCH, tau=0.01, gamma=0.99, ent_coef="auto", target_entropy=-1.0,
                policy_kwargs={"net_arch": [64, 64]}, device="cpu", seed=0)
    actor = model.actor
    copy_into(actor.latent_pi[0], networks.actor["trunk"][0])
    copy_into(actor.latent_pi[2], networks.actor["trunk"][1])
    copy_into(actor.mu, networks.actor["mean"])
    copy_into(actor.log_std, networks.actor["log_std"])
    for critic in (model.critic, model.critic_target):
        for q, layers in zip(critic.q_networks, networks.critics):
            for linear, layer in zip((q[0], q[2], q[4]), layers):
                copy_into(linear, layer)
    # fresh optimisers: their state must start from the copied weights
    actor.optimizer = torch.optim.Adam(actor.parameters(), lr=RATE)
    model.critic.optimizer = torch.optim.Adam(model.critic.parameters(), lr=RATE)
    model._logger = configure(None, [])
    return model


def assert_same(linear, layer) -> None:
    np.testing.assert_allclose(linear.weight.detach().numpy().T, np.asarray(layer["w"]),
                               atol=2e-7, rtol=1e-5)
    np.testing.assert_allclose(linear.bias.detach().numpy(), np.asarray(layer["b"]),
                               atol=2e-7, rtol=1e-5)


def test_two_updates_equal_stable_baselines3_s(monkeypatch):
    hyper = Hyper(RATE, 0.99, 0.01, -1.0, BATCH, "relu", 1000, 10, 1)
    learner = init_learner(jax.random.PRNGKey(3), hyper, (64, 64))
    model = sb3_twin(learner.networks)
    rng = np.random.default_rng(0)
    batch = {"obs": rng.uniform(0, 1, (BATCH, 8)), "action": rng.uniform(-1, 1, (BATCH, 1)),
             "reward": rng.normal(0, 1, BATCH), "next_obs": rng.uniform(0, 1, (BATCH, 8)),
             "terminated": (rng.uniform(0, 1, BATCH) < 0.3).astype(float)}
    batch = {name: value.astype(np.float32) for name, value in batch.items()}
    samples = ReplayBufferSamples(*(torch.tensor(batch[name]) for name in (
        "obs", "action", "next_obs")), torch.tensor(batch["terminated"][:, None]),
        torch.tensor(batch["reward"][:, None]))
    monkeypatch.setattr(model.replay_buffer, "sample", lambda *args, **kwargs: samples)
    queue = []

    def rsample(self, sample_shape=torch.Size()):
        return self.loc + self.scale * queue.pop(0)

    monkeypatch.setattr(torch.distributions.Normal, "rsample", rsample)
    for _ in range(2):
        noise, next_noise = (rng.normal(0, 1, (BATCH, 1)).astype(np.float32) for _ in range(2))
        queue += [torch.tensor(noise), torch.tensor(next_noise)]
        model.train(gradient_steps=1, batch_size=BATCH)
        learner = sac_update_with_noise(learner, {k: jnp.asarray(v) for k, v in batch.items()},
                                        jnp.asarray(noise), jnp.asarray(next_noise), hyper)
        nets = learner.networks
        assert_same(model.actor.latent_pi[0], nets.actor["trunk"][0])
        assert_same(model.actor.latent_pi[2], nets.actor["trunk"][1])
        assert_same(model.actor.mu, nets.actor["mean"])
        assert_same(model.actor.log_std, nets.actor["log_std"])
        for critic, mine in ((model.critic, nets.critics), (model.critic_target, nets.targets)):
            for q, layers in zip(critic.q_networks, mine):
                for linear, layer in zip((q[0], q[2], q[4]), layers):
                    assert_same(linear, layer)
        assert float(nets.log_alpha) == pytest.approx(model.log_ent_coef.item(), abs=1e-7)
    assert not queue  # both used exactly the noise they were given
